"""RobotMapProvider: confirmation of new tracks, association of several robots, the field
frame through the odometry and the pose (a pose jump moves the map rigidly), dropping
(unseen too long, in view and not seen, not while fallen), jersey votes, fallen flag."""

from __future__ import annotations

import math

import numpy as np
import pytest

from match_runtime.config import MatchConfig
from match_runtime.messages import Pose2D
from robot_agent.framework import Inputs, ModuleContext
from robot_agent.geometry import compose, inverse, to_local, to_parent
from robot_agent.modules.cognition.robot_map_provider import RobotMapProvider
from robot_agent.representations import (
    FallDownState,
    FrameInfo,
    HeadJointRequest,
    Odometry,
    RobotMap,
    RobotPercept,
    RobotPercepts,
    RobotPose,
)

CONTEXT = ModuleContext(team=1, player=2, config=MatchConfig())
SIGMA = 40.0
COV = (SIGMA ** 2, 0.0, SIGMA ** 2)


class Harness:
    """The robot stands at ``pose`` (field); odometry starts elsewhere, as in a match."""

    def __init__(self, **overrides) -> None:
        self.module = RobotMapProvider.create(CONTEXT, overrides)
        self.time_ms = 0
        self.odometry = Pose2D(300.0, -200.0, 0.7)
        self.pose = Pose2D(-1000.0, 0.0, 0.0)
        self.head_yaw = 0.0
        self.fallen = False
        self.rng = np.random.default_rng(4)

    def step(self, *robots, noise: bool = False, move: Pose2D | None = None) -> RobotMap:
        """``robots``: (x, y, team[, fallen]) in the field frame, seen from the true pose."""
        if move is not None:
            self.odometry = compose(self.odometry, move)
            self.pose = compose(self.pose, move)
        percepts = []
        for x, y, team, *fallen in robots:
            rx, ry = to_local(self.pose, x, y)
            if noise:
                rx, ry = np.array([rx, ry]) + self.rng.normal(0.0, SIGMA, 2)
            percepts.append(RobotPercept(position_robot_mm=(float(rx), float(ry)),
                                         covariance_robot_mm2=COV, team=team,
                                         fallen=bool(fallen and fallen[0])))
        board = {RobotPercepts: RobotPercepts(robots=tuple(percepts)),
                 Odometry: Odometry(pose_odometry=self.odometry),
                 RobotPose: RobotPose(pose_field=self.pose, quality=1.0),
                 HeadJointRequest: HeadJointRequest(yaw_rad=self.head_yaw),
                 FallDownState: FallDownState(fallen=self.fallen),
                 FrameInfo: FrameInfo(tick=self.time_ms // 10, time_ms=self.time_ms)}
        robot_map = self.module.provide(Inputs(board, RobotMapProvider.REQUIRES, "test"))
        self.time_ms += 30
        return robot_map


def test_a_track_is_reported_once_a_second_percept_confirms_it():
    h = Harness(confirm_window_ms=200)
    assert h.step((0.0, 500.0, 2)).robots == ()  # tentative
    for _ in range(10):
        assert h.step().robots == ()  # expired unconfirmed
    assert h.step((0.0, 500.0, 2)).robots == ()  # a new tentative track, not the old one
    (robot,) = h.step((10.0, 490.0, 2)).robots
    assert robot.position_field_mm == pytest.approx((5.0, 495.0), abs=10.0)
    assert robot.age_ms == 0


def test_several_robots_are_associated_and_filtered():
    h = Harness()
    truth = [(0.0, 500.0, 2), (300.0, -400.0, 1), (800.0, 100.0, 2)]
    for cycle in range(60):
        order = truth if cycle % 2 else truth[::-1]  # percept order does not matter
        robot_map = h.step(*order, noise=True)
    assert len(robot_map.robots) == 3
    for robot in robot_map.robots:
        x, y, team = min(truth, key=lambda t: math.dist(t[:2], robot.position_field_mm))
        assert math.dist((x, y), robot.position_field_mm) < SIGMA
        assert robot.team == team
        assert math.hypot(*robot.velocity_field_mmps) < 150.0
        assert robot.covariance_field_mm2[0] < SIGMA ** 2


def test_a_walking_robot_is_tracked_with_its_velocity():
    h = Harness()
    position, velocity = np.array([0.0, -600.0]), np.array([200.0, 150.0])
    for _ in range(100):
        robot_map = h.step((*position, 2), noise=True)
        position = position + velocity * 0.03
    (robot,) = robot_map.robots
    assert robot.velocity_field_mmps == pytest.approx(tuple(velocity), abs=60.0)
    # Unseen (looking away) its velocity decays: 1 s after the first unseen cycle, e^-1.
    h.head_yaw = 1.5
    h.step()
    (first,) = h.step().robots
    for _ in range(33):
        (robot,) = h.step().robots
    ratio = math.hypot(*robot.velocity_field_mmps) / math.hypot(*first.velocity_field_mmps)
    assert ratio == pytest.approx(math.exp(-0.99))


def test_the_own_walk_and_a_pose_jump_move_nothing_but_the_frame():
    h = Harness()
    for _ in range(5):
        h.step((0.0, 500.0, 2), (500.0, -300.0, 1))
    for _ in range(10):  # the robot walks and turns; the robots stand
        robot_map = h.step((0.0, 500.0, 2), (500.0, -300.0, 1),
                           move=Pose2D(20.0, 5.0, 0.03))
    positions = sorted(r.position_field_mm for r in robot_map.robots)
    assert np.array(positions) == pytest.approx(np.array([(0.0, 500.0), (500.0, -300.0)]),
                                                abs=5.0)
    # The self-locator jumps by 1 m and 0.5 rad: the map moves with it, rigidly.
    old = h.pose
    h.pose = compose(h.pose, Pose2D(1000.0, 0.0, 0.5))
    moved = compose(h.pose, inverse(old))
    robot_map = h.step()
    expected = sorted(to_parent(moved, x, y) for x, y in positions)
    assert np.array(sorted(r.position_field_mm for r in robot_map.robots)) == pytest.approx(
        np.array(expected), abs=5.0)
    # Percepts seen from the (new) believed pose still associate: no new tracks.
    for _ in range(3):
        robot_map = h.step(*((*to_parent(moved, x, y), 0) for x, y in positions))
    assert len(robot_map.robots) == 2 and all(r.age_ms == 0 for r in robot_map.robots)


def test_unseen_out_of_view_tracks_are_dropped_after_the_forget_time():
    h = Harness(forget_after_ms=600)
    h.step((500.0, 0.0, 2))
    h.step((500.0, 0.0, 2))
    h.head_yaw = 1.5  # looking away
    ages = [len(h.step().robots) for _ in range(25)]
    assert ages == [1] * 20 + [0] * 5  # seen at 30 ms, kept while age <= 600


def test_tracks_in_view_and_not_seen_are_dropped():
    h = Harness(view_misses_to_drop=4)
    h.step((500.0, 0.0, 2))
    h.step((500.0, 0.0, 2))
    assert [len(h.step().robots) for _ in range(5)] == [1, 1, 1, 0, 0]
    far = Harness(view_misses_to_drop=4)  # too far to be expected in view
    far.step((2000.0, 0.0, 2))
    far.step((2000.0, 0.0, 2))
    assert [len(far.step().robots) for _ in range(5)] == [1] * 5


def test_no_view_misses_count_while_fallen():
    h = Harness(view_misses_to_drop=2)
    h.step((500.0, 0.0, 2))
    h.step((500.0, 0.0, 2))
    h.fallen = True
    assert [len(h.step().robots) for _ in range(5)] == [1] * 5
    h.fallen = False
    assert [len(h.step().robots) for _ in range(2)] == [1, 0]


def test_jersey_votes_decide_the_team():
    h = Harness()
    robot_map = h.step((500.0, 0.0, 1))
    (robot,) = h.step((500.0, 0.0, 2)).robots
    assert robot.team == 0  # one vote each
    for team in (1, 1, 2, 1):
        (robot,) = h.step((500.0, 0.0, team)).robots
    assert robot.team == 1  # 4 to 2
    for _ in range(3):
        (robot,) = h.step((500.0, 0.0, 2)).robots
    assert robot.team == 0  # 4 to 5: no margin
    (robot,) = h.step((500.0, 0.0, 2)).robots
    assert robot.team == 2
    assert robot_map.robots == ()


def test_fallen_flag_follows_the_last_percept():
    h = Harness()
    h.step((500.0, 0.0, 2))
    (robot,) = h.step((500.0, 0.0, 2, True)).robots
    assert robot.fallen
    (robot,) = h.step((500.0, 0.0, 2)).robots
    assert not robot.fallen


def test_the_view_test_wraps_at_pi():
    """A robot behind the robot, seen with the head turned to +-pi, is in view both ways."""
    for yaw in (math.pi, -math.pi):
        h = Harness(view_misses_to_drop=2)
        h.head_yaw = yaw
        h.step((-2000.0, 10.0, 2))
        h.step((-2000.0, 10.0, 2))
        assert [len(h.step().robots) for _ in range(2)] == [1, 0]
