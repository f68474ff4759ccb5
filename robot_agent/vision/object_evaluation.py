"""Figures of the ball, goal post and robot detectors on rendered frames (the objects
engineer's own measurement; ``spl bench vision`` is the full vision's).

The vision bench's scenes (bench.random_frame, same seeds: the ball placed in view in
most frames, 9 robots of two teams), with a camera model in the robot frame built from
the same joint angles the renderer used; what each image shows comes from
ground_truth.frame_truth. A detection is correct when it lies within
``max(min_match_mm, match_fraction * distance)`` of a visible object of its kind (greedy
nearest matching). Run: ``python -m robot_agent.vision.object_evaluation --frames 1000``
(``--noisy``: noise 6 levels and 3 px motion blur in the frame's direction, rounded to
10 deg; ``--dark``: 70 % brightness; ``--classifier table|tableless``). CPU time per
detector is thread time (the machine is shared), the shared image scan counted once.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import dataclass, field

import numpy as np

from robot_agent.hardware.camera.camera_model import CameraModel
from robot_agent.hardware.camera.renderer import CameraRenderer
from robot_agent.hardware.camera.scene import CameraScene
from robot_agent.vision.ball_detector import BallDetector
from robot_agent.vision.bench import VisionBenchParameters, random_frame, variant_renderer
from robot_agent.vision.color_classifier import make_classifier
from robot_agent.vision.goal_post_detector import GoalPostDetector
from robot_agent.vision.ground_truth import frame_truth
from robot_agent.vision.object_scans import image_scan
from robot_agent.vision.robot_detector import RobotDetector
from robot_agent.vision.scan_grid import ScanGrid, build_scan_grid, sample

_BANDS_MM = (1000.0, 2000.0, 3000.0, 5000.0, 8000.0, 1e9)


def robot_frame_camera(renderer: CameraRenderer, scene: CameraScene, camera: str) -> CameraModel:
    """The camera model the robot itself would compute: torso at the robot-frame origin."""
    return CameraModel.for_nao(
        camera, renderer.intrinsics, torso_height_mm=scene.torso_height_mm,
        head_yaw_rad=scene.head_yaw_rad, head_pitch_rad=scene.head_pitch_rad,
        body_roll_rad=scene.body_roll_rad, body_pitch_rad=scene.body_pitch_rad)


@dataclass(frozen=True)
class ClassifiedFrame:
    """What the detectors take: the image, the robot-frame camera, the grid, its classes."""

    image_bgr: np.ndarray
    camera: CameraModel
    grid: ScanGrid
    classes: np.ndarray


def classified_frame(renderer: CameraRenderer, scene: CameraScene, camera_name: str,
                     classifier, rng: np.random.Generator | None = None) -> ClassifiedFrame:
    """Render one image and run the vision's first stages on it (as the pipeline does)."""
    image = renderer.render(scene, camera_name, rng)
    camera = robot_frame_camera(renderer, scene, camera_name)
    grid = build_scan_grid(camera)
    return ClassifiedFrame(image, camera, grid, classifier.classify(sample(image, grid)))


@dataclass
class _Tally:
    """Recall by distance band, precision, position errors of one percept type."""

    seen: np.ndarray = field(default_factory=lambda: np.zeros(len(_BANDS_MM), int))
    found: np.ndarray = field(default_factory=lambda: np.zeros(len(_BANDS_MM), int))
    reported: int = 0
    correct: int = 0
    errors_rel: list[float] = field(default_factory=list)
    errors_mm: list[tuple[float, float]] = field(default_factory=list)  # (distance, error)
    attribute_right: int = 0
    attribute_told: int = 0

    def add(self, truths: list[tuple[np.ndarray, float, object]], detections: list[tuple[
            np.ndarray, object]], match_fraction: float, min_match_mm: float) -> None:
        """truths: (position, distance, attribute) of visible objects; detections:
        (position, attribute). Greedy nearest matching."""
        free = list(range(len(truths)))
        self.reported += len(detections)
        for position, distance, _ in truths:
            self.seen[np.searchsorted(_BANDS_MM, distance)] += 1
        for position, attribute in detections:
            best, best_error = None, math.inf
            for index in free:
                truth, distance, _ = truths[index]
                error = float(np.hypot(*(position - truth)))
                if error <= max(min_match_mm, match_fraction * distance) and error < best_error:
                    best, best_error = index, error
            if best is None:
                continue
            free.remove(best)
            truth, distance, truth_attribute = truths[best]
            self.correct += 1
            self.found[np.searchsorted(_BANDS_MM, distance)] += 1
            self.errors_rel.append(best_error / max(distance, 1.0))
            self.errors_mm.append((distance, best_error))
            if attribute is not None and attribute != "unknown":
                self.attribute_told += 1
                self.attribute_right += int(attribute == truth_attribute)

    def recall_within(self, distance_mm: float) -> float:
        bands = np.searchsorted(_BANDS_MM, distance_mm) + 1
        seen = self.seen[:bands].sum()
        return float(self.found[:bands].sum() / seen) if seen else math.nan

    def summary(self) -> dict:
        errors = np.array(self.errors_mm).reshape(-1, 2)
        out = {"recall_by_band": {f"<{b:.0f}": (round(float(f / s), 4) if s else None, int(s))
                                  for b, f, s in zip(_BANDS_MM, self.found, self.seen)},
               "precision": round(self.correct / self.reported, 4) if self.reported else None,
               "reported": self.reported,
               "mean_error_rel": round(float(np.mean(self.errors_rel)), 4)
               if self.errors_rel else None,
               "median_error_rel": round(float(np.median(self.errors_rel)), 4)
               if self.errors_rel else None,
               "p90_error_rel": round(float(np.percentile(self.errors_rel, 90)), 4)
               if self.errors_rel else None,
               "median_error_mm_by_band": {
                   f"<{b:.0f}": round(float(np.median(errors[(errors[:, 0] < b) & (
                       errors[:, 0] >= lo), 1])), 1)
                   for lo, b in zip((0.0,) + _BANDS_MM[:-1], _BANDS_MM)
                   if np.any((errors[:, 0] < b) & (errors[:, 0] >= lo))}}
        if self.attribute_told:
            out["attribute_accuracy"] = round(self.attribute_right / self.attribute_told, 4)
            out["attribute_told"] = self.attribute_told
        return out


