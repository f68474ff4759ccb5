"""``spl bench vision``: the vision pipeline on rendered frames against ground truth.

Each frame: a random own pose on the carpet, random head yaw and pitch within the Nao's
joint limits, the top or bottom camera (even chance), a populated field (the ball and 9
other robots of two teams; in ``ball_near_fraction`` of the frames the ball is put into
the image at a distance uniform up to 6 m if a few tries find such a place, else it lies
anywhere on the field), rendered by the
camera renderer; the pipeline gets the image and the camera model in the robot frame
built from the head joints and torso height (vision.camera_matrix), as on the robot.
Detections are matched one to one to the ground truth (vision.ground_truth) by
position, with a gate that grows with the true distance; recall counts the visible
objects found, precision the detections that belong to a real object of that type
(visible or not: a ball half hidden behind a robot is no false positive).

Variants: ``noisy`` adds Gaussian noise (6 levels) and a 3 px motion blur in a random
direction per frame; ``dark`` scales the light by 0.7 and uses the colour-table-less
classifier. The scenes depend on the seed and the frame index only, so all variants see
the same scenes. Timing (``frame_ms_320x240``) is the median CPU time of the thread
running ``VisionPipeline.process`` per frame (the render is not counted): CPU time and
the median, because the bench shares its cores with other work; the details have the
CPU time per stage and the wall time per frame. Everything else is deterministic.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np
from msgspec import Struct
from scipy.optimize import linear_sum_assignment

from match_runtime.field import FIELD, FieldDimensions
from robot_agent.hardware.camera.camera_model import CameraIntrinsics, CameraModel
from robot_agent.hardware.camera.renderer import CameraImageParameters, CameraRenderer
from robot_agent.hardware.camera.scene import CameraScene, RobotInScene, default_jersey_bgr
from robot_agent.motion_engine.nao_model import JOINT_INDEX, JOINT_MAX, JOINT_MIN
from robot_agent.vision.camera_matrix import camera_model_from_sensors
from robot_agent.vision.ground_truth import (
    FrameTruth,
    SeenObject,
    field_line_distance_mm,
    frame_truth,
    robot_to_field,
)
from robot_agent.representations import FieldLinePercepts
from robot_agent.vision.percepts import VisionPercepts
from robot_agent.vision.pipeline import ClassifierName, VisionPipeline

BANDS_MM = ((0.0, 1000.0), (1000.0, 2000.0), (2000.0, 3000.0), (3000.0, 5000.0),
            (5000.0, math.inf))
BAND_NAMES = ("0-1m", "1-2m", "2-3m", "3-5m", ">5m")
HEAD_YAW_LIMITS_RAD = (float(JOINT_MIN[JOINT_INDEX["HeadYaw"]]),
                       float(JOINT_MAX[JOINT_INDEX["HeadYaw"]]))
HEAD_PITCH_LIMITS_RAD = (float(JOINT_MIN[JOINT_INDEX["HeadPitch"]]),
                         float(JOINT_MAX[JOINT_INDEX["HeadPitch"]]))
CHI2_2DOF_95 = 5.991
SUMMARY_KEYS = ("ball_recall_3m", "ball_recall_5m", "ball_precision", "crossing_type_accuracy",
                "center_circle_recall", "center_circle_error_mm_2m", "goal_post_error_rel",
                "frame_ms_320x240")


class Percept(Protocol):
    """What every percept type has (BallPercept, GoalPostPercept, ...)."""

    position_robot_mm: tuple[float, float]
    covariance_robot_mm2: tuple[float, float, float]


class Gate(Struct, frozen=True, forbid_unknown_fields=True):
    """A detection matches an object within ``base_mm + fraction * true distance``."""

    base_mm: float
    fraction: float

    def __post_init__(self) -> None:
        if not (self.base_mm > 0.0 and 0.0 <= self.fraction <= 1.0):
            raise ValueError("a gate needs base_mm > 0 and fraction within 0..1")

    def radius_mm(self, distance_mm: np.ndarray) -> np.ndarray:
        return self.base_mm + self.fraction * np.asarray(distance_mm, float)


class VisionBenchParameters(Struct, frozen=True, forbid_unknown_fields=True):
    other_robots: int = 9
    ball_near_fraction: float = 0.75  # frames with the ball placed in front of the camera
    ball_near_max_mm: float = 6000.0
    ball_placement_attempts: int = 12  # tries to put the ball into the image, then anywhere
    robot_clearance_mm: float = 300.0  # robots keep this far from each other and the ball
    noise_sigma_levels: float = 6.0  # noisy variant
    motion_blur_px: float = 3.0  # noisy variant
    dark_brightness: float = 0.7  # dark variant
    ball_gate: Gate = Gate(base_mm=150.0, fraction=0.15)
    crossing_gate: Gate = Gate(base_mm=150.0, fraction=0.1)  # crossings lie >= 600 mm apart
    circle_gate: Gate = Gate(base_mm=300.0, fraction=0.15)
    post_gate: Gate = Gate(base_mm=250.0, fraction=0.15)
    mark_gate: Gate = Gate(base_mm=200.0, fraction=0.15)
    robot_gate: Gate = Gate(base_mm=300.0, fraction=0.2)
    line_gate: Gate = Gate(base_mm=100.0, fraction=0.05)  # ends and middle of a line segment
    circle_error_range_mm: float = 2000.0  # center_circle_error_mm_2m: centres this close

    def __post_init__(self) -> None:
        if not 0 <= self.other_robots <= 20:
            raise ValueError("other_robots must be within 0..20")
        if not 1 <= self.ball_placement_attempts <= 100:
            raise ValueError("ball_placement_attempts must be within 1..100")
        if not 0.0 <= self.ball_near_fraction <= 1.0:
            raise ValueError("ball_near_fraction must be within 0..1")
        for name in ("ball_near_max_mm", "robot_clearance_mm", "circle_error_range_mm"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0")
        if not 0.0 < self.dark_brightness <= 1.0:
            raise ValueError("dark_brightness must be within (0, 1]")
        if self.noise_sigma_levels < 0.0 or self.motion_blur_px < 0.0:
            raise ValueError("noise_sigma_levels and motion_blur_px must be >= 0")


# --------------------------------------------------------------------------- scenes
@dataclass(frozen=True)
class BenchFrame:
    scene: CameraScene
    camera: str  # "top" or "bottom"
    teams: tuple[int, ...]  # team (1 or 2) of each robot in scene.robots
    blur_direction_deg: float


def _free(point: tuple[float, float], taken: list[tuple[float, float]], clearance: float) -> bool:
    return all(math.hypot(point[0] - x, point[1] - y) >= clearance for x, y in taken)


def random_frame(rng: np.random.Generator, params: VisionBenchParameters,
                 intrinsics: CameraIntrinsics, field_dims: FieldDimensions = FIELD) -> BenchFrame:
    """One bench frame: own pose, head, camera, ball, other robots (see the module doc)."""
    hl, hw, border = field_dims.half_length_mm, field_dims.half_width_mm, field_dims.border_mm
    x = float(rng.uniform(-hl - border / 2, hl + border / 2))
    y = float(rng.uniform(-hw - border / 2, hw + border / 2))
    theta = float(rng.uniform(-math.pi, math.pi))
    yaw = float(rng.uniform(*HEAD_YAW_LIMITS_RAD))
    pitch = float(rng.uniform(*HEAD_PITCH_LIMITS_RAD))
    camera = "top" if rng.random() < 0.5 else "bottom"
    clearance = params.robot_clearance_mm
    ball = None
    if rng.random() < params.ball_near_fraction:  # in the image, at a uniform distance
        model = CameraModel.for_nao(camera, intrinsics, torso_x_mm=x, torso_y_mm=y,
                                    torso_theta_rad=theta, head_yaw_rad=yaw,
                                    head_pitch_rad=pitch)
        half_opening = intrinsics.horizontal_opening_rad / 2.0
        for _ in range(params.ball_placement_attempts):
            distance = float(rng.uniform(clearance, params.ball_near_max_mm))
            bearing = theta + yaw + float(rng.uniform(-half_opening, half_opening))
            point = (x + distance * math.cos(bearing), y + distance * math.sin(bearing))
            pixel, in_front = model.project_field_to_pixel(
                np.array([*point, field_dims.ball_radius_mm]))
            if (in_front and intrinsics.in_image(pixel)
                    and abs(point[0]) <= hl and abs(point[1]) <= hw):  # on the field
                ball = (float(point[0]), float(point[1]))
                break
    if ball is None:
        ball = (float(rng.uniform(-hl, hl)), float(rng.uniform(-hw, hw)))
    taken = [(x, y), ball]
    robots, teams = [], []
    for index in range(params.other_robots):
        for _ in range(100):
            spot = (float(rng.uniform(-hl, hl)), float(rng.uniform(-hw, hw)))
            if _free(spot, taken, clearance):
                break
        taken.append(spot)
        team, player = 1 + index % 2, 1 + index // 2
        robots.append(RobotInScene(spot[0], spot[1], float(rng.uniform(-math.pi, math.pi)),
                                   default_jersey_bgr(team, player), bool(rng.random() < 0.1)))
        teams.append(team)
    scene = CameraScene(x, y, theta, head_yaw_rad=yaw, head_pitch_rad=pitch,
                        ball_field_mm=(ball[0], ball[1], field_dims.ball_radius_mm),
                        robots=tuple(robots))
    return BenchFrame(scene, camera, tuple(teams), float(rng.uniform(0.0, 180.0)))


# --------------------------------------------------------------------------- matching
def match_one_to_one(detections_mm: np.ndarray, truths_mm: np.ndarray,
                     truth_distance_mm: np.ndarray, gate: Gate) -> list[tuple[int, int]]:
    """(detection, truth) index pairs of a minimum-total-error assignment within the gate."""
    detections = np.asarray(detections_mm, float).reshape(-1, 2)
    truths = np.asarray(truths_mm, float).reshape(-1, 2)
    if len(detections) == 0 or len(truths) == 0:
        return []
    error = np.linalg.norm(detections[:, None, :] - truths[None, :, :], axis=2)
    allowed = error <= gate.radius_mm(truth_distance_mm)[None, :]
    cost = np.where(allowed, error, 1e9)
    rows, columns = linear_sum_assignment(cost)
    return [(int(r), int(c)) for r, c in zip(rows, columns) if allowed[r, c]]


def _band(distance_mm: float) -> int:
    for index, (low, high) in enumerate(BANDS_MM):
        if low <= distance_mm < high:
            return index
    return len(BANDS_MM) - 1


@dataclass
class TypeTally:
    """Recall, precision and position error by distance band of one percept type."""

    visible: list[int] = field(default_factory=lambda: [0] * len(BANDS_MM))
    found: list[int] = field(default_factory=lambda: [0] * len(BANDS_MM))
    errors_mm: list[list[float]] = field(default_factory=lambda: [[] for _ in BANDS_MM])
    relative_errors: list[float] = field(default_factory=list)
    detections: int = 0
    true_detections: int = 0
    attribute_checked: int = 0  # kind / side / team, where the detection states one
    attribute_correct: int = 0
    nees: list[float] = field(default_factory=list)  # squared Mahalanobis errors (2 dof)

    def add(self, detections: Sequence[Percept], truths: Sequence[SeenObject], gate: Gate,
            attribute: Callable[[int, int], bool | None] | None = None) -> None:
        """One frame's detections against all objects of the type (visible or not)."""
        self.detections += len(detections)
        for truth in truths:
            if truth.visible:
                self.visible[_band(truth.distance_mm)] += 1
        if not truths or not detections:
            return
        positions = np.array([t.position_robot_mm for t in truths])
        distances = np.array([t.distance_mm for t in truths])
        found = np.array([d.position_robot_mm for d in detections])
        for d, t in match_one_to_one(found, positions, distances, gate):
            self.true_detections += 1
            truth = truths[t]
            if attribute is not None:
                verdict = attribute(d, t)
                if verdict is not None:
                    self.attribute_checked += 1
                    self.attribute_correct += int(verdict)
            if not truth.visible:
                continue
            offset = found[d] - positions[t]
            error = float(np.hypot(*offset))
            band = _band(truth.distance_mm)
            self.found[band] += 1
            self.errors_mm[band].append(error)
            self.relative_errors.append(error / max(truth.distance_mm, 1.0))
            xx, xy, yy = detections[d].covariance_robot_mm2
            determinant = xx * yy - xy * xy
            if determinant > 0.0:  # squared Mahalanobis distance of the error
                self.nees.append(float((yy * offset[0] ** 2 - 2.0 * xy * offset[0] * offset[1]
                                        + xx * offset[1] ** 2) / determinant))

    def recall_within(self, max_mm: float) -> float | None:
        bands = [i for i, (_, high) in enumerate(BANDS_MM) if high <= max_mm]
        visible = sum(self.visible[i] for i in bands)
        return sum(self.found[i] for i in bands) / visible if visible else None

    def precision(self) -> float | None:
        return self.true_detections / self.detections if self.detections else None

    def report(self) -> dict:
        bands = {}
        for i, name in enumerate(BAND_NAMES):
            errors = self.errors_mm[i]
            bands[name] = {
                "visible": self.visible[i], "found": self.found[i],
                "recall": self.found[i] / self.visible[i] if self.visible[i] else None,
                "error_mm_mean": float(np.mean(errors)) if errors else None,
                "error_mm_median": float(np.median(errors)) if errors else None,
            }
        return {"bands": bands, "detections": self.detections,
                "true_detections": self.true_detections, "precision": self.precision(),
                "relative_error_mean": (float(np.mean(self.relative_errors))
                                        if self.relative_errors else None),
                # Consistent covariances: mean 2, 95 % within chi2(2) = 5.99.
                "nees_mean": float(np.mean(self.nees)) if self.nees else None,
                "nees_within_95": (float(np.mean(np.array(self.nees) <= CHI2_2DOF_95))
                                   if self.nees else None),
                "attribute_checked": self.attribute_checked,
                "attribute_accuracy": (self.attribute_correct / self.attribute_checked
                                       if self.attribute_checked else None)}


