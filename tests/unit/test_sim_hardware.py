"""Simulated hardware layer: what each tick provides in oracle and vision mode, the
field features switched off by a scenario, and the harness requests of a frame."""

from __future__ import annotations

import math

import numpy as np
import pytest

from match_runtime.config import MatchConfig
from match_runtime.messages import MotionOutput, Pose2D, SceneRobot, SceneSnapshot, SensorFrame, Vec3
from robot_agent.framework import Inputs, ModuleContext, load_parameters
from robot_agent.hardware.camera_hardware import CameraHardware, CameraImages
from robot_agent.hardware.percept_oracle import PerceptOracle, PerceptOracleParameters
from robot_agent.hardware.sim_hardware import SimHardware
from robot_agent.modules.perception.vision_percept_provider import (
    VisionPerceptParameters,
    VisionPerceptProvider,
)
from robot_agent.representations import (
    BallPercepts,
    CenterCirclePercepts,
    FieldLinePercepts,
    GameControllerPackets,
    GoalPostPercepts,
    HarnessRequests,
    LineCrossingPercepts,
    PenaltyMarkPercepts,
    RobotPercepts,
)
from world_sim.sensors import joint_truth_from_command

FIELD_FEATURES = (GoalPostPercepts, LineCrossingPercepts, FieldLinePercepts, CenterCirclePercepts,
                  PenaltyMarkPercepts)
HEAD_PITCH_RAD = 0.3


def _snapshot(field_features: bool = True) -> SceneSnapshot:
    # From (1000, 0) facing +x: the +x goal, its area lines and penalty mark, the ball 1 m
    # ahead, a robot 1.5 m ahead; the centre circle lies behind.
    return SceneSnapshot(own_pose_field=Pose2D(1000.0, 0.0, 0.0), head_yaw_rad=0.0,
                         ball_field_mm=Vec3(2000.0, 0.0, 50.0),
                         robots=[SceneRobot(2, 3, Pose2D(2500.0, -400.0, 0.0), False)],
                         head_pitch_rad=HEAD_PITCH_RAD, field_features_visible=field_features)


def _frame(tick: int = 3, snapshot: SceneSnapshot | None = None, mirror: bool = False,
           gc: tuple[bytes, ...] = (), fallen: bool = False,
           accelerometer: Vec3 = Vec3(0.0, 0.0, 9.81)) -> SensorFrame:
    cognition = tick % 3 == 0
    command = MotionOutput(Pose2D(0.0, 0.0, 0.0), None, 0.0, None, HEAD_PITCH_RAD)
    return SensorFrame(tick, tick * 10, cognition, fallen, [], list(gc),
                       (snapshot or _snapshot()) if cognition else None,
                       joint_angles_rad=joint_truth_from_command(command),
                       accelerometer_mps2=accelerometer, mirror_belief=mirror)


def _oracle_hardware() -> SimHardware:
    """Every percept type detected when in view, without false positives (noise stays)."""
    certain = {"detection_probability_near": 1.0, "detection_probability_far": 1.0,
               "false_positives_per_frame": 0.0}
    blocks = ("ball", "goal_post", "line_crossing", "robot", "field_line", "center_circle",
              "penalty_mark")
    params = load_parameters(PerceptOracleParameters, {kind: certain for kind in blocks},
                             "PerceptOracle")
    return SimHardware(PerceptOracle(params, np.random.default_rng(4)))


def _by_type(representations) -> dict:
    return {type(r): r for r in representations}


def test_oracle_mode_provides_every_percept_on_cognition_ticks_only():
    hardware = _oracle_hardware()
    assert set(PerceptOracle.PROVIDES) | {HarnessRequests, GameControllerPackets} <= set(
        hardware.cognition_provides)
    motion_tick = hardware.sense(_frame(tick=4, gc=(b"packet",)))
    assert [type(r) for r in motion_tick] == list(SimHardware.TICK_PROVIDES)
    cognition_tick = hardware.sense(_frame(tick=6))
    assert [type(r) for r in cognition_tick] == [*SimHardware.TICK_PROVIDES,
                                                 *hardware.cognition_provides]
    seen = _by_type(cognition_tick)
    assert seen[GameControllerPackets].packets == (b"packet",)  # buffered until cognition
    assert len(seen[BallPercepts].balls) == 1 and len(seen[RobotPercepts].robots) == 1
    assert len(seen[GoalPostPercepts].posts) == 2 and seen[LineCrossingPercepts].crossings
    assert seen[FieldLinePercepts].lines and seen[PenaltyMarkPercepts].mark is not None
    assert seen[CenterCirclePercepts].circle is None  # behind the robot