def evaluate(frames: int, seed: int, *, noisy: bool = False, dark: bool = False,
             classifier: str = "table") -> dict:
    """Recall, precision, errors and detector CPU milliseconds over ``frames`` images of
    the vision bench's scenes (bench.random_frame: same seeds, same scenes)."""
    bench = VisionBenchParameters()
    renderers: dict[float, CameraRenderer] = {}

    def renderer_for(blur_direction_deg: float) -> CameraRenderer:
        # blur directions rounded to 10 deg (fewer renderers than the bench's 0.1 deg)
        return variant_renderer(bench, noisy, dark, round(blur_direction_deg, -1), renderers)

    intrinsics = renderer_for(0.0).intrinsics
    colour = make_classifier(classifier)
    detectors = {"ball": BallDetector(), "posts": GoalPostDetector(), "robots": RobotDetector()}
    tallies = {name: _Tally() for name in detectors}
    cpu_ms: dict[str, list[float]] = {name: [] for name in ("shared_scan", *detectors, "all")}
    for index in range(frames):
        frame = random_frame(np.random.default_rng([seed, index]), bench, intrinsics)
        renderer = renderer_for(frame.blur_direction_deg)
        scene = frame.scene
        seen = classified_frame(renderer, scene, frame.camera, colour,
                                np.random.default_rng([seed, index, 1]))
        truth = frame_truth(scene, renderer.camera_model(scene, frame.camera))
        results = {}
        start = time.thread_time()
        scan = image_scan(seen.image_bgr, seen.grid, seen.classes)
        cpu_ms["shared_scan"].append((time.thread_time() - start) * 1000.0)
        for name, detector in detectors.items():
            start = time.thread_time()
            results[name] = detector.detect(seen.image_bgr, seen.camera, seen.grid, seen.classes,
                                            scan)
            cpu_ms[name].append((time.thread_time() - start) * 1000.0)
        cpu_ms["all"].append(sum(cpu_ms[name][-1] for name in cpu_ms if name != "all"))
        balls = [(np.array(truth.ball.position_robot_mm), truth.ball.distance_mm, None)] \
            if truth.ball is not None and truth.ball.visible else []
        tallies["ball"].add(balls, [(np.array(b.position_robot_mm), None)
                                    for b in results["ball"].balls], 0.15, 150.0)
        posts = [(np.array(p.position_robot_mm), p.distance_mm, p.side)
                 for p in truth.posts if p.visible]
        tallies["posts"].add(posts, [(np.array(p.position_robot_mm), p.side)
                                     for p in results["posts"].posts], 0.15, 150.0)
        robots = [(np.array(r.position_robot_mm), r.distance_mm, (team, r.fallen))
                  for r, team in zip(truth.robots, frame.teams) if r.visible]
        tallies["robots"].add(robots, [(np.array(r.position_robot_mm), (r.team, r.fallen))
                                       for r in results["robots"].robots], 0.2, 300.0)
    ball = tallies["ball"]
    return {"frames": frames, "seed": seed, "noisy": noisy, "dark": dark,
            "classifier": classifier,
            "ball_recall_3m": round(ball.recall_within(3000.0), 4),
            "ball_recall_5m": round(ball.recall_within(5000.0), 4),
            **{name: tally.summary() for name, tally in tallies.items()},
            "cpu_ms_per_frame": {name: {"mean": round(float(np.mean(v)), 3),
                                        "median": round(float(np.median(v)), 3)}
                                 for name, v in cpu_ms.items()}}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--noisy", action="store_true")
    parser.add_argument("--dark", action="store_true")
    parser.add_argument("--classifier", choices=("table", "tableless"), default="table")
    args = parser.parse_args(argv)
    print(json.dumps(evaluate(args.frames, args.seed, noisy=args.noisy, dark=args.dark,
                              classifier=args.classifier), indent=2))


if __name__ == "__main__":
    main()