@dataclass
class LineTally:
    """Field line segments: how many lie on a real marking, and how far off, by band (of
    the distance to the segment's middle)."""

    detections: list[int] = field(default_factory=lambda: [0] * len(BANDS_MM))
    on_marking: list[int] = field(default_factory=lambda: [0] * len(BANDS_MM))
    offsets_mm: list[list[float]] = field(default_factory=lambda: [[] for _ in BANDS_MM])

    def add(self, lines: FieldLinePercepts, scene: CameraScene, gate: Gate) -> None:
        for line in lines.lines:
            ends = np.array([line.start_robot_mm, line.end_robot_mm])
            probes = np.vstack([ends, ends.mean(axis=0)])  # both ends and the middle
            distance = float(np.hypot(*probes[2]))
            offset = float(field_line_distance_mm(robot_to_field(scene, probes)).max())
            band = _band(distance)
            self.detections[band] += 1
            if offset <= float(gate.radius_mm(distance)):
                self.on_marking[band] += 1
                self.offsets_mm[band].append(offset)

    def report(self) -> dict:
        total = sum(self.detections)
        return {"detections": total,
                "precision": sum(self.on_marking) / total if total else None,
                "bands": {name: {"detections": self.detections[i],
                                 "on_marking": self.on_marking[i],
                                 "offset_mm_mean": (float(np.mean(self.offsets_mm[i]))
                                                    if self.offsets_mm[i] else None)}
                          for i, name in enumerate(BAND_NAMES)}}


