"""The vision bench: scenes, one-to-one matching, tallies by band, summary keys, CLI."""

import json
import math

import numpy as np
import pytest

from match_runtime.cli import main
from robot_agent.hardware.camera.camera_model import CameraIntrinsics
from robot_agent.hardware.camera.scene import CameraScene
from robot_agent.vision.bench import (
    BAND_NAMES,
    SUMMARY_KEYS,
    Gate,
    LineTally,
    TypeTally,
    VisionBenchParameters,
    bench_vision,
    match_one_to_one,
    random_frame,
)
from robot_agent.representations import BallPercept
from robot_agent.vision.ground_truth import SeenObject
from robot_agent.representations import FieldLinePercepts, FieldLineSegment

INTRINSICS = CameraIntrinsics.from_opening_angles(320, 240)


def test_matching_is_one_to_one_within_a_gate_growing_with_distance():
    gate = Gate(base_mm=100.0, fraction=0.1)
    truths = np.array([[1000.0, 0.0], [4000.0, 0.0]])
    distances = np.array([1000.0, 4000.0])
    # 150 mm off at 1 m is outside (200 mm gate); 450 mm off at 4 m is inside (500 mm).
    assert match_one_to_one(np.array([[1150.0, 0.0]]), truths[:1], distances[:1], gate) == [(0, 0)]
    assert match_one_to_one(np.array([[1000.0, 250.0]]), truths[:1], distances[:1], gate) == []
    assert match_one_to_one(np.array([[4450.0, 0.0]]), truths, distances, gate) == [(0, 1)]
    # Two detections near one truth: only the nearer one matches.
    pairs = match_one_to_one(np.array([[1100.0, 0.0], [1020.0, 0.0]]), truths, distances, gate)
    assert pairs == [(1, 0)]
    assert match_one_to_one(np.zeros((0, 2)), truths, distances, gate) == []


def _seen(x_mm, y_mm, sigma_mm=10.0):
    return BallPercept(position_robot_mm=(x_mm, y_mm),
                       covariance_robot_mm2=(sigma_mm ** 2, 0.0, sigma_mm ** 2))


def test_tally_recall_precision_and_errors_by_band():
    gate = Gate(base_mm=100.0, fraction=0.1)
    tally = TypeTally()
    near = SeenObject((500.0, 0.0), 500.0, True)
    far = SeenObject((3500.0, 0.0), 3500.0, True)
    hidden = SeenObject((2500.0, 0.0), 2500.0, False)
    tally.add([_seen(520.0, 0.0)], [near, far, hidden], gate)  # near found, far missed
    tally.add([_seen(2510.0, 0.0), _seen(0.0, 3000.0)], [near, far, hidden], gate)  # + a false one
    assert tally.visible == [2, 0, 0, 2, 0] and tally.found == [1, 0, 0, 0, 0]
    assert tally.recall_within(3000.0) == pytest.approx(0.5)
    assert tally.recall_within(5000.0) == pytest.approx(0.25)
    assert tally.precision() == pytest.approx(2 / 3)  # the hidden object counts as real
    report = tally.report()
    assert report["bands"][BAND_NAMES[0]]["error_mm_mean"] == pytest.approx(20.0)
    assert report["bands"][BAND_NAMES[3]]["recall"] == 0.0
    assert report["relative_error_mean"] == pytest.approx(20.0 / 500.0)
    assert report["nees_mean"] == pytest.approx(4.0)  # 20 mm off at sigma 10 mm


def test_covariance_consistency_of_gaussian_errors():
    rng = np.random.default_rng(4)
    tally = TypeTally()
    cov = np.array([[400.0, 150.0], [150.0, 100.0]])
    truth = SeenObject((1000.0, 0.0), 1000.0, True)
    for error in rng.multivariate_normal((0.0, 0.0), cov, size=2000):
        tally.add([BallPercept(position_robot_mm=(1000.0 + error[0], error[1]),
                               covariance_robot_mm2=(400.0, 150.0, 100.0))],
                  [truth], Gate(base_mm=200.0, fraction=0.0))
    report = tally.report()
    assert report["nees_mean"] == pytest.approx(2.0, abs=0.15)
    assert report["nees_within_95"] == pytest.approx(0.95, abs=0.015)


