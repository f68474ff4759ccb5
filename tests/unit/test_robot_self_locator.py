"""SelfLocator: convergence, odometry prediction, angle wrap at +-pi, gating, hypotheses from
templates after a kidnap, merging, symmetry cues, penalty re-entry, the cooperative ball step."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from match_runtime.config import MatchConfig
from match_runtime.field import FIELD, sideline_pose
from match_runtime.messages import Pose2D, SceneSnapshot, Vec3
from robot_agent.framework import Inputs, ModuleContext
from robot_agent.geometry import compose, wrap_angle
from robot_agent.hardware.percept_oracle import PerceptOracle, PerceptOracleParameters
from robot_agent.modules.cognition.self_locator import Hypothesis, SelfLocator
from robot_agent.motion_engine.nao_model import SENSOR_JOINT_NAMES
from robot_agent.representations import (
    BallPercept,
    BallPercepts,
    CenterCirclePercepts,
    FallDownState,
    FieldLinePercepts,
    FrameInfo,
    GameState,
    GoalPostPercept,
    GoalPostPercepts,
    HarnessRequests,
    LineCrossingPercept,
    LineCrossingPercepts,
    MotionSensorData,
    Odometry,
    PenaltyMarkPercepts,
    RobotPercept,
    RobotPercepts,
    RobotPose,
    Teammate,
    TeammateData,
    TeammatesBall,
)

CONTEXT = ModuleContext(team=1, player=2, config=MatchConfig())
NO_BALL = Vec3(1e5, 1e5, 50.0)


def _locator(start: Pose2D | None = None, **overrides) -> SelfLocator:
    if start is not None:
        overrides["start_pose_field"] = [start.x_mm, start.y_mm, start.theta_rad]
    return SelfLocator.create(CONTEXT, overrides)


class _Clock:
    def __init__(self) -> None:
        self.frame = 0

    def board(self, odometry=Pose2D(0, 0, 0), game=None, percepts=None, teammates_ball=None,
              mirror=False, balls=(), head_yaw=0.0, robots=(), teammates=()):
        self.frame += 1
        percepts = percepts or {}
        board = {Odometry: Odometry(pose_odometry=odometry),
                 FrameInfo: FrameInfo(tick=3 * self.frame, time_ms=30 * self.frame),
                 GameState: game or GameState(state="playing"), FallDownState: FallDownState(),
                 GoalPostPercepts: GoalPostPercepts(), LineCrossingPercepts: LineCrossingPercepts(),
                 FieldLinePercepts: FieldLinePercepts(), CenterCirclePercepts: CenterCirclePercepts(),
                 PenaltyMarkPercepts: PenaltyMarkPercepts(),
                 BallPercepts: BallPercepts(balls=tuple(balls)),
                 TeammatesBall: teammates_ball or TeammatesBall(),
                 HarnessRequests: HarnessRequests(mirror_belief=mirror),
                 RobotPercepts: RobotPercepts(robots=tuple(robots)),
                 TeammateData: TeammateData(teammates=tuple(teammates)),
                 MotionSensorData: MotionSensorData(joint_angles_rad=tuple(
                     head_yaw if name == "HeadYaw" else 0.0 for name in SENSOR_JOINT_NAMES))}
        board.update(percepts)
        return board


def _step(locator, clock, **kwargs) -> RobotPose:
    return locator.provide(Inputs(clock.board(**kwargs), SelfLocator.REQUIRES, "test"))[0]


def _errors(estimate: RobotPose, truth: Pose2D) -> tuple[float, float]:
    p = estimate.pose_field
    return (math.hypot(p.x_mm - truth.x_mm, p.y_mm - truth.y_mm),
            abs(wrap_angle(p.theta_rad - truth.theta_rad)))


def _oracle_percepts(oracle, truth, head, ball=NO_BALL):
    scene = SceneSnapshot(own_pose_field=truth, head_yaw_rad=head, ball_field_mm=ball, robots=[])
    balls, posts, crossings, _, lines, circle, mark = oracle.perceive(scene)
    return balls, {GoalPostPercepts: posts, LineCrossingPercepts: crossings,
                   FieldLinePercepts: lines, CenterCirclePercepts: circle, PenaltyMarkPercepts: mark}


def _run_with_oracle(locator, truth, cycles, seed=3, clock=None, **kwargs) -> RobotPose:
    """The robot stands at ``truth`` scanning with its head; percepts from the oracle."""
    oracle = PerceptOracle(PerceptOracleParameters(), np.random.default_rng(seed))
    clock = clock or _Clock()
    pose = None
    for cycle in range(cycles):
        head = 1.0 * math.sin(cycle * 0.1)
        _, percepts = _oracle_percepts(oracle, truth, head)
        pose = _step(locator, clock, percepts=percepts, head_yaw=head, **kwargs)
    return pose


def test_starts_at_the_sideline_pose():
    locator = SelfLocator.create(CONTEXT)
    pose = _step(locator, _Clock())
    assert pose.pose_field == sideline_pose(1, 2)
    assert 0.0 < pose.quality < 1.0 and pose.hypotheses == 2  # the best and its mirror twin
    twin = locator.hypotheses[1].x
    start = sideline_pose(1, 2)
    assert twin[:2] == pytest.approx([-start.x_mm, -start.y_mm])
    assert wrap_angle(twin[2] - start.theta_rad - math.pi) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("truth, offset", [
    (Pose2D(2500.0, 800.0, 0.3), (300.0, -250.0, 0.15)),
    (Pose2D(-1200.0, -1500.0, -2.0), (-250.0, 300.0, -0.15)),
])
def test_converges_from_an_offset_start(truth, offset):
    start = Pose2D(truth.x_mm + offset[0], truth.y_mm + offset[1], truth.theta_rad + offset[2])
    locator = _locator(start, start_std_mm=400.0, start_std_rad=0.3)
    after = _run_with_oracle(locator, truth, cycles=300)
    distance, angle = _errors(after, truth)
    assert distance < 80.0 and angle < 0.04
    assert after.quality > 0.6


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
    clock = _Clock()
    odometry = Pose2D(0.0, 0.0, 0.0)
    first = _step(locator, clock, odometry=odometry)
    step = Pose2D(10.0, 0.0, 0.02)  # forward while turning left, through +pi
    for _ in range(20):
        odometry = compose(odometry, step)
        pose = _step(locator, clock, odometry=odometry)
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
    pose = _step(locator, _Clock(), percepts={GoalPostPercepts: GoalPostPercepts(posts=(outlier,))})
    assert _errors(pose, truth)[0] < 5.0


def test_a_crossing_seen_in_part_may_be_the_fuller_crossing():
    """A far T whose stem is lost in the image comes as an L: it still corrects the pose."""
    truth = Pose2D(0.0, 1000.0, math.pi / 2)  # facing the T of the halfway line at (0, 3000)
    locator = _locator(Pose2D(250.0, 1000.0, math.pi / 2), start_std_mm=200.0, start_std_rad=0.05)
    clock = _Clock()
    seen = LineCrossingPercept(position_robot_mm=(2000.0, 0.0),
                               covariance_robot_mm2=(900.0, 0.0, 900.0), kind="L")
    for _ in range(6):
        pose = _step(locator, clock, percepts={
            LineCrossingPercepts: LineCrossingPercepts(crossings=(seen,))})
    assert _errors(pose, truth)[0] < 60.0  # from 250 mm: the L was taken for the T
    # ... but an X never stands for a T or an L.
    assert {tuple(p) for p in locator.model.candidates["X"]} == \
        {tuple(p) for p in locator.model.points["X"]}


@pytest.mark.parametrize("truth", [Pose2D(2600.0, -1300.0, 0.4), Pose2D(-3200.0, 1800.0, -2.9),
                                   Pose2D(600.0, 500.0, 3.1)])
def test_recovers_from_a_kidnap_through_templates(truth):
    """Believed at the sideline, really elsewhere: new hypotheses from recent percepts win."""
    locator = _locator(Pose2D(-3000.0, -3000.0, math.pi / 2), start_std_mm=50.0, start_std_rad=0.05)
    pose = _run_with_oracle(locator, truth, cycles=170)
    distance, angle = _errors(pose, truth)
    mirrored = _errors(pose, Pose2D(-truth.x_mm, -truth.y_mm, truth.theta_rad + math.pi))
    assert min(distance, mirrored[0]) < 150.0 and min(angle, mirrored[1]) < 0.06
    assert pose.hypotheses >= 1


def test_own_half_in_ready_picks_the_right_twin():
    truth = Pose2D(-2600.0, 1300.0, 0.2)  # team 1 defends -x: own half
    locator = _locator(Pose2D(2600.0, -1300.0, 0.2 + math.pi), start_std_mm=100.0, start_std_rad=0.1)
    pose = _run_with_oracle(locator, truth, cycles=200, game=GameState(state="ready"))
    distance, angle = _errors(pose, truth)
    assert distance < 150.0 and angle < 0.06


def test_a_ready_after_a_goal_does_not_pull_a_robot_into_its_own_half():
    """After a goal the robots walk back from wherever they are: no own-half cue then."""
    truth = Pose2D(2600.0, -1300.0, 0.2)  # team 1 in the opponent half
    locator = _locator(truth, start_std_mm=50.0, start_std_rad=0.05)
    clock = _Clock()
    _run_with_oracle(locator, truth, cycles=50, clock=clock, game=GameState(state="playing"))
    pose = _run_with_oracle(locator, truth, cycles=150, clock=clock, game=GameState(state="ready"))
    distance, angle = _errors(pose, truth)
    assert distance < 150.0 and angle < 0.06


def test_the_teammates_ball_corrects_a_mirrored_belief():
    truth = Pose2D(1800.0, -900.0, 0.5)
    locator = _locator(truth, start_std_mm=50.0, start_std_rad=0.05)
    oracle = PerceptOracle(PerceptOracleParameters(), np.random.default_rng(4))
    ball = Vec3(2600.0, -400.0, 50.0)
    teammates = TeammatesBall(position_field_mm=(2620.0, -380.0), covariance_field_mm2=(1e4, 0.0, 1e4),
                              age_ms=400, weight=0.9, contributors=(3,))
    clock = _Clock()
    pose = None
    for cycle in range(300):
        balls, percepts = _oracle_percepts(oracle, truth, 0.3 * math.sin(cycle * 0.1), ball)
        pose = _step(locator, clock, percepts=percepts, balls=balls.balls, teammates_ball=teammates,
                     mirror=cycle == 20)
        if cycle == 21:
            assert _errors(pose, truth)[0] > 3000.0  # mirrored now
    distance, angle = _errors(pose, truth)
    assert distance < 150.0 and angle < 0.06
    assert pose.symmetry_confidence > 0.9


def _heard(*players: int, time_ms: int) -> tuple[Teammate, ...]:
    return tuple(Teammate(player=k, sent_ms=time_ms - 500, received_ms=time_ms - 400,
                          pose_field=Pose2D(0.0, 0.0, 0.0), pose_quality=0.9, ball_field_mm=None,
                          ball_velocity_field_mmps=(0.0, 0.0), ball_age_ms=-1, fallen=False, role=0)
                 for k in players)


def test_one_teammates_mirrored_ball_does_not_flip_a_robot_when_others_are_heard():
    """A false or mirrored ball from one teammate must not flip a robot sure of its side that
    sees the ball right: with two teammates heard from, the ball tells the side only if both
    are behind it (or the robot is unsure of its side)."""
    truth = Pose2D(1800.0, -900.0, 0.5)
    ball = Vec3(2600.0, -400.0, 50.0)
    right = TeammatesBall(position_field_mm=(2620.0, -380.0), covariance_field_mm2=(1e4, 0.0, 1e4),
                          age_ms=400, weight=0.9, contributors=(3, 4))
    mirrored = msgspec.structs.replace(right, position_field_mm=(-2620.0, 380.0))
    for contributors, flipped in (((3,), False), ((3, 4), True)):
        locator = _locator(truth, start_std_mm=50.0, start_std_rad=0.05)
        oracle = PerceptOracle(PerceptOracleParameters(), np.random.default_rng(4))
        clock = _Clock()
        cue = msgspec.structs.replace(mirrored, contributors=contributors)
        for cycle in range(250):
            balls, percepts = _oracle_percepts(oracle, truth, 0.3 * math.sin(cycle * 0.1), ball)
            pose = _step(locator, clock, percepts=percepts, balls=balls.balls,
                         teammates_ball=right if cycle < 50 else cue,
                         teammates=_heard(3, 4, time_ms=30 * clock.frame + 30))
            if cycle == 49:
                assert pose.symmetry_confidence > 0.9  # the right ball confirmed the side
        assert (_errors(pose, truth)[0] > 3000.0) == flipped, contributors


def test_the_teammates_ball_missing_where_the_belief_looks_counts_against_the_belief():
    """The head looks where the (mirrored) belief puts the teammates' ball and sees no ball:
    the mirrored hypothesis loses score against its twin (the truth, the ball behind it), though
    not enough to switch on this cue alone (an occluded ball must not flip a robot)."""
    truth = Pose2D(-800.0, 600.0, 0.0)
    locator = _locator(truth, start_std_mm=50.0, start_std_rad=0.05)
    oracle = PerceptOracle(PerceptOracleParameters(), np.random.default_rng(6))
    ball = Vec3(-1800.0, 300.0, 50.0)  # behind the robot: never in its view
    teammates = TeammatesBall(position_field_mm=(-1790.0, 310.0), covariance_field_mm2=(1e4, 0.0, 1e4),
                              age_ms=300, weight=0.9, contributors=(3,))
    clock = _Clock()
    pose = _step(locator, clock)
    for cycle in range(120):
        believed = pose.pose_field
        head = wrap_angle(math.atan2(310.0 - believed.y_mm, -1790.0 - believed.x_mm) - believed.theta_rad)
        head = max(-2.0, min(2.0, head))
        balls, percepts = _oracle_percepts(oracle, truth, head, ball)
        pose = _step(locator, clock, percepts=percepts, teammates_ball=teammates, head_yaw=head,
                     mirror=cycle == 20)
    assert _errors(pose, truth)[0] > 1500.0  # still mirrored
    best, twin = locator.hypotheses[0], locator.hypotheses[1]
    assert math.hypot(twin.x[0] - truth.x_mm, twin.x[1] - truth.y_mm) < 150.0
    assert twin.score > best.score + 5.0


def _ball_only_robot_after_a_kidnap(team_says: bool) -> tuple[float, float]:
    """A robot that sees only the ball (1.5 m ahead) and a teammate (1 m ahead, 1 m left),
    believing itself 2.6 m and 60 deg away: its errors after 4 s."""
    truth = Pose2D(500.0, 1000.0, 0.0)
    locator = _locator(Pose2D(-2000.0, 1500.0, 1.0), start_std_mm=100.0, start_std_rad=0.05)
    ball = BallPercept(position_robot_mm=(1500.0, 0.0), covariance_robot_mm2=(900.0, 0.0, 900.0))
    mate = RobotPercept(position_robot_mm=(1000.0, 1000.0), covariance_robot_mm2=(2500.0, 0.0, 2500.0), team=1)
    clock = _Clock()
    pose = None
    for _ in range(130):
        says = {}
        if team_says:
            now = 30 * (clock.frame + 1)
            says = {"teammates_ball": TeammatesBall(position_field_mm=(2000.0, 1000.0),
                                                    covariance_field_mm2=(2500.0, 0.0, 2500.0),
                                                    age_ms=300, weight=0.9, contributors=(4,)),
                    "teammates": [Teammate(player=4, sent_ms=now - 400, received_ms=now - 300,
                                           pose_field=Pose2D(1500.0, 2000.0, -1.0), pose_quality=0.9,
                                           ball_field_mm=(2000.0, 1000.0), ball_velocity_field_mmps=(0.0, 0.0),
                                           ball_age_ms=100, fallen=False, role=0)]}
        pose = _step(locator, clock, balls=(ball,), robots=(mate,), **says)
    return _errors(pose, truth)


def test_a_ball_only_robot_recovers_from_the_teammates_ball_and_a_teammate():
    distance, angle = _ball_only_robot_after_a_kidnap(team_says=True)
    assert distance < 300.0 and angle < math.radians(10.0)


def test_a_ball_only_robot_without_team_messages_stays_lost():
    distance, angle = _ball_only_robot_after_a_kidnap(team_says=False)
    assert distance > 2000.0


def test_reentry_hypotheses_on_both_touchlines_after_a_penalty():
    locator = _locator(Pose2D(-2000.0, 1000.0, 0.0))
    clock = _Clock()
    _step(locator, clock, game=GameState(state="playing", penalty=4))
    pose = _step(locator, clock, game=GameState(state="playing"))
    expected_x = -(FIELD.half_length_mm - 1300.0)  # team 1 defends -x
    poses = [(h.x[0], h.x[1], h.x[2]) for h in locator.hypotheses]
    assert pose.hypotheses == len(poses) >= 2
    assert {round(y) for _, y, _ in poses} == {round(FIELD.half_width_mm), -round(FIELD.half_width_mm)}
    for x, y, theta in poses:
        assert x < 0.0 and abs(x - expected_x) <= 1000.0 + 1e-6  # own half, about the mark
        assert theta == pytest.approx(-math.copysign(math.pi / 2, y))  # facing into the field


def test_reentry_then_the_percepts_choose_the_touchline():
    truth = Pose2D(-3200.0, -3000.0, math.pi / 2)
    locator = _locator(Pose2D(-2000.0, 1000.0, 0.0))
    clock = _Clock()
    _step(locator, clock, game=GameState(state="playing", penalty=4))
    pose = _run_with_oracle(locator, truth, cycles=150, clock=clock)
    distance, angle = _errors(pose, truth)
    assert distance < 150.0 and angle < 0.06


def test_coinciding_hypotheses_merge_and_poor_ones_are_pruned():
    locator = _locator(Pose2D(1000.0, 0.0, 0.0))
    base = locator.hypotheses[0]
    locator.hypotheses += [
        Hypothesis(x=np.array([1100.0, 50.0, 0.1]), P=base.P.copy(), score=base.score - 1.0, validity=0.5),
        Hypothesis(x=np.array([-2000.0, 0.0, 1.0]), P=base.P.copy(), score=base.score - 50.0, validity=0.5),
        Hypothesis(x=np.array([-2000.0, 2000.0, 1.0]), P=base.P.copy(), score=base.score - 5.0, validity=0.5)]
    _step(locator, _Clock())
    kept = [tuple(np.round(h.x[:2])) for h in locator.hypotheses]
    assert kept == [(1000.0, 0.0), (-1000.0, 0.0), (-2000.0, 2000.0)]  # the twin is kept


def test_the_best_moves_onto_a_better_hypothesis_beside_it_and_keeps_its_side():
    """A better hypothesis within the merge distance of the best replaces it (as the one beside
    the twin would replace the twin): merging must not favour the mirrored side."""
    locator = _locator(Pose2D(1000.0, 0.0, 0.0))
    base = locator.hypotheses[0]
    locator.hypotheses.append(Hypothesis(x=np.array([1150.0, 60.0, 0.1]), P=base.P.copy() * 0.5,
                                         score=base.score + 1.5, validity=0.9))  # within the hysteresis
    _step(locator, _Clock())
    best, twin = locator.hypotheses[0], locator.hypotheses[1]
    assert best.x[:2] == pytest.approx([1150.0, 60.0], abs=1.0) and best.validity == pytest.approx(0.9)
    assert math.hypot(twin.x[0] + best.x[0], twin.x[1] + best.x[1]) < 250.0  # still its twin


def test_a_poor_best_does_not_lose_its_side_to_a_slightly_better_twin():
    """However little the best explains, its mirror twin needs the twin margin."""
    locator = _locator(Pose2D(1000.0, 500.0, 0.3))
    base = locator.hypotheses[0]
    base.validity = 0.2
    locator.hypotheses.append(Hypothesis(x=np.array([-1000.0, -500.0, 0.3 - math.pi]), P=base.P.copy(),
                                         score=base.score + 5.0, validity=0.2))
    pose = _step(locator, _Clock())
    assert pose.pose_field.x_mm == pytest.approx(1000.0, abs=1.0)


def test_a_broken_covariance_is_repaired_not_raised():
    truth = Pose2D(3000.0, 0.0, 0.0)
    locator = _locator(truth)
    locator.hypotheses[0].P = np.array([[1.0, 2.0, 0.0], [2.0, 1.0, 0.0], [0.0, 0.0, -1.0]])
    clock = _Clock()
    pose = _step(locator, clock, odometry=Pose2D(10.0, 0.0, 0.0))
    _step(locator, clock, odometry=Pose2D(20.0, 0.0, 0.0))
    assert np.all(np.linalg.eigvalsh(locator.hypotheses[0].P) > 0.0)
    assert _errors(pose, truth)[0] < 50.0
