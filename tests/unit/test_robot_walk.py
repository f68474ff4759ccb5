"""SimpleWalkProvider: speed and acceleration limits, walk_to, odometry, fall, kick;
HeadJointRequestProvider speed limit."""

from __future__ import annotations

import math

import pytest

from match_runtime.config import MatchConfig
from match_runtime.messages import KickRequest, Pose2D
from robot_agent.framework import Inputs, ModuleContext
from robot_agent.geometry import compose, pose_delta
from robot_agent.modules.motion.head_joint_request_provider import HeadJointRequestProvider
from robot_agent.modules.motion.walk_provider import SimpleWalkProvider
from robot_agent.representations import (
    FallDownState,
    HeadJointRequest,
    MotionRequest,
    Odometry,
    Speed2D,
    WalkOutput,
)

CONTEXT = ModuleContext(team=1, player=2, config=MatchConfig())
DT = 0.01


def _walk(**overrides) -> SimpleWalkProvider:
    return SimpleWalkProvider.create(CONTEXT, overrides)


def _tick(walk, request: MotionRequest, fallen: bool = False) -> tuple[WalkOutput, Odometry]:
    board = {MotionRequest: request, FallDownState: FallDownState(fallen=fallen)}
    return walk.provide(Inputs(board, SimpleWalkProvider.REQUIRES, "test"))


def _speed(out: WalkOutput) -> tuple[float, float, float]:
    d = out.torso_delta_robot
    return d.x_mm / DT, d.y_mm / DT, d.theta_rad / DT


@pytest.mark.parametrize("asked, expected", [
    ((1000.0, 0.0, 0.0), (250.0, 0.0, 0.0)),
    ((-1000.0, 0.0, 0.0), (-150.0, 0.0, 0.0)),
    ((0.0, 1000.0, 0.0), (0.0, 150.0, 0.0)),
    ((0.0, 0.0, -5.0), (0.0, 0.0, -1.5)),
    ((100.0, 50.0, 0.5), (100.0, 50.0, 0.5)),  # inside the limits: as asked
])
def test_speed_limits(asked, expected):
    walk = _walk()
    request = MotionRequest(kind="walk_speed", speed_robot=Speed2D(*asked))
    for _ in range(300):
        out, _ = _tick(walk, request)
    assert _speed(out) == pytest.approx(expected, abs=1e-6)


def test_combined_speed_stays_inside_the_ellipse():
    walk = _walk()
    request = MotionRequest(kind="walk_speed", speed_robot=Speed2D(1000.0, 1000.0, 0.0))
    for _ in range(300):
        out, _ = _tick(walk, request)
    vx, vy, _ = _speed(out)
    assert (vx / 250.0) ** 2 + (vy / 150.0) ** 2 == pytest.approx(1.0)
    assert vx / vy == pytest.approx(1.0)  # the direction is kept


def test_acceleration_and_deceleration_limits():
    walk = _walk()
    go = MotionRequest(kind="walk_speed", speed_robot=Speed2D(250.0, 150.0, 1.5))
    previous = (0.0, 0.0, 0.0)
    for request in [go] * 100 + [MotionRequest()] * 100:
        speed = _speed(_tick(walk, request)[0])
        assert abs(speed[0] - previous[0]) <= 600.0 * DT + 1e-9
        assert abs(speed[1] - previous[1]) <= 400.0 * DT + 1e-9
        assert abs(speed[2] - previous[2]) <= 4.0 * DT + 1e-9
        previous = speed
    assert previous == (0.0, 0.0, 0.0)  # stood still again


def test_walk_to_reaches_the_target_without_overshoot():
    walk = _walk()
    target = Pose2D(1000.0, -400.0, 1.0)
    request = MotionRequest(kind="walk_to", target_robot=target)  # one request, kept by odometry
    pose = Pose2D(0.0, 0.0, 0.0)
    farthest_x = 0.0
    for _ in range(1000):
        out, odometry = _tick(walk, request)
        pose = compose(pose, out.torso_delta_robot)
        farthest_x = max(farthest_x, pose.x_mm)
    remaining = pose_delta(pose, target)
    assert math.hypot(remaining.x_mm, remaining.y_mm) < 20.0
    assert abs(remaining.theta_rad) < 0.05
    assert farthest_x < target.x_mm + 30.0
    assert odometry.pose_odometry == pytest.approx(pose)
    assert out.standing


def test_odometry_integrates_the_planned_motion():
    walk = _walk()
    request = MotionRequest(kind="walk_speed", speed_robot=Speed2D(200.0, 0.0, 0.5))
    pose = Pose2D(0.0, 0.0, 0.0)
    for _ in range(500):
        out, odometry = _tick(walk, request)
        pose = compose(pose, out.torso_delta_robot)
    assert odometry.pose_odometry.x_mm == pytest.approx(pose.x_mm)
    assert odometry.pose_odometry.theta_rad == pytest.approx(pose.theta_rad)


def test_fallen_robot_does_not_walk():
    walk = _walk()
    request = MotionRequest(kind="walk_speed", speed_robot=Speed2D(250.0, 0.0, 0.0))
    for _ in range(50):
        _tick(walk, request)
    out, _ = _tick(walk, request, fallen=True)
    assert out.torso_delta_robot == Pose2D(0.0, 0.0, 0.0)
    assert _speed(_tick(walk, request)[0])[0] == pytest.approx(6.0)  # accelerates from 0 again


def test_kick_stops_first_kicks_once_and_rearms():
    walk = _walk(kick_duration_ms=200)
    _tick(walk, MotionRequest(kind="walk_speed", speed_robot=Speed2D(250.0, 0.0, 0.0)))
    for _ in range(60):
        _tick(walk, MotionRequest(kind="walk_speed", speed_robot=Speed2D(250.0, 0.0, 0.0)))
    kick = MotionRequest(kind="kick", kick=KickRequest(0.2, 2000.0))
    kicks = [(_tick(walk, kick)[0]) for _ in range(200)]
    started = [i for i, out in enumerate(kicks) if out.kick is not None]
    assert len(started) == 1 and started[0] > 30  # braked from 250 mm/s first
    assert kicks[started[0]].kick == KickRequest(0.2, 2000.0)
    assert all(out.torso_delta_robot == Pose2D(0, 0, 0) for out in kicks[started[0]:started[0] + 20])
    _tick(walk, MotionRequest())
    assert any(_tick(walk, kick)[0].kick is not None for _ in range(5))  # re-armed


def test_head_yaw_moves_at_limited_speed_within_the_joint_limit():
    head = HeadJointRequestProvider.create(CONTEXT)
    request = MotionRequest(head_yaw_rad=3.0)
    yaws = [head.provide(Inputs({MotionRequest: request}, HeadJointRequestProvider.REQUIRES, "t")).yaw_rad
            for _ in range(100)]
    assert yaws[0] == pytest.approx(0.04)
    assert all(b - a <= 0.04 + 1e-12 for a, b in zip(yaws, yaws[1:]))
    assert yaws[-1] == pytest.approx(2.08567)
    assert isinstance(head.provide(Inputs({MotionRequest: request}, (MotionRequest,), "t")), HeadJointRequest)