def test_tally_checks_attributes_of_matched_detections():
    gate = Gate(base_mm=100.0, fraction=0.1)
    tally = TypeTally()
    truths = [SeenObject((1000.0, 0.0), 1000.0, True), SeenObject((0.0, 1000.0), 1000.0, True)]
    kinds = ["L", "T"]
    detected = [(_seen(1010.0, 0.0), "L"), (_seen(0.0, 990.0), "X")]
    tally.add([d for d, _ in detected], truths, gate, lambda d, t: detected[d][1] == kinds[t])
    assert tally.report()["attribute_accuracy"] == pytest.approx(0.5)


def test_random_frames_are_deterministic_and_usually_show_the_ball():
    params = VisionBenchParameters()
    first = random_frame(np.random.default_rng([3, 7]), params, INTRINSICS)
    again = random_frame(np.random.default_rng([3, 7]), params, INTRINSICS)
    assert first == again
    frames = [random_frame(np.random.default_rng([3, i]), params, INTRINSICS) for i in range(40)]
    for frame in frames:
        scene = frame.scene
        assert len(scene.robots) == 9 and set(frame.teams) == {1, 2}
        spots = [(r.x_mm, r.y_mm) for r in scene.robots] + [scene.ball_field_mm[:2]]
        assert min(math.dist(a, b) for i, a in enumerate(spots) for b in spots[i + 1:]) >= 300.0
    yaw_range = [f.scene.head_yaw_rad for f in frames]
    assert min(yaw_range) < -1.0 and max(yaw_range) > 1.0
    assert {f.camera for f in frames} == {"top", "bottom"}


def _without_timing(result):
    return {k: v for k, v in result["summary"].items() if k != "frame_ms_320x240"}


def test_bench_summary_is_deterministic_apart_from_timing():
    first = bench_vision(frames=4, seed=5)
    second = bench_vision(frames=4, seed=5)
    assert set(first["summary"]) == set(SUMMARY_KEYS)
    assert first["summary"]["frame_ms_320x240"] > 0.0
    assert _without_timing(first) == _without_timing(second)
    assert first["details"]["ball"]["bands"].keys() == set(BAND_NAMES)


def test_cli_writes_every_key_with_its_variants(tmp_path):
    path = tmp_path / "vision.json"
    assert main(["bench", "vision", "--frames", "2", "--seed", "1", "--json", str(path)]) == 0
    result = json.loads(path.read_text())
    for key in SUMMARY_KEYS:
        for suffix in ("", "_noisy", "_dark"):
            assert key + suffix in result
    assert result["details"]["dark"]["classifier"] == "tableless"
    assert result["frames"] == 2


def test_line_segments_on_markings_count_as_true():
    # The robot stands on the halfway line at (0, -1500) facing +y (along it).
    scene = CameraScene(0.0, -1500.0, math.pi / 2)
    on = FieldLineSegment(start_robot_mm=(300.0, 20.0), end_robot_mm=(1500.0, -20.0))
    beside = FieldLineSegment(start_robot_mm=(300.0, 400.0), end_robot_mm=(1500.0, 400.0))
    tally = LineTally()
    tally.add(FieldLinePercepts(lines=(on, beside)), scene, Gate(base_mm=100.0, fraction=0.05))
    report = tally.report()
    assert report["detections"] == 2 and report["precision"] == pytest.approx(0.5)
    assert report["bands"]["0-1m"]["on_marking"] == 1
    assert report["bands"]["0-1m"]["offset_mm_mean"] == pytest.approx(20.0)
