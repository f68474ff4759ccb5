"""What a camera image shows, from the scene it was rendered from (for the vision bench).

Given a CameraScene and the field-frame CameraModel of the rendered image, it lists every
object the vision could report, its position in the robot frame (ground under the
robot, x forward, y left, mm), its distance and whether it is visible:

- the ball: its centre projects into the image and the ray to it passes no robot (and
  whether its whole disc is in the image, for the details);
- every line crossing of the field (FieldDimensions.line_crossings: field corners,
  penalty- and goal-area corners and T's on the goal lines, the halfway line's T's at the
  touchlines and its X's with the centre circle) with its kind L/T/X: visible when the
  crossing point lies in the image, ``margin_px`` inside its border, unoccluded;
- the centre circle: the fraction of it (``circle_samples`` points) that is visible, and
  the direction of the halfway line through it in the robot frame;
- the goal posts: visible when the post's foot is in the image and unoccluded; side
  "left"/"right" as seen from the field centre looking at that goal;
- the two penalty marks, visible as the crossings;
- the other robots: visible when the ground under the robot is in the image and the ray
  to its shins (``robot_probe_height_mm``) passes the other robots.

Occluders are the boxes the renderer draws for a robot (renderer.ROBOT_BOXES, fallen
robots lying face down as drawn). Goals, nets and the ball occlude nothing here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from msgspec import Struct

from match_runtime.field import FIELD, FieldDimensions
from robot_agent.hardware.camera.camera_model import CameraModel
from robot_agent.hardware.camera.renderer import ROBOT_BOXES
from robot_agent.hardware.camera.scene import CameraScene, RobotInScene
from robot_agent.representations import GoalPostSide, LineCrossingKind


class GroundTruthParameters(Struct, frozen=True, forbid_unknown_fields=True):
    margin_px: float = 4.0  # crossings and post feet this far inside the image border
    circle_samples: int = 72  # points on the centre circle for its visible fraction
    robot_probe_height_mm: float = 150.0  # a robot is seen when the ray to this height is free

    def __post_init__(self) -> None:
        if not 0.0 <= self.margin_px <= 50.0:
            raise ValueError("margin_px must be within 0..50")
        if not 8 <= self.circle_samples <= 1000:
            raise ValueError("circle_samples must be within 8..1000")
        if not 0.0 <= self.robot_probe_height_mm <= 500.0:
            raise ValueError("robot_probe_height_mm must be within 0..500")


@dataclass(frozen=True)
class SeenObject:
    """One object of the scene in the robot frame and whether the image shows it."""

    position_robot_mm: tuple[float, float]
    distance_mm: float
    visible: bool


@dataclass(frozen=True)
class SeenBall(SeenObject):
    radius_px: float  # of its image (nan when behind the camera)
    whole_in_image: bool  # the whole disc lies inside the image


@dataclass(frozen=True)
class SeenCrossing(SeenObject):
    kind: LineCrossingKind


@dataclass(frozen=True)
class SeenPost(SeenObject):
    side: GoalPostSide


@dataclass(frozen=True)
class SeenRobot(SeenObject):
    jersey_bgr: tuple[int, int, int]
    fallen: bool


@dataclass(frozen=True)
class SeenCircle(SeenObject):
    visible_fraction: float
    halfway_line_robot_rad: float  # direction of the halfway line in the robot frame, mod pi


@dataclass(frozen=True)
class FrameTruth:
    ball: SeenBall | None  # None: the scene has no ball
    crossings: tuple[SeenCrossing, ...]
    circle: SeenCircle
    posts: tuple[SeenPost, ...]
    penalty_marks: tuple[SeenObject, ...]
    robots: tuple[SeenRobot, ...]


# --------------------------------------------------------------------------- occluders
_BOX_LOW = np.array([box[0::2][:3] for box in ROBOT_BOXES], float)  # (B, 3): x0, y0, z0
_BOX_HIGH = np.array([box[1::2][:3] for box in ROBOT_BOXES], float)  # (B, 3): x1, y1, z1
# A fallen robot is drawn pitched forward by 90 deg (z' = -x), lifted onto the ground.
_FALLEN_PITCH = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
_FALLEN_LIFT_MM = float(_BOX_HIGH[:, 0].max())


def _robot_to_field(robot: RobotInScene) -> tuple[np.ndarray, np.ndarray]:
    """Rotation and translation from the robot's body box frame into the field frame."""
    c, s = math.cos(robot.theta_rad), math.sin(robot.theta_rad)
    yaw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    offset = np.array([robot.x_mm, robot.y_mm, 0.0])
    if robot.fallen:
        return yaw @ _FALLEN_PITCH, offset + yaw @ np.array([0.0, 0.0, _FALLEN_LIFT_MM])
    return yaw, offset


