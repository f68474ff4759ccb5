"""Potential-field path planner: the walk request that takes the robot to a target pose
around the robots, goal posts, ball and penalty area in its way (Nao Devils 2011, 4.3).

Forces in the field frame, dimensionless (1: the full attraction far from the target):

- the target attracts, linearly up to ``attraction_saturation_mm`` away, constantly beyond;
- each obstacle repels with the gradient of an elliptic Gaussian exp(-m^2 / 2) (m: the
  Mahalanobis distance). Its size (both radii and the clearance) is
  ``obstacle_edge_sigmas`` sigmas across, where it pushes with ``obstacle_edge_push``; a
  robot's ellipse is stretched along the line to the target and widened by the robot's
  covariance (an uncertain robot pushes as hard, but from farther), goal posts and the
  ball are circles. An obstacle ahead also pushes sideways, away from the side of the
  line it stands on (its push turned by 90 degrees; exactly on the line: to the right),
  so the robot walks around it rather than stopping in front of it;
- robots with less free space between them than the own body and twice the clearance
  are first merged into one circle enclosing them, so that the robot neither squeezes
  between them nor stops in a local minimum there; robots already that close to the own
  body are left out of the merging (a robot standing in a row of teammates would be inside
  their merged circle and pushed about by it);
- for field players the own penalty area pushes out at its border (the robot's edge), and
  along the border towards the target while the way there leads into the area;
- every repulsion fades quadratically within ``target_fade_mm`` of the target, so the
  attraction wins there and a free target is reached;
- the field lines push inward once the robot's edge comes within ``field_border_margin_mm``
  of them (not faded: a robot outside is penalized for leaving the field); a robot map
  entry's position uncertainty counts up to ``max_obstacle_std_mm``.

The field is evaluated once, at the after-preview pose (where the robot will be when the
walk executes the request, about 1 s late), and the speed is in that pose's robot frame:
along the force as fast as the walk's limits allow, slower as the attraction falls near
the target. Far from the target the robot faces its motion, near it the target heading.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
from msgspec import Struct

from match_runtime.field import FIELD, FieldDimensions
from match_runtime.messages import Pose2D
from robot_agent.geometry import compose, wrap_angle
from robot_agent.representations import ZERO_POSE, ZERO_SPEED, Speed2D, TrackedRobot, Vec2

LookAtKind = Literal["target", "robot", "goal_post", "ball"]
_KINDS: tuple[LookAtKind, ...] = ("robot", "goal_post", "ball")  # the obstacle table's kinds


class PathPlannerParameters(Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    robot_radius_mm: float = 150.0  # the own body's and a standing robot's footprint
    fallen_robot_radius_mm: float = 300.0  # a robot lying on the ground
    clearance_mm: float = 100.0  # free space wanted between bodies (widens every repulsion)
    ball_clearance_mm: float = 100.0  # between the own body and a ball to walk around
    attraction_saturation_mm: float = 400.0  # the attraction is constant beyond
    obstacle_edge_push: float = 1.5  # an obstacle's push at its size across, in attractions
    obstacle_edge_sigmas: float = 2.0  # an obstacle's size (radii and clearance) in sigmas
    obstacle_stretch: float = 2.0  # a robot's ellipse: along / across the line to the target
    circulation_gain: float = 1.5  # sideways push per push of an obstacle straight ahead
    penalty_area_push: float = 1.5  # at and inside the own penalty area's border
    penalty_area_sigma_mm: float = 100.0  # decay of that push outside the border
    target_fade_mm: float = 400.0  # repulsions fade within this distance of the target
    field_border_push: float = 1.5  # at the field lines, growing linearly over the margin
    field_border_margin_mm: float = 300.0  # from the robot's edge to the lines
    max_obstacle_std_mm: float = 300.0  # a robot map entry's position std counts up to this
    heading_near_mm: float = 300.0  # closer: turn to the target heading
    heading_far_mm: float = 1000.0  # farther: face the direction of motion (blend between)
    turn_gain_per_s: float = 2.0  # rad/s per rad of heading error
    at_target_distance_mm: float = 50.0
    at_target_angle_rad: float = 0.1
    max_forward_mmps: float = 350.0
    max_backward_mmps: float = 150.0
    max_sideways_mmps: float = 150.0
    max_turn_radps: float = 1.2

    def __post_init__(self) -> None:
        for name in self.__struct_fields__:
            if not getattr(self, name) > 0:
                raise ValueError(f"PathPlannerParameters.{name} must be > 0")
        if self.obstacle_stretch < 1.0:
            raise ValueError("PathPlannerParameters.obstacle_stretch must be >= 1 (along >= across)")
        if self.heading_far_mm <= self.heading_near_mm:
            raise ValueError("PathPlannerParameters.heading_far_mm must be > heading_near_mm")
        if self.at_target_angle_rad >= math.pi:
            raise ValueError("PathPlannerParameters.at_target_angle_rad must be < pi")


class PathRequest(Struct, frozen=True, kw_only=True):
    """The planner's answer for one cognition frame."""

    speed_robot: Speed2D  # in the after-preview robot frame, within the limits
    direction_field_rad: float  # of the descent (the total force) at the after-preview pose
    at_target: bool  # within the position and heading tolerances: speed zero
    look_at_field_mm: Vec2  # keep in sight: the nearest obstacle in the way, else the target
    look_at: LookAtKind


