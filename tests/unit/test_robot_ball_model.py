"""BallModelProvider: confirmation of new balls, filtering, odometry compensation,
velocity, age, field position."""

from __future__ import annotations

import math

import numpy as np
import pytest

from match_runtime.config import MatchConfig
from match_runtime.messages import Pose2D
from robot_agent.framework import Inputs, ModuleContext
from robot_agent.geometry import compose
from robot_agent.modules.cognition.ball_model_provider import BallModelProvider
from robot_agent.representations import BallModel, BallPercept, BallPercepts, FrameInfo, Odometry, RobotPose

CONTEXT = ModuleContext(team=1, player=2, config=MatchConfig())
SIGMA = 30.0
COV = (SIGMA ** 2, 0.0, SIGMA ** 2)


class Harness:
    def __init__(self, **overrides) -> None:
        self.module = BallModelProvider.create(CONTEXT, overrides)
        self.time_ms = 0
        self.odometry = Pose2D(0.0, 0.0, 0.0)
        self.pose = RobotPose(pose_field=Pose2D(1000.0, 500.0, math.pi / 2), quality=1.0)

    def step(self, *positions: tuple[float, float], move: Pose2D | None = None) -> BallModel:
        if move is not None:
            self.odometry = compose(self.odometry, move)
        board = {BallPercepts: BallPercepts(balls=tuple(
                     BallPercept(position_robot_mm=p, covariance_robot_mm2=COV) for p in positions)),
                 Odometry: Odometry(pose_odometry=self.odometry), RobotPose: self.pose,
                 FrameInfo: FrameInfo(tick=self.time_ms // 10, time_ms=self.time_ms)}
        model = self.module.provide(Inputs(board, BallModelProvider.REQUIRES, "test"))
        self.time_ms += 30
        return model


def test_unknown_until_a_second_percept_confirms():
    h = Harness()
    assert not h.step().known
    assert not h.step((2000.0, 100.0)).known  # one percept: a candidate only
    model = h.step((2010.0, 90.0))
    assert model.known and model.age_ms == 0 and model.seen_this_frame


def test_a_lone_false_positive_neither_creates_nor_moves_the_ball():
    h = Harness(candidate_window_ms=200)
    h.step((-1500.0, 800.0))
    for _ in range(10):
        assert not h.step().known  # the candidate expired unconfirmed
    for _ in range(5):
        h.step((1500.0, 0.0))
    model = h.step((1500.0, 0.0), (400.0, -2500.0))  # true ball and a false positive
    assert model.position_robot_mm == pytest.approx((1500.0, 0.0), abs=5.0)
    model = h.step((300.0, 2800.0))  # only a false positive this frame
    assert model.position_robot_mm == pytest.approx((1500.0, 0.0), abs=5.0)
    assert not model.seen_this_frame and model.age_ms == 30


def test_filters_noise_of_a_static_ball():
    rng = np.random.default_rng(1)
    h = Harness()
    errors = []
    for cycle in range(150):
        model = h.step(tuple(np.array([2000.0, -300.0]) + rng.normal(0.0, SIGMA, 2)))
        if cycle >= 50:
            errors.append(math.hypot(model.position_robot_mm[0] - 2000.0,
                                     model.position_robot_mm[1] + 300.0))
            assert math.hypot(*model.velocity_robot_mmps) < 100.0
    assert np.mean(errors) < SIGMA / 2.0  # a raw percept is off by about 1.25 SIGMA


def test_odometry_compensation_without_percepts():
    h = Harness()
    h.step((1000.0, 0.0))
    h.step((1000.0, 0.0))
    model = h.step(move=Pose2D(400.0, 0.0, 0.0))
    assert model.position_robot_mm == pytest.approx((600.0, 0.0), abs=15.0)
    model = h.step(move=Pose2D(0.0, 0.0, math.pi / 2))  # turn left: the ball is now on the right
    assert model.position_robot_mm == pytest.approx((0.0, -600.0), abs=15.0)
    assert model.age_ms == 60


def test_rolling_ball_velocity():
    h = Harness(velocity_decay_time_s=1000.0)
    rng = np.random.default_rng(2)
    position = np.array([3000.0, 0.0])
    velocity = np.array([-400.0, 200.0])
    for _ in range(60):
        model = h.step(tuple(position + rng.normal(0.0, SIGMA, 2)))
        position = position + velocity * 0.03
    assert model.velocity_robot_mmps == pytest.approx(tuple(velocity), abs=60.0)


def test_field_position_from_the_robot_pose():
    h = Harness()
    h.step((1000.0, 0.0))
    model = h.step((1000.0, 0.0))
    # Robot at (1000, 500) facing +y: the ball 1 m ahead is at (1000, 1500).
    assert model.position_field_mm == pytest.approx((1000.0, 1500.0), abs=1.0)
