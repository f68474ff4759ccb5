"""BallModelProvider: confirmation of new balls, filtering, odometry compensation, the
rolling deceleration (against hand computations), rest and after-preview positions,
frames, lost state and the referee's placements."""

from __future__ import annotations

import math

import numpy as np
import pytest

from match_runtime.config import MatchConfig
from match_runtime.messages import Pose2D
from robot_agent.framework import Inputs, ModuleContext
from robot_agent.geometry import compose
from robot_agent.modules.cognition.ball_model_provider import (
    BallModelProvider,
    rolled,
    rotate_covariance,
    walk_preview_ms,
)
from robot_agent.representations import (
    BallModel,
    BallPercept,
    BallPercepts,
    FrameInfo,
    GameState,
    MotionEngineState,
    Odometry,
    RobotPose,
)

CONTEXT = ModuleContext(team=1, player=2, config=MatchConfig())
SIGMA = 30.0
COV = (SIGMA ** 2, 0.0, SIGMA ** 2)
DECEL = 350.0
PLAYING = GameState(state="playing")


class Harness:
    def __init__(self, **overrides) -> None:
        self.module = BallModelProvider.create(CONTEXT, overrides)
        self.time_ms = 0
        self.odometry = Pose2D(0.0, 0.0, 0.0)
        self.pose = RobotPose(pose_field=Pose2D(1000.0, 500.0, math.pi / 2), quality=1.0)
        self.game = PLAYING
        self.engine = MotionEngineState()

    def step(self, *positions: tuple[float, float], move: Pose2D | None = None,
             cov=COV) -> BallModel:
        if move is not None:
            self.odometry = compose(self.odometry, move)
        board = {BallPercepts: BallPercepts(balls=tuple(
                     BallPercept(position_robot_mm=p, covariance_robot_mm2=cov) for p in positions)),
                 Odometry: Odometry(pose_odometry=self.odometry), RobotPose: self.pose,
                 GameState: self.game, MotionEngineState: self.engine,
                 FrameInfo: FrameInfo(tick=self.time_ms // 10, time_ms=self.time_ms)}
        model = self.module.provide(Inputs(board, BallModelProvider.REQUIRES, "test"))
        self.time_ms += 30
        return model


def test_rolled_against_a_hand_computation():
    # 1 m/s along x for 1 s at 350 mm/s^2: x = 1000 - 350 / 2 = 825 mm, v = 650 mm/s.
    position, velocity = rolled((100.0, -50.0), (1000.0, 0.0), 1.0, DECEL)
    assert position == pytest.approx((925.0, -50.0))
    assert velocity == pytest.approx((650.0, 0.0))
    # Diagonal: the same along the direction of motion.
    position, velocity = rolled((0.0, 0.0), (600.0, 800.0), 1.0, DECEL)
    assert position == pytest.approx((0.6 * 825.0, 0.8 * 825.0))
    assert velocity == pytest.approx((0.6 * 650.0, 0.8 * 650.0))


def test_rolled_stops_at_rest():
    # v^2 / (2 a) = 1e6 / 700 = 1428.6 mm after v / a = 2.86 s, then it stays.
    rest = 1e6 / (2.0 * DECEL)
    for dt in (1000.0 / DECEL, 5.0, math.inf):
        position, velocity = rolled((0.0, 0.0), (0.0, -1000.0), dt, DECEL)
        assert position == pytest.approx((0.0, -rest))
        assert velocity == (0.0, 0.0)
    assert rolled((5.0, 6.0), (0.0, 0.0), 2.0, DECEL) == ((5.0, 6.0), (0.0, 0.0))


def test_walk_preview_is_the_zmp_controllers():
    assert walk_preview_ms() == 1000  # N = 100 frames of 10 ms (zmp_ip_controller.json)
    assert Harness().module.preview_s == pytest.approx(1.0)
    assert Harness(preview_ms=600).module.preview_s == pytest.approx(0.6)


def test_unknown_until_a_second_percept_confirms():
    h = Harness()
    model = h.step()
    assert not model.known and model.lost
    assert not h.step((2000.0, 100.0)).known  # one percept: a candidate only
    model = h.step((2010.0, 90.0))
    assert model.known and model.age_ms == 0 and model.seen_this_frame and not model.lost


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


def _track_rolling_ball(h: Harness, position, velocity, cycles: int, seed: int):
    """Feed noisy percepts of a ball rolling as the world rolls it; the true state after."""
    rng = np.random.default_rng(seed)
    for _ in range(cycles):
        h.step(tuple(np.array(position) + rng.normal(0.0, SIGMA, 2)))
        position, velocity = rolled(position, velocity, 0.03, DECEL)
    return position, velocity


def test_rolling_ball_velocity_and_its_prediction_while_unseen():
    h = Harness()
    position, velocity = _track_rolling_ball(h, (3000.0, 0.0), (-1500.0, 800.0), 40, seed=2)
    model = h.step()
    assert model.velocity_robot_mmps == pytest.approx(velocity, abs=80.0)
    # Unseen for 33 cycles (0.99 s) more: the filter rolls it on as rolled() does.
    truth = rolled(position, velocity, 0.99, DECEL)
    expected = rolled(model.position_robot_mm, model.velocity_robot_mmps, 0.99, DECEL)
    for _ in range(33):
        model = h.step()
    assert model.position_robot_mm == pytest.approx(expected[0], abs=1.0)
    assert model.velocity_robot_mmps == pytest.approx(expected[1], abs=1.0)
    assert model.position_robot_mm == pytest.approx(truth[0], abs=100.0)


def test_an_unseen_ball_comes_to_rest_at_its_end_position():
    h = Harness()
    position, velocity = _track_rolling_ball(h, (1000.0, 500.0), (900.0, -300.0), 30, seed=3)
    model = h.step()
    end = model.end_position_field_mm
    rest_robot, _ = rolled(model.position_robot_mm, model.velocity_robot_mmps, math.inf, DECEL)
    # Robot at (1000, 500) facing +y: robot (x, y) is field (1000 - y, 500 + x).
    assert end == pytest.approx((1000.0 - rest_robot[1], 500.0 + rest_robot[0]), abs=1e-6)
    true_rest, _ = rolled(position, velocity, math.inf, DECEL)
    assert end == pytest.approx((1000.0 - true_rest[1], 500.0 + true_rest[0]), abs=150.0)
    for _ in range(200):  # 6 s: stopped long ago
        model = h.step()
    assert model.velocity_robot_mmps == (0.0, 0.0)
    assert model.position_field_mm == pytest.approx(end, abs=1e-6)
    assert model.end_position_field_mm == pytest.approx(end, abs=1e-6)


def test_after_preview_ball_in_the_after_preview_robot_frame():
    h = Harness(preview_ms=1000)
    h.engine = MotionEngineState(after_preview_robot=Pose2D(500.0, 0.0, math.pi / 2))
    h.step((1000.0, 0.0), cov=(1.0, 0.0, 1.0))
    model = h.step((1000.0, 0.0), cov=(1.0, 0.0, 1.0))
    # At rest at (1000, 0): from (500, 0) facing +y it is 500 mm to the right.
    assert model.after_preview_robot_mm == pytest.approx((0.0, -500.0), abs=1.0)
    # Rolling at 500 mm/s along x (after the next cycle's 30 ms of deceleration): 1 s
    # later it is 500 - 175 = 325 mm further (it stops at 1.43 s).
    h.module.kf.x[2:, 0] = (500.0 + DECEL * 0.03, 0.0)
    model = h.step()
    assert model.velocity_robot_mmps == pytest.approx((500.0, 0.0))
    x, y = model.position_robot_mm
    assert model.after_preview_robot_mm == pytest.approx((y, -(x + 325.0 - 500.0)), abs=1e-6)


def test_field_frame_position_and_covariance_from_the_robot_pose():
    h = Harness()
    h.step((1000.0, 0.0), cov=(400.0 ** 2, 0.0, 20.0 ** 2))
    model = h.step((1000.0, 0.0), cov=(400.0 ** 2, 0.0, 20.0 ** 2))
    # Robot at (1000, 500) facing +y: the ball 1 m ahead is at (1000, 1500).
    assert model.position_field_mm == pytest.approx((1000.0, 1500.0), abs=1.0)
    xx, xy, yy = model.covariance_robot_mm2
    assert xx > 10.0 * yy  # uncertain along the robot's x ...
    assert model.covariance_field_mm2 == pytest.approx((yy, -xy, xx), abs=1e-6)  # ... the field's y


def test_rotate_covariance_keeps_the_trace_and_turns_the_axes():
    cov = (900.0, 120.0, 100.0)
    for angle in (-math.pi, -1.0, 0.3, math.pi):
        xx, xy, yy = rotate_covariance(cov, angle)
        assert xx + yy == pytest.approx(1000.0)
        assert xx * yy - xy * xy == pytest.approx(900.0 * 100.0 - 120.0 ** 2)
    assert rotate_covariance(cov, math.pi) == pytest.approx(cov)
    assert rotate_covariance((1.0, 0.0, 0.0), math.pi / 4) == pytest.approx((0.5, 0.5, 0.5))


def test_lost_after_the_lost_time():
    h = Harness(lost_after_ms=300)
    h.step((1500.0, 0.0))
    h.step((1500.0, 0.0))
    ages = []
    for _ in range(12):
        model = h.step()
        ages.append((model.age_ms, model.lost))
    assert all(lost == (age > 300) for age, lost in ages)
    assert ages[-1] == (360, True) and model.known


def test_kick_off_set_puts_the_ball_on_the_centre_spot():
    h = Harness()
    h.game = GameState(state="ready")
    assert not h.step().known
    h.pose = RobotPose(pose_field=Pose2D(-1000.0, 0.0, 0.0), std_x_mm=30.0, std_y_mm=30.0,
                       quality=0.9)
    h.game = GameState(state="set")
    model = h.step()
    assert model.known and model.age_ms == 0 and not model.seen_this_frame
    assert model.position_robot_mm == (1000.0, 0.0)
    assert model.position_field_mm == pytest.approx((0.0, 0.0))
    assert model.covariance_robot_mm2 == pytest.approx((50.0 ** 2 + 30.0 ** 2, 0.0,
                                                        50.0 ** 2 + 30.0 ** 2))
    assert model.velocity_robot_mmps == (0.0, 0.0)
    model = h.step((1020.0, 10.0))  # seen there: the percept is folded in
    assert model.seen_this_frame and model.position_robot_mm[0] > 1000.0


def test_penalty_kick_and_shoot_out_sets_place_nothing():
    for game in (GameState(state="set", set_play="penalty_kick"),
                 GameState(state="set", game_phase="penalty_shoot_out")):
        h = Harness()
        h.game = game
        assert not h.step().known


def test_ready_forgets_the_ball_unless_it_is_seen():
    h = Harness()
    h.step((1500.0, 0.0))
    h.step((1500.0, 0.0))
    h.game = GameState(state="ready")
    assert not h.step().known
    h = Harness()
    h.step((1500.0, 0.0))
    h.step((1500.0, 0.0))
    h.game = GameState(state="ready")
    assert h.step((1500.0, 0.0)).known  # seen in that frame: kept
    assert h.step().known  # still Ready: no new event


def test_a_set_play_forgets_the_ball_placed_elsewhere():
    h = Harness()
    h.step((1500.0, 0.0))
    h.step((1500.0, 0.0))
    h.game = GameState(state="playing", set_play="kick_in")
    assert not h.step().known
    h.step((-800.0, 900.0))  # the placed ball: confirmed by a second percept
    model = h.step((-800.0, 900.0))
    assert model.known and model.position_robot_mm == pytest.approx((-800.0, 900.0), abs=1.0)