@dataclass
class VisionTally:
    ball: TypeTally = field(default_factory=TypeTally)
    ball_whole: TypeTally = field(default_factory=TypeTally)  # visible: the whole disc in view
    crossings: TypeTally = field(default_factory=TypeTally)
    circle: TypeTally = field(default_factory=TypeTally)
    posts: TypeTally = field(default_factory=TypeTally)
    penalty_marks: TypeTally = field(default_factory=TypeTally)
    robots: TypeTally = field(default_factory=TypeTally)
    lines: LineTally = field(default_factory=LineTally)
    unknown_crossings: int = 0  # seen, but of a kind the line finder could not tell
    frame_cpu_ms: list[float] = field(default_factory=list)  # CPU time of the thread
    frame_wall_ms: list[float] = field(default_factory=list)
    stage_ms: dict[str, list[float]] = field(default_factory=dict)

    def add(self, percepts: VisionPercepts, truth: FrameTruth, frame: BenchFrame,
            params: VisionBenchParameters) -> None:
        balls = percepts.balls.balls
        self.ball.add(balls, [truth.ball] if truth.ball is not None else [], params.ball_gate)
        self.ball_whole.add(balls, [replace(truth.ball, visible=truth.ball.whole_in_image)]
                            if truth.ball is not None else [], params.ball_gate)
        crossings = percepts.crossings.crossings
        self.unknown_crossings += percepts.unknown_crossings
        self.crossings.add(crossings, truth.crossings,
                           params.crossing_gate,
                           lambda d, t: crossings[d].kind == truth.crossings[t].kind)
        circle = percepts.circle.circle
        self.circle.add([circle] if circle is not None else [],
                        [truth.circle], params.circle_gate)
        posts = percepts.goal_posts.posts
        self.posts.add(posts, truth.posts, params.post_gate,
                       lambda d, t: (None if posts[d].side == "unknown"
                                     else posts[d].side == truth.posts[t].side))
        mark = percepts.penalty_mark.mark
        self.penalty_marks.add([mark] if mark is not None else [],
                               truth.penalty_marks, params.mark_gate)
        robots = percepts.robots.robots
        self.robots.add(robots, truth.robots, params.robot_gate,
                        lambda d, t: robots[d].team == frame.teams[t])
        self.lines.add(percepts.lines, frame.scene, params.line_gate)
        for stage, ms in percepts.stage_ms.items():
            self.stage_ms.setdefault(stage, []).append(ms)

    def summary(self, params: VisionBenchParameters) -> dict:
        """The issue's figures (None where nothing was there to measure)."""
        near_circle_errors = [e for i, (_, high) in enumerate(BANDS_MM)
                              if high <= params.circle_error_range_mm
                              for e in self.circle.errors_mm[i]]
        return {
            "ball_recall_3m": self.ball.recall_within(3000.0),
            "ball_recall_5m": self.ball.recall_within(5000.0),
            "ball_precision": self.ball.precision(),
            "crossing_type_accuracy": self.crossings.report()["attribute_accuracy"],
            "center_circle_recall": self.circle.recall_within(math.inf),
            "center_circle_error_mm_2m": (float(np.mean(near_circle_errors))
                                          if near_circle_errors else None),
            "goal_post_error_rel": self.posts.report()["relative_error_mean"],
            "frame_ms_320x240": float(np.median(self.frame_cpu_ms)) if self.frame_cpu_ms else None,
        }

    def details(self) -> dict:
        cpu = np.array(self.frame_cpu_ms) if self.frame_cpu_ms else np.zeros(1)
        wall = np.array(self.frame_wall_ms) if self.frame_wall_ms else np.zeros(1)
        return {
            "ball": self.ball.report(), "ball_whole_in_image": self.ball_whole.report(),
            "line_crossings": self.crossings.report(),
            "line_crossings_unknown_kind": self.unknown_crossings,
            "center_circle": self.circle.report(), "goal_posts": self.posts.report(),
            "penalty_marks": self.penalty_marks.report(), "robots": self.robots.report(),
            "field_lines": self.lines.report(),
            "frame_cpu_ms": {"mean": float(cpu.mean()), "median": float(np.median(cpu)),
                             "p90": float(np.percentile(cpu, 90))},
            "frame_wall_ms": {"mean": float(wall.mean()), "median": float(np.median(wall)),
                              "p90": float(np.percentile(wall, 90))},
            "stage_cpu_ms_mean": {stage: float(np.mean(values))
                              for stage, values in self.stage_ms.items()},
        }


