"""SelfLocator: convergence from an offset start, odometry prediction, angle wrap at +-pi,
outlier gating, reset after a penalty."""

from __future__ import annotations

import math

import numpy as np
import pytest

from match_runtime.config import MatchConfig
from match_runtime.field import FIELD, sideline_pose
from match_runtime.messages import Pose2D, SceneSnapshot, Vec3
from robot_agent.framework import Inputs, ModuleContext
from robot_agent.geometry import compose, wrap_angle
from robot_agent.hardware.percept_oracle import PerceptOracle, PerceptOracleParameters
from robot_agent.modules.cognition.self_locator import SelfLocator
from robot_agent.representations import (
    GameState,
    GoalPostPercept,
    GoalPostPercepts,
    LineCrossingPercepts,
    Odometry,
    RobotPose,
)

CONTEXT = ModuleContext(team=1, player=2, config=MatchConfig())


def _locator(start: Pose2D | None = None, **overrides) -> SelfLocator:
    if start is not None:
        overrides["start_pose_field"] = [start.x_mm, start.y_mm, start.theta_rad]
    return SelfLocator.create(CONTEXT, overrides)


def _step(locator: SelfLocator, odometry: Pose2D = Pose2D(0, 0, 0), posts=(), crossings=(),
          game: GameState | None = None) -> RobotPose:
    board = {Odometry: Odometry(pose_odometry=odometry),
             GoalPostPercepts: GoalPostPercepts(posts=tuple(posts)),
             LineCrossingPercepts: LineCrossingPercepts(crossings=tuple(crossings)),
             GameState: game or GameState(state="playing")}
    return locator.provide(Inputs(board, SelfLocator.REQUIRES, "test"))


def _errors(estimate: RobotPose, truth: Pose2D) -> tuple[float, float]:
    p = estimate.pose_field
    return (math.hypot(p.x_mm - truth.x_mm, p.y_mm - truth.y_mm),
            abs(wrap_angle(p.theta_rad - truth.theta_rad)))


def _run_with_oracle(locator: SelfLocator, truth: Pose2D, cycles: int, seed: int = 3) -> RobotPose:
    """The robot stands at ``truth`` scanning with its head; percepts from the oracle."""
    oracle = PerceptOracle(PerceptOracleParameters(), np.random.default_rng(seed))
    pose = None
    for cycle in range(cycles):
        head = 1.0 * math.sin(cycle * 0.1)
        scene = SceneSnapshot(own_pose_field=truth, head_yaw_rad=head,
                              ball_field_mm=Vec3(1e5, 1e5, 50.0), robots=[])
        _, posts, crossings, _ = oracle.perceive(scene)
        pose = _step(locator, posts=posts.posts, crossings=crossings.crossings)
    return pose


def test_starts_at_the_sideline_pose():
    pose = _step(SelfLocator.create(CONTEXT))
    assert pose.pose_field == sideline_pose(1, 2)
    assert 0.0 < pose.quality < 1.0


@pytest.mark.parametrize("truth, offset", [
    (Pose2D(2500.0, 800.0, 0.3), (300.0, -250.0, 0.15)),
    (Pose2D(-1200.0, -1500.0, -2.0), (-250.0, 300.0, -0.15)),
])
def test_converges_from_an_offset_start(truth, offset):
    start = Pose2D(truth.x_mm + offset[0], truth.y_mm + offset[1], truth.theta_rad + offset[2])
    locator = _locator(start, start_std_mm=400.0, start_std_rad=0.3)
    before = _errors(_step(locator), truth)
    after = _run_with_oracle(locator, truth, cycles=300)
    distance, angle = _errors(after, truth)
    assert before[0] > 300.0
    assert distance < 80.0 and angle < 0.04
    assert after.quality > 0.7


def test_converges_across_the_angle_wrap():
    # Truth faces -x just below +pi; the estimate starts just above -pi (0.12 rad away).
    truth = Pose2D(-2500.0, 300.0, math.pi - 0.02)
    start = Pose2D(-2350.0, 450.0, -math.pi + 0.1)
    locator = _locator(start, start_std_mm=300.0, start_std_rad=0.3)
    pose = _run_with_oracle(locator, truth, cycles=300)
    distance, angle = _errors(pose, truth)
    assert distance < 80.0 and angle < 0.04
    assert -math.pi <= pose.pose_field.theta_rad < math.pi
    assert pose.std_theta_rad < 0.1  # no covariance blow-up from a 2 pi jump


def test_odometry_prediction_and_turning_through_pi():
    start = Pose2D(0.0, 0.0, 3.0)
    locator = _locator(start, start_std_mm=10.0, start_std_rad=0.01)
    odometry = Pose2D(0.0, 0.0, 0.0)
    first = _step(locator, odometry)
    step = Pose2D(10.0, 0.0, 0.02)  # forward while turning left, through +pi
    for _ in range(20):
        odometry = compose(odometry, step)
        pose = _step(locator, odometry)
    truth = start
    for _ in range(20):
        truth = compose(truth, step)
    assert truth.theta_rad < 0.0  # wrapped: 3.0 + 0.4 > pi
    distance, angle = _errors(pose, truth)
    assert distance < 1.0 and angle < 1e-6
    assert pose.std_x_mm > first.std_x_mm  # uncertainty grows with motion


def test_an_outlier_percept_is_gated():
    truth = Pose2D(3000.0, 0.0, 0.0)
    locator = _locator(truth, start_std_mm=30.0, start_std_rad=0.02)
    # A "post" 2 m to the side of where any post could be.
    outlier = GoalPostPercept(position_robot_mm=(1500.0, 2500.0), covariance_robot_mm2=(400.0, 0.0, 400.0))
    pose = _step(locator, posts=[outlier])
    assert _errors(pose, truth)[0] < 5.0


def test_reset_to_the_touchline_after_a_penalty():
    locator = _locator(Pose2D(-2000.0, 1000.0, 0.0))
    _step(locator, game=GameState(state="playing", penalty=4))
    pose = _step(locator, game=GameState(state="playing"))
    expected_x = -(FIELD.half_length_mm - 1300.0)  # team 1 defends -x
    assert pose.pose_field.x_mm == pytest.approx(expected_x)
    assert pose.pose_field.y_mm == pytest.approx(FIELD.half_width_mm)  # the side it was on
    assert pose.pose_field.theta_rad == pytest.approx(-math.pi / 2)  # facing into the field


def test_a_broken_covariance_is_repaired_not_raised():
    truth = Pose2D(3000.0, 0.0, 0.0)
    locator = _locator(truth)
    locator.ukf.P = np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, -1.0]])  # indefinite
    pose = _step(locator, Pose2D(10.0, 0.0, 0.0))
    _step(locator, Pose2D(20.0, 0.0, 0.0))
    assert np.all(np.linalg.eigvalsh(locator.ukf.P) > 0.0)
    assert _errors(pose, truth)[0] < 50.0