def test_no_snapshot_gives_empty_percepts():
    hardware = _oracle_hardware()
    frame = SensorFrame(3, 30, True, False, [], [], None)
    seen = _by_type(hardware.sense(frame))
    assert all(seen[kind] == kind() for kind in PerceptOracle.PROVIDES)


def test_oracle_mode_field_features_off_leaves_the_ball_and_robots():
    on = _by_type(_oracle_hardware().sense(_frame()))
    off = _by_type(_oracle_hardware().sense(_frame(snapshot=_snapshot(field_features=False))))
    assert all(off[kind] == kind() for kind in FIELD_FEATURES)
    assert all(on[kind] != kind() for kind in FIELD_FEATURES if kind is not CenterCirclePercepts)
    assert off[BallPercepts] == on[BallPercepts]  # drawn first: the same noise
    assert [r.team for r in off[RobotPercepts].robots] == [r.team for r in on[RobotPercepts].robots]
    assert len(off[BallPercepts].balls) == 1 and len(off[RobotPercepts].robots) == 1


@pytest.mark.parametrize("mirror", [False, True])
def test_harness_requests_on_cognition_ticks_in_both_modes(mirror):
    for hardware in (_oracle_hardware(), SimHardware(CameraHardware(rng=np.random.default_rng(1)))):
        assert HarnessRequests in hardware.cognition_provides
        assert HarnessRequests not in {type(r) for r in hardware.sense(_frame(tick=4, mirror=mirror))}
        requests = _by_type(hardware.sense(_frame(tick=6, mirror=mirror)))[HarnessRequests]
        assert requests == HarnessRequests(mirror_belief=mirror)


def _vision(images: CameraImages) -> dict:
    context = ModuleContext(team=1, player=2, config=MatchConfig())
    provider = VisionPerceptProvider(VisionPerceptParameters(), context)
    return _by_type(provider.provide(Inputs({CameraImages: images}, provider.REQUIRES, "t")))


@pytest.mark.parametrize("fallen, accelerometer", [
    (True, Vec3(0.0, 0.0, 9.81)),  # the world says fallen
    (False, Vec3(0.0, 0.0, -9.81)),  # upside down, not yet flagged: the soles above the torso
])
def test_vision_mode_a_lying_robot_sees_nothing_and_does_not_fail(fallen, accelerometer):
    hardware = SimHardware(CameraHardware(rng=np.random.default_rng(2)))
    images = _by_type(hardware.sense(_frame(fallen=fallen, accelerometer=accelerometer)))[CameraImages]
    assert images.images == () and images.time_ms == 30
    assert all(value == kind() for kind, value in _vision(images).items() if kind is not CameraImages)


def test_vision_mode_field_features_off_leaves_the_ball_and_robots():
    # The same rendered image, once as it is and once marked by a scenario's switch.
    hardware = SimHardware(CameraHardware(rng=np.random.default_rng(2)))
    images = _by_type(hardware.sense(_frame()))[CameraImages]
    assert images.field_features_visible and len(images.images) == 1
    hidden = _by_type(SimHardware(CameraHardware(rng=np.random.default_rng(2))).sense(
        _frame(snapshot=_snapshot(field_features=False))))[CameraImages]
    assert not hidden.field_features_visible
    assert np.array_equal(hidden.images[0].image_bgr, images.images[0].image_bgr)
    on, off = _vision(images), _vision(hidden)
    assert on[FieldLinePercepts].lines and on[BallPercepts].balls
    assert all(off[kind] == kind() for kind in FIELD_FEATURES)
    assert off[BallPercepts] == on[BallPercepts] and off[RobotPercepts] == on[RobotPercepts]
    ball = off[BallPercepts].balls[0].position_robot_mm
    assert math.hypot(ball[0] - 1000.0, ball[1]) < 100.0