# --------------------------------------------------------------------------- bench
def variant_renderer(params: VisionBenchParameters, noisy: bool, dark: bool, blur_direction_deg: float,
              cache: dict[float, CameraRenderer]) -> CameraRenderer:
    """Renderers by blur direction (the blur kernel is fixed per renderer)."""
    key = round(blur_direction_deg, 1) if noisy else 0.0
    if key not in cache:
        cache[key] = CameraRenderer(CameraImageParameters(
            noise_sigma_levels=params.noise_sigma_levels if noisy else 0.0,
            motion_blur_px=params.motion_blur_px if noisy else 0.0,
            motion_blur_direction_deg=key,
            brightness_factor=params.dark_brightness if dark else 1.0))
    return cache[key]


def bench_vision(frames: int = 1000, seed: int = 0, classifier: ClassifierName = "table",
                 noisy: bool = False, dark: bool = False,
                 params: VisionBenchParameters | None = None,
                 progress: Callable[[int, int], None] | None = None) -> dict:
    """The figures of one variant: ``summary`` (the issue's keys) and ``details``."""
    if frames < 1:
        raise ValueError("frames must be >= 1")
    params = params or VisionBenchParameters()
    pipeline = VisionPipeline(classifier=classifier)
    renderers: dict[float, CameraRenderer] = {}
    intrinsics = variant_renderer(params, noisy, dark, 0.0, renderers).intrinsics  # all share them
    tally = VisionTally()
    for index in range(frames):
        frame = random_frame(np.random.default_rng([seed, index]), params, intrinsics)
        renderer = variant_renderer(params, noisy, dark, frame.blur_direction_deg, renderers)
        scene = frame.scene
        image = renderer.render(scene, frame.camera, np.random.default_rng([seed, index, 1]))
        camera = camera_model_from_sensors(frame.camera, renderer.intrinsics, scene.head_yaw_rad,
                                           scene.head_pitch_rad, scene.torso_height_mm)
        start_cpu, start_wall = time.thread_time(), time.perf_counter()
        percepts = pipeline.process(image, camera)
        tally.frame_cpu_ms.append((time.thread_time() - start_cpu) * 1000.0)
        tally.frame_wall_ms.append((time.perf_counter() - start_wall) * 1000.0)
        truth = frame_truth(scene, renderer.camera_model(scene, frame.camera))
        tally.add(percepts, truth, frame, params)
        if progress is not None:
            progress(index + 1, frames)
    return {"summary": tally.summary(params), "details": tally.details(),
            "frames": frames, "seed": seed, "classifier": classifier, "noisy": noisy,
            "dark": dark}