def occluded(origin_field_mm: np.ndarray, targets_field_mm: np.ndarray,
             robots: tuple[RobotInScene, ...] | list[RobotInScene]) -> np.ndarray:
    """(T,) bool: whether the segment from ``origin`` to each target passes through a box
    of one of ``robots`` before reaching the target (slab test in each robot's frame)."""
    targets = np.atleast_2d(np.asarray(targets_field_mm, float))
    hidden = np.zeros(len(targets), bool)
    origin = np.asarray(origin_field_mm, float)
    for robot in robots:
        rotation, translation = _robot_to_field(robot)
        start = rotation.T @ (origin - translation)  # (3,)
        ends = (targets - translation) @ rotation  # (T, 3), body frame
        direction = ends - start  # (T, 3)
        with np.errstate(divide="ignore", invalid="ignore"):
            inverse = 1.0 / direction[:, None, :]  # (T, 1, 3)
            t0 = (_BOX_LOW[None] - start) * inverse  # (T, B, 3)
            t1 = (_BOX_HIGH[None] - start) * inverse
        # Axis-parallel rays: inside the slab means all t, outside means none.
        parallel = direction[:, None, :] == 0.0
        inside = (start >= _BOX_LOW) & (start <= _BOX_HIGH)  # (B, 3)
        near = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t0, t1))
        far = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t0, t1))
        enter, leave = near.max(axis=2), far.min(axis=2)  # (T, B)
        hits = (enter <= leave) & (leave > 0.0) & (enter < 1.0 - 1e-6)
        hidden |= hits.any(axis=1)
    return hidden


# --------------------------------------------------------------------------- truth
def _to_robot(scene: CameraScene, points_field_mm: np.ndarray) -> np.ndarray:
    c, s = math.cos(scene.theta_rad), math.sin(scene.theta_rad)
    d = np.atleast_2d(points_field_mm)[:, :2] - np.array([scene.x_mm, scene.y_mm])
    return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])


def robot_to_field(scene: CameraScene, points_robot_mm: np.ndarray) -> np.ndarray:
    """(N, 2) robot-frame ground points of the scene's own robot in the field frame."""
    c, s = math.cos(scene.theta_rad), math.sin(scene.theta_rad)
    p = np.atleast_2d(np.asarray(points_robot_mm, float))
    return np.column_stack([scene.x_mm + c * p[:, 0] - s * p[:, 1],
                            scene.y_mm + s * p[:, 0] + c * p[:, 1]])


def field_line_distance_mm(points_field_mm: np.ndarray, field: FieldDimensions = FIELD,
                           ) -> np.ndarray:
    """(N,) distance of ground points to the nearest centre line of a field marking
    (the straight lines and the centre circle)."""
    points = np.atleast_2d(np.asarray(points_field_mm, float))[:, :2]
    segments = np.array(field.line_segments())  # (S, 2, 2)
    start, direction = segments[:, 0], segments[:, 1] - segments[:, 0]
    length2 = np.einsum("sk,sk->s", direction, direction)
    t = np.clip(np.einsum("nsk,sk->ns", points[:, None, :] - start[None], direction) / length2,
                0.0, 1.0)
    nearest = start[None] + t[..., None] * direction[None]
    straight = np.linalg.norm(points[:, None, :] - nearest, axis=2).min(axis=1)
    circle = np.abs(np.hypot(points[:, 0], points[:, 1]) - field.centre_circle_diameter_mm / 2.0)
    return np.minimum(straight, circle)


def _in_view(camera: CameraModel, points_field_mm: np.ndarray, margin_px: float) -> np.ndarray:
    pixels, in_front = camera.project_field_to_pixel(points_field_mm)
    k = camera.intrinsics
    with np.errstate(invalid="ignore"):
        inside = ((pixels[:, 0] >= margin_px - 0.5) & (pixels[:, 0] <= k.width_px - 0.5 - margin_px)
                  & (pixels[:, 1] >= margin_px - 0.5)
                  & (pixels[:, 1] <= k.height_px - 0.5 - margin_px))
    return in_front & inside


