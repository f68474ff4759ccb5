"""Quality and cost of the line chain on rendered images (a script, not a test).

``python -m robot_agent.vision.line_quality --frames 300 --seed 1`` renders random
populated scenes (hardware.camera.renderer.random_scene) and, as many again, scenes of a
robot 1-3.5 m from the centre circle looking at it; runs the chain up to the line finder
with the camera model built from the robot's sensors (robot frame) and reports, per image
condition (clean; noise 6 levels + 3 px motion blur; 30 % darker light with the
tableless classifier; the blur in turn along four image directions): crossing kind accuracy among detections matched to a visible
crossing, crossing recall and unmatched detections, penalty-mark recall and false marks,
centre-circle recall where at least
a third of it is visible, its centre error within 2 m, and the ms per stage (CPU time of
the thread, so that a loaded machine does not inflate it).
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from robot_agent.hardware.camera import CameraImageParameters, CameraRenderer, CameraScene
from robot_agent.hardware.camera.renderer import random_scene
from robot_agent.vision.camera_matrix import camera_model_from_sensors
from robot_agent.vision.color_classifier import make_classifier
from robot_agent.vision.ground_truth import frame_truth
from robot_agent.vision.line_finder import LineFinder
from robot_agent.vision.scan_grid import build_scan_grid, sample
from robot_agent.vision.segments import field_boundary, segments_from

CONDITIONS = {
    "clean": ({}, "table"),
    "noisy": ({"noise_sigma_levels": 6.0, "motion_blur_px": 3.0}, "table"),
    "dark": ({"brightness_factor": 0.7}, "tableless"),
    "dark_noisy": ({"brightness_factor": 0.7, "noise_sigma_levels": 6.0, "motion_blur_px": 3.0},
                   "tableless"),
}
STAGES = ("grid", "sample", "classify", "segments", "lines")
BLUR_DIRECTIONS_DEG = (0.0, 45.0, 90.0, 135.0)  # image directions of the motion blur, in turn


def circle_scene(rng: np.random.Generator, base: CameraScene) -> CameraScene:
    """A robot 1-3.5 m from the field centre, roughly facing it (others as in base)."""
    distance = rng.uniform(1000.0, 3500.0)
    bearing = rng.uniform(-math.pi, math.pi)
    x, y = distance * math.cos(bearing), distance * math.sin(bearing)
    heading = math.atan2(-y, -x) + rng.uniform(-0.6, 0.6)
    return CameraScene(x, y, heading, head_yaw_rad=float(rng.uniform(-0.4, 0.4)),
                       head_pitch_rad=float(rng.uniform(0.0, 0.45)),
                       ball_field_mm=base.ball_field_mm, robots=base.robots)


def evaluate(frames: int, seed: int, condition: str) -> dict:
    image_params, classifier_name = CONDITIONS[condition]
    blurred = image_params.get("motion_blur_px", 0.0) > 0.0
    renderers = {direction: CameraRenderer(CameraImageParameters(
        **image_params, motion_blur_direction_deg=direction)) for direction in BLUR_DIRECTIONS_DEG}
    classifier = make_classifier(classifier_name)
    finder = LineFinder()
    rng = np.random.default_rng(seed)
    stage_ms = {stage: [] for stage in STAGES}
    matched = correct = detections = visible = found = 0
    confusion: dict[str, int] = {}
    circle_visible = circle_found = 0
    marks_visible = marks_found = marks_false = 0
    circle_errors: list[float] = []
    for index in range(2 * frames):
        scene = random_scene(rng)
        if index % 2:
            scene = circle_scene(rng, scene)
        camera_name = "top" if rng.random() < 0.75 else "bottom"
        direction = BLUR_DIRECTIONS_DEG[(index // 2) % len(BLUR_DIRECTIONS_DEG)]  # both kinds of scene
        renderer = renderers[direction if blurred else 0.0]
        image = renderer.render(scene, camera_name, rng)
        truth = frame_truth(scene, renderer.camera_model(scene, camera_name))
        camera = camera_model_from_sensors(camera_name, renderer.intrinsics, scene.head_yaw_rad,
                                           scene.head_pitch_rad, scene.torso_height_mm)
        clock = [time.thread_time()]
        grid = build_scan_grid(camera)
        clock.append(time.thread_time())
        samples = sample(image, grid)
        clock.append(time.thread_time())
        classes = classifier.classify(samples)
        clock.append(time.thread_time())
        segments = segments_from(grid, classes)
        boundary = field_boundary(grid, classes, segments)
        clock.append(time.thread_time())
        result = finder.find(camera, grid, classes, segments, boundary)
        clock.append(time.thread_time())
        for stage, start, end in zip(STAGES, clock[:-1], clock[1:]):
            stage_ms[stage].append((end - start) * 1000.0)
        seen = [c for c in truth.crossings if c.visible]
        visible += len(seen)
        hit = set()
        for crossing in result.crossings:
            if crossing.kind == "unknown":
                continue
            detections += 1
            best, best_d = None, math.inf
            for j, t in enumerate(seen):
                d = math.dist(crossing.position_robot_mm, t.position_robot_mm)
                if d < 250.0 + 0.15 * t.distance_mm and d < best_d:
                    best, best_d = j, d
            if best is None:
                continue
            matched += 1
            hit.add(best)
            key = f"{seen[best].kind}->{crossing.kind}"
            confusion[key] = confusion.get(key, 0) + 1
            correct += seen[best].kind == crossing.kind
        found += len(hit)
        visible_marks = [m for m in truth.penalty_marks if m.visible]
        marks_visible += len(visible_marks)
        if result.penalty_mark_robot_mm is not None:
            if any(math.dist(result.penalty_mark_robot_mm, m.position_robot_mm)
                   < 200.0 + 0.1 * m.distance_mm for m in visible_marks):
                marks_found += 1
            else:
                marks_false += 1
        if truth.circle.visible:
            circle_visible += 1
            if result.circle is not None:
                error = math.dist(result.circle.centre_robot_mm, truth.circle.position_robot_mm)
                if error < 300.0 + 0.15 * truth.circle.distance_mm:
                    circle_found += 1
                    if truth.circle.distance_mm <= 2000.0:
                        circle_errors.append(error)
    return {
        "condition": condition, "classifier": classifier_name, "images": 2 * frames,
        "crossing_type_accuracy": correct / matched if matched else None,
        "crossings_matched": matched, "crossing_detections": detections,
        "crossing_recall": found / visible if visible else None,
        "crossing_confusion": dict(sorted(confusion.items())),
        "center_circle_recall": circle_found / circle_visible if circle_visible else None,
        "center_circle_frames": circle_visible,
        "center_circle_error_mm_2m": float(np.mean(circle_errors)) if circle_errors else None,
        "penalty_mark_recall": marks_found / marks_visible if marks_visible else None,
        "penalty_mark_false": marks_false,
        "stage_ms_mean": {s: float(np.mean(v)) for s, v in stage_ms.items()},
        "chain_ms_mean": float(np.mean(np.sum([stage_ms[s] for s in STAGES], axis=0))),
        "chain_ms_p95": float(np.percentile(np.sum([stage_ms[s] for s in STAGES], axis=0), 95)),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--conditions", nargs="*", default=list(CONDITIONS))
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    report = [evaluate(args.frames, args.seed, c) for c in args.conditions]
    text = json.dumps(report, indent=1)
    print(text)
    if args.json:
        with open(args.json, "w") as out:
            out.write(text)


if __name__ == "__main__":
    main()