def warm_kernels(frames: int = 6, seed: int = 0) -> None:
    """Run the chain on a few bench frames of every variant, so that numba compiles its
    kernels (about a minute, the first time) or loads them from its cache once, before
    every robot process of a match would do it at the same moment."""
    for options in (dict(classifier="table"), dict(classifier="table", noisy=True),
                    dict(classifier="tableless", dark=True)):
        bench_vision(frames, seed, **options)


def _stderr_progress(label: str) -> Callable[[int, int], None]:
    def report(done: int, total: int) -> None:
        if done % 50 == 0 or done == total:
            print(f"bench vision {label}: {done}/{total} frames", file=sys.stderr, flush=True)
    return report


def bench_vision_all(frames: int = 1000, seed: int = 0, classifier: ClassifierName = "table",
                     params: VisionBenchParameters | None = None) -> dict:
    """The combined result of ``spl bench vision``: the summary keys plain (clean images),
    with ``_noisy`` (noise and blur) and ``_dark`` (0.7 light, colour-table-less), plus the
    details of each variant under ``details``."""
    variants = (("", dict(classifier=classifier, noisy=False, dark=False)),
                ("_noisy", dict(classifier=classifier, noisy=True, dark=False)),
                ("_dark", dict(classifier="tableless", noisy=False, dark=True)))
    result: dict = {"frames": frames, "seed": seed}
    details = {}
    for suffix, options in variants:
        run = bench_vision(frames, seed, params=params,
                           progress=_stderr_progress(suffix.lstrip("_") or "clean"), **options)
        for key in SUMMARY_KEYS:
            result[key + suffix] = run["summary"][key]
        details[suffix.lstrip("_") or "clean"] = {"classifier": options["classifier"],
                                                  **run["details"]}
    result["details"] = details
    return result