def merge_close_obstacles(centres_mm: np.ndarray, radii_mm: np.ndarray, covariances_mm2: np.ndarray,
                          pass_gap_mm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Circles (n x 2 centres, n radii, n x 3 covariances xx, xy, yy) with every group
    closer than ``pass_gap_mm`` edge to edge (transitively) replaced by one circle about
    the group's mean that encloses its members, with their mean covariance."""
    while len(radii_mm) > 1:
        offsets = centres_mm[:, None, :] - centres_mm[None, :, :]
        gaps = np.hypot(offsets[..., 0], offsets[..., 1]) - radii_mm[:, None] - radii_mm[None, :]
        reach = gaps < pass_gap_mm  # the diagonal included
        if reach.sum() == len(radii_mm):
            break
        closure = reach.astype(float)
        for _ in range(math.ceil(math.log2(len(radii_mm)))):  # paths of any length by squaring
            closure = np.minimum(closure @ closure, 1.0)
        first = closure.argmax(axis=1)  # each obstacle's lowest-index group member
        roots = np.flatnonzero(first == np.arange(len(first)))
        members = closure[roots]  # groups x obstacles, 0 / 1
        counts = members.sum(axis=1)
        centres = members @ centres_mm / counts[:, None]
        covariances = members @ covariances_mm2 / counts[:, None]
        own = centres[np.searchsorted(roots, first)]
        spread = np.hypot(centres_mm[:, 0] - own[:, 0], centres_mm[:, 1] - own[:, 1]) + radii_mm
        centres_mm, radii_mm, covariances_mm2 = centres, (members * spread).max(axis=1), covariances
    return centres_mm, radii_mm, covariances_mm2


# Columns of the obstacle table: centre, repulsion size (mm), stretch along the line to the
# target, covariance (xx, xy, yy, mm^2), kind (index into _KINDS).
_X, _Y, _SIZE, _STRETCH, _CXX, _CXY, _CYY, _KIND = range(8)


class PathPlanner:
    """Evaluates the potential field for one robot; stateless between calls."""

    def __init__(self, params: PathPlannerParameters = PathPlannerParameters(),
                 field: FieldDimensions = FIELD) -> None:
        self.params = params
        self.field = field
        p = params
        post_size = p.robot_radius_mm + field.goal_post_diameter_mm / 2 + p.clearance_mm
        self._posts = np.array([(x, y, post_size, 1.0, 0.0, 0.0, 0.0, 1.0)
                                for side in (-1, 1) for x, y in field.goal_post_centres(side)])
        self._ball_size_mm = p.robot_radius_mm + field.ball_radius_mm + p.ball_clearance_mm
        edge = p.obstacle_edge_sigmas
        self._push_scale = p.obstacle_edge_push / (edge * math.exp(-edge * edge / 2))
        x_goal = field.half_length_mm
        self._penalty_x_mm = (x_goal - field.penalty_area_depth_mm, x_goal)  # of the area at +x
        self._penalty_half_width_mm = field.penalty_area_width_mm / 2

    def plan(self, pose_field: Pose2D, target_field: Pose2D, robots: Sequence[TrackedRobot] = (), *,
             after_preview_robot: Pose2D = ZERO_POSE, ball_field_mm: Vec2 | None = None,
             own_penalty_area_side: int = 0) -> PathRequest:
        """The walk request towards ``target_field`` from ``pose_field``.

        ``robots``: the other robots (a robot map); ``after_preview_robot``: where the walk
        will have taken the robot when this request takes effect, relative to it now;
        ``ball_field_mm``: the ball to walk around (None: the ball is no obstacle);
        ``own_penalty_area_side``: +1 / -1 the own penalty area at +x / -x repels (field
        players), 0 none (the goalie).
        """
        if own_penalty_area_side not in (-1, 0, 1):
            raise ValueError("own_penalty_area_side must be -1, 0 or +1")
        p = self.params
        at = compose(pose_field, after_preview_robot)
        dx, dy = target_field.x_mm - at.x_mm, target_field.y_mm - at.y_mm
        distance = math.hypot(dx, dy)
        if distance > 0.0:
            ux, uy = dx / distance, dy / distance
        else:
            ux, uy = math.cos(target_field.theta_rad), math.sin(target_field.theta_rad)

        obstacles = self._obstacles(robots, ball_field_mm, (at.x_mm, at.y_mm))
        rep_x, rep_y = self._repulsion(at.x_mm, at.y_mm, ux, uy, obstacles)
        if own_penalty_area_side:
            pen_x, pen_y = self._penalty_area_push(at.x_mm, at.y_mm, own_penalty_area_side, ux, uy)
            rep_x, rep_y = rep_x + pen_x, rep_y + pen_y
        border_x, border_y = self._field_border_push(at.x_mm, at.y_mm)
        attraction = min(distance / p.attraction_saturation_mm, 1.0)
        fade = min(distance / p.target_fade_mm, 1.0) ** 2
        fx = attraction * ux + fade * rep_x + border_x  # the border does not fade: targets
        fy = attraction * uy + fade * rep_y + border_y  # lie on the field
        direction = math.atan2(fy, fx) if fx or fy else at.theta_rad

        look_at, look_kind = self._look_at(at.x_mm, at.y_mm, ux, uy, distance, obstacles)
        look = dict(direction_field_rad=direction, look_at_field_mm=look_at, look_at=look_kind)
        heading_error = wrap_angle(target_field.theta_rad - at.theta_rad)
        if distance < p.at_target_distance_mm and abs(heading_error) < p.at_target_angle_rad:
            return PathRequest(speed_robot=ZERO_SPEED, at_target=True, **look)
        speed = self._speed(at.theta_rad, target_field.theta_rad, direction,
                            min(math.hypot(fx, fy), 1.0), distance)
        return PathRequest(speed_robot=speed, at_target=False, **look)

    def _obstacles(self, robots: Sequence[TrackedRobot], ball_field_mm: Vec2 | None,
                   own_mm: tuple[float, float]) -> np.ndarray:
        """The obstacle table (see _X ...): the merged robots, the goal posts, the ball."""
        p = self.params
        blocks = [self._posts]
        if ball_field_mm is not None:
            blocks.append(np.array([(*ball_field_mm, self._ball_size_mm, 1.0, 0.0, 0.0, 0.0, 2.0)]))
        if robots:
            rows = np.array([(*r.position_field_mm, p.fallen_robot_radius_mm if r.fallen else p.robot_radius_mm,
                              *r.covariance_field_mm2) for r in robots])
            # an entry more uncertain than that says little about where the robot is, and
            # its widened ellipse would push from metres away
            variance = np.maximum((rows[:, 3] + rows[:, 5]) / 2, 1e-9)
            rows[:, 3:] *= np.minimum(1.0, p.max_obstacle_std_mm ** 2 / variance)[:, None]
            gap = 2 * (p.robot_radius_mm + p.clearance_mm)
            near = (np.hypot(rows[:, 0] - own_mm[0], rows[:, 1] - own_mm[1])
                    - rows[:, 2] - p.robot_radius_mm) < gap
            centres, radii, covariances = merge_close_obstacles(
                rows[~near, :2], rows[~near, 2], rows[~near, 3:], gap)
            centres = np.concatenate([centres, rows[near, :2]])
            radii = np.concatenate([radii, rows[near, 2]])
            covariances = np.concatenate([covariances, rows[near, 3:]])
            table = np.zeros((len(radii), 8))
            table[:, :2], table[:, _CXX:_KIND] = centres, covariances
            table[:, _SIZE] = p.robot_radius_mm + radii + p.clearance_mm
            table[:, _STRETCH] = p.obstacle_stretch
            blocks.append(table)
        return np.concatenate(blocks) if len(blocks) > 1 else blocks[0]

    def _repulsion(self, x_mm: float, y_mm: float, ux: float, uy: float, obstacles: np.ndarray
                   ) -> tuple[float, float]:
        """The summed push of the obstacles at (x, y), the line to the target along (ux, uy)."""
        p = self.params
        cx, cy, sizes, stretch, cxx, cxy, cyy, _ = obstacles.T
        sigmas2 = (sizes / p.obstacle_edge_sigmas) ** 2
        along2 = stretch * stretch * sigmas2
        sxx = along2 * (ux * ux) + sigmas2 * (uy * uy) + cxx
        sxy = (along2 - sigmas2) * (ux * uy) + cxy
        syy = along2 * (uy * uy) + sigmas2 * (ux * ux) + cyy
        rx, ry = x_mm - cx, y_mm - cy
        det = sxx * syy - sxy * sxy
        ix, iy = (syy * rx - sxy * ry) / det, (sxx * ry - sxy * rx) / det  # Sigma^-1 r
        mahalanobis2 = rx * ix + ry * iy
        half_trace = (sxx + syy) / 2
        sigma_across = np.sqrt(half_trace - np.sqrt((sxx - half_trace) ** 2 + sxy * sxy))
        scale = self._push_scale * sigma_across * np.exp(-mahalanobis2 / 2)
        # Ahead (cos of the bearing, > 0) an obstacle also pushes sideways: its push
        # turned by +-90 degrees, away from the side of the line it stands on.
        ahead = np.maximum(-(ux * rx + uy * ry) / np.maximum(np.hypot(rx, ry), 1e-9), 0.0)
        turn = p.circulation_gain * ahead * np.where(uy * rx - ux * ry >= 0.0, 1.0, -1.0)
        gx, gy = scale * ix, scale * iy
        return float(gx.sum() - gy @ turn), float(gy.sum() + gx @ turn)

    def _penalty_area_push(self, x_mm: float, y_mm: float, side: int, ux: float, uy: float
                           ) -> tuple[float, float]:
        """Outward push of the own penalty area, its border moved out by the robot radius;
        outside it, while the way to the target (ux, uy) leads into the area, also along the
        border towards the target (as the circulation around robots: no standstill at it)."""
        p = self.params
        x0, x1 = sorted((side * self._penalty_x_mm[0], side * self._penalty_x_mm[1]))
        half_width = self._penalty_half_width_mm
        out_x = x_mm - min(max(x_mm, x0), x1)
        out_y = y_mm - min(max(y_mm, -half_width), half_width)
        gap = math.hypot(out_x, out_y)
        if gap > 0.0:
            clear = max(gap - p.robot_radius_mm, 0.0)
            push = p.penalty_area_push * math.exp(-0.5 * (clear / p.penalty_area_sigma_mm) ** 2)
            nx, ny = out_x / gap, out_y / gap
            into = max(-(nx * ux + ny * uy), 0.0)
            # beside the area: round it on the field's side (behind it is the goal line);
            # before it: on the target's side
            towards = side * ny if abs(ny) > abs(nx) else -ny * ux + nx * uy
            tx, ty = (-ny, nx) if towards >= 0.0 else (ny, -nx)
            slide = p.circulation_gain * into * push
            return nx * push + tx * slide, ny * push + ty * slide
        exits = ((x_mm - x0, (-1.0, 0.0)), (x1 - x_mm, (1.0, 0.0)),
                 (y_mm + half_width, (0.0, -1.0)), (half_width - y_mm, (0.0, 1.0)))
        nx, ny = min(exits)[1]  # inside: out over the nearest side
        return nx * p.penalty_area_push, ny * p.penalty_area_push

    def _field_border_push(self, x_mm: float, y_mm: float) -> tuple[float, float]:
        """Inward push where the robot's edge comes within ``field_border_margin_mm`` of the
        field lines' outer edge (a robot beyond them is penalized for leaving the field)."""
        p, field = self.params, self.field
        push = [0.0, 0.0]
        for axis, (value, half) in enumerate(((x_mm, field.half_length_mm),
                                               (y_mm, field.half_width_mm))):
            inside = half - abs(value) - p.robot_radius_mm  # the robot's edge to the line
            if inside < p.field_border_margin_mm:
                depth = (p.field_border_margin_mm - inside) / p.field_border_margin_mm
                push[axis] = -math.copysign(p.field_border_push * min(depth, 1.0), value)
        return push[0], push[1]

    @staticmethod
    def _look_at(x_mm: float, y_mm: float, ux: float, uy: float, distance: float,
                 obstacles: np.ndarray) -> tuple[Vec2, LookAtKind]:
        """The nearest obstacle the straight way to the target would come within its size
        of, else the target."""
        ox, oy = obstacles[:, _X] - x_mm, obstacles[:, _Y] - y_mm
        ahead = ox * ux + oy * uy
        in_way = (ahead > 0.0) & (ahead < distance) & (np.abs(ux * oy - uy * ox) < obstacles[:, _SIZE])
        if not in_way.any():
            return (x_mm + ux * distance, y_mm + uy * distance), "target"
        nearest = obstacles[int(np.where(in_way, ahead, np.inf).argmin())]
        return (float(nearest[_X]), float(nearest[_Y])), _KINDS[int(nearest[_KIND])]

    def _speed(self, heading_rad: float, target_heading_rad: float, direction_field_rad: float,
               fraction: float, distance_mm: float) -> Speed2D:
        """Walk along ``direction_field_rad`` at ``fraction`` of the walk's limit in that
        direction; turn to the motion far from the target, to its heading near it."""
        p = self.params
        local = direction_field_rad - heading_rad
        ex, ey = math.cos(local), math.sin(local)
        reach = min(((p.max_forward_mmps if ex > 0 else p.max_backward_mmps) / abs(ex)) if ex else math.inf,
                    (p.max_sideways_mmps / abs(ey)) if ey else math.inf)
        blend = min(max((distance_mm - p.heading_near_mm) / (p.heading_far_mm - p.heading_near_mm), 0.0), 1.0)
        desired = target_heading_rad + blend * wrap_angle(direction_field_rad - target_heading_rad)
        turn = p.turn_gain_per_s * wrap_angle(desired - heading_rad)
        return Speed2D(fraction * reach * ex, fraction * reach * ey,
                       min(max(turn, -p.max_turn_radps), p.max_turn_radps))