def _objects(scene: CameraScene, camera: CameraModel, points_field_mm: np.ndarray,
             margin_px: float, occluders) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Robot-frame positions, distances and visibility of ground-level points."""
    points = np.atleast_2d(np.asarray(points_field_mm, float))
    visible = _in_view(camera, points, margin_px)
    if visible.any():
        visible[visible] = ~occluded(camera.position_field_mm, points[visible], occluders)
    robot = _to_robot(scene, points)
    return robot, np.hypot(robot[:, 0], robot[:, 1]), visible


def frame_truth(scene: CameraScene, camera: CameraModel, field: FieldDimensions = FIELD,
                params: GroundTruthParameters | None = None) -> FrameTruth:
    """What the image of ``camera`` (field-frame model of the rendered image) shows."""
    p = params or GroundTruthParameters()
    robots = scene.robots
    ball = None
    if scene.ball_field_mm is not None:
        centre = np.array([scene.ball_field_mm])
        position, distance, visible = _objects(scene, camera, centre, 0.0, robots)
        depth = float(camera.field_to_camera_points(centre)[0, 0])
        radius_px = (camera.intrinsics.focal_x_px * field.ball_radius_mm / depth if depth > 0.0
                     else math.nan)
        whole = bool(visible[0]) and bool(_in_view(camera, centre, radius_px)[0])
        ball = SeenBall((float(position[0, 0]), float(position[0, 1])), float(distance[0]),
                        bool(visible[0]), radius_px, whole)

    table = field.line_crossings()
    points = np.array([[x, y, 0.0] for x, y, _ in table])
    position, distance, visible = _objects(scene, camera, points, p.margin_px, robots)
    crossings = tuple(SeenCrossing((float(position[i, 0]), float(position[i, 1])),
                                   float(distance[i]), bool(visible[i]), kind)
                      for i, (_, _, kind) in enumerate(table))

    radius = field.centre_circle_diameter_mm / 2.0
    angles = 2.0 * math.pi * np.arange(p.circle_samples) / p.circle_samples
    rim = np.column_stack([radius * np.cos(angles), radius * np.sin(angles),
                           np.zeros(p.circle_samples)])
    _, _, rim_visible = _objects(scene, camera, rim, 0.0, robots)
    centre, centre_distance, _ = _objects(scene, camera, np.zeros((1, 3)), 0.0, robots)
    fraction = float(rim_visible.mean())
    halfway = math.remainder(math.pi / 2.0 - scene.theta_rad, math.pi)
    circle = SeenCircle((float(centre[0, 0]), float(centre[0, 1])), float(centre_distance[0]),
                        fraction >= 1.0 / 3.0, fraction, halfway)

    post_points, sides = [], []
    for goal in (1, -1):
        for (x, y), side in zip(field.goal_post_centres(goal), ("left", "right")):
            post_points.append((x, y, 0.0))
            sides.append(side)
    position, distance, visible = _objects(scene, camera, np.array(post_points), p.margin_px,
                                           robots)
    posts = tuple(SeenPost((float(position[i, 0]), float(position[i, 1])), float(distance[i]),
                           bool(visible[i]), side) for i, side in enumerate(sides))

    marks = np.array([(*field.penalty_mark(goal), 0.0) for goal in (1, -1)])
    position, distance, visible = _objects(scene, camera, marks, p.margin_px, robots)
    penalty_marks = tuple(SeenObject((float(position[i, 0]), float(position[i, 1])),
                                     float(distance[i]), bool(visible[i])) for i in range(2))

    seen_robots = []
    for index, robot in enumerate(robots):
        others = robots[:index] + robots[index + 1:]
        ground = np.array([[robot.x_mm, robot.y_mm, 0.0]])
        position, distance, visible = _objects(scene, camera, ground, 0.0, ())
        if visible[0]:
            probe = np.array([[robot.x_mm, robot.y_mm, p.robot_probe_height_mm]])
            visible[0] = not occluded(camera.position_field_mm, probe, others)[0]
        seen_robots.append(SeenRobot((float(position[0, 0]), float(position[0, 1])),
                                     float(distance[0]), bool(visible[0]), robot.jersey_bgr,
                                     robot.fallen))
    return FrameTruth(ball, crossings, circle, posts, penalty_marks, tuple(seen_robots))
