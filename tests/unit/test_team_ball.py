"""Team ball (team_ball.py, TeammatesBallProvider, TeamBallModelProvider): the tanh age
weight times the pose quality, delay compensation through the sending time, clustering
and outlier rejection, ignored senders, the own ball as one more candidate."""

from __future__ import annotations

import math

import pytest

from match_runtime.config import MatchConfig
from match_runtime.messages import Pose2D
from robot_agent.framework import Inputs, ModuleContext
from robot_agent.modules.cognition.team_ball import (
    BallCandidate,
    TeamBallParameters,
    age_weight,
    fuse,
    teammate_balls,
)
from robot_agent.modules.cognition.team_ball_model_provider import TeamBallModelProvider
from robot_agent.modules.cognition.teammates_ball_provider import TeammatesBallProvider
from robot_agent.representations import (
    BallModel,
    FrameInfo,
    RobotPose,
    TeamBallModel,
    Teammate,
    TeammateData,
    TeammatesBall,
)

CONTEXT = ModuleContext(team=1, player=2, config=MatchConfig())
PARAMS = TeamBallParameters()
NOW = 20_000


def mate(player: int, ball, age_ms: int = 0, sent_ms: int = NOW, quality: float = 1.0,
         velocity=(0.0, 0.0), fallen: bool = False) -> Teammate:
    return Teammate(player=player, sent_ms=sent_ms, received_ms=NOW,
                    pose_field=Pose2D(0.0, 0.0, 0.0), pose_quality=quality, ball_field_mm=ball,
                    ball_velocity_field_mmps=velocity, ball_age_ms=age_ms if ball else -1,
                    fallen=fallen, role=0)


def test_age_weight_is_the_tanh_formula():
    assert age_weight(0, 15000) == 1.0
    assert age_weight(7500, 15000) == pytest.approx(1.0 - math.tanh(1.0))  # 0.238
    assert age_weight(15000, 15000) == pytest.approx(0.0360, abs=1e-4)
    (ball,) = teammate_balls((mate(3, (0.0, 0.0), age_ms=3000, quality=0.8),), NOW, PARAMS)
    assert ball.weight == pytest.approx((1.0 - math.tanh(0.4)) * 0.8)


def test_a_teammates_ball_is_rolled_on_from_its_sending_time():
    # Sent 500 ms ago, seen 200 ms before that, rolling at 1 m/s along x: rolled on by
    # 0.5 s at 350 mm/s^2 it is 500 - 350 * 0.25 / 2 = 456.25 mm further, at 825 mm/s.
    (ball,) = teammate_balls((mate(3, (100.0, -200.0), age_ms=200, sent_ms=NOW - 500,
                                   velocity=(1000.0, 0.0)),), NOW, PARAMS)
    assert ball.position_field_mm == pytest.approx((556.25, -200.0))
    assert ball.velocity_field_mmps == pytest.approx((825.0, 0.0))
    assert ball.age_ms == 700
    variance = 150.0 ** 2 + (250.0 * 0.7) ** 2  # the sender's std grown with age
    assert ball.covariance_field_mm2 == pytest.approx((variance, 0.0, variance))


def test_fallen_low_quality_unknown_and_old_balls_are_ignored():
    mates = (mate(1, (0.0, 0.0), fallen=True), mate(3, (0.0, 0.0), quality=0.29),
             mate(4, None), mate(5, (0.0, 0.0), age_ms=10_001), mate(6, (0.0, 0.0), quality=0.3))
    assert [b.player for b in teammate_balls(mates, NOW, PARAMS)] == [6]


def test_two_agreeing_balls_beat_a_fresher_one_far_away():
    mates = (mate(1, (-2500.0, 1000.0), age_ms=0),  # wrong, and the freshest
             mate(3, (1000.0, 900.0), age_ms=1000), mate(4, (1200.0, 1100.0), age_ms=1000))
    fused = fuse(teammate_balls(mates, NOW, PARAMS), PARAMS.cluster_radius_mm)
    assert fused.contributors == (3, 4)
    assert fused.position_field_mm == pytest.approx((1100.0, 1000.0))
    assert fused.age_ms == 1000
    assert fused.weight == pytest.approx(2.0 * age_weight(1000, 15000))


def test_cluster_radius_and_the_fused_covariance():
    a = BallCandidate(3, (0.0, 0.0), (100.0, 0.0), (400.0, 0.0, 400.0), 100, 1.0)
    b = BallCandidate(4, (200.0, 0.0), (300.0, 0.0), (400.0, 0.0, 400.0), 300, 1.0)
    far = BallCandidate(5, (950.0, 0.0), (0.0, 0.0), (400.0, 0.0, 400.0), 0, 1.5)
    fused = fuse([a, b, far], 777.0)  # b is within 777 mm of both: the seed b wins, 3.5
    assert fused.contributors == (3, 4, 5)
    fused = fuse([a, b, BallCandidate(5, (978.0, 0.0), (0.0, 0.0), (400.0, 0.0, 400.0), 0, 0.5)],
                 700.0)
    assert fused.contributors == (3, 4)
    assert fused.position_field_mm == pytest.approx((100.0, 0.0))
    assert fused.velocity_field_mmps == pytest.approx((200.0, 0.0))
    # Members' variance plus the spread about the mean (100 mm each side).
    assert fused.covariance_field_mm2 == pytest.approx((400.0 + 100.0 ** 2, 0.0, 400.0))
    assert fused.age_ms == 100
    assert fuse([], 777.0) is None


def _provide(module, board):
    return module.provide(Inputs(board, type(module).REQUIRES, "test"))


def test_teammates_ball_provider():
    module = TeammatesBallProvider.create(CONTEXT)
    frame = FrameInfo(tick=NOW // 10, time_ms=NOW)
    assert _provide(module, {TeammateData: TeammateData(), FrameInfo: frame}) == TeammatesBall()
    data = TeammateData(teammates=(mate(3, (1000.0, 900.0)), mate(4, (1200.0, 1100.0))))
    ball = _provide(module, {TeammateData: data, FrameInfo: frame})
    assert ball.position_field_mm == pytest.approx((1100.0, 1000.0))
    assert ball.contributors == (3, 4) and ball.age_ms == 0 and ball.weight == pytest.approx(2.0)


def _team_ball(own: BallModel, quality: float, mates) -> TeamBallModel:
    module = TeamBallModelProvider.create(CONTEXT)
    pose = RobotPose(quality=quality, covariance_field=(100.0, 0.0, 0.0, 100.0, 0.0, 0.0))
    return _provide(module, {TeammateData: TeammateData(teammates=tuple(mates)), BallModel: own,
                             RobotPose: pose, FrameInfo: FrameInfo(tick=NOW // 10, time_ms=NOW)})


def test_the_own_ball_joins_as_one_more_candidate():
    own = BallModel(position_field_mm=(1300.0, 1000.0), covariance_field_mm2=(300.0, 0.0, 300.0),
                    age_ms=0, lost=False)
    ball = _team_ball(own, 1.0, [mate(3, (1000.0, 1000.0)), mate(4, (1100.0, 1000.0))])
    assert ball.contributors == (2, 3, 4) and ball.own_ball_agrees
    assert ball.position_field_mm == pytest.approx((1133.33, 1000.0), abs=0.01)
    alone = _team_ball(own, 1.0, [])
    assert alone.contributors == (2,)
    assert alone.covariance_field_mm2 == pytest.approx((400.0, 0.0, 400.0))  # ball + pose


def test_the_own_ball_far_from_two_agreeing_teammates_does_not_agree():
    own = BallModel(position_field_mm=(-3000.0, 0.0), age_ms=0, lost=False)
    ball = _team_ball(own, 1.0, [mate(3, (1000.0, 1000.0)), mate(4, (1100.0, 1000.0))])
    assert ball.contributors == (3, 4) and not ball.own_ball_agrees
    unknown = _team_ball(BallModel(), 1.0, [mate(3, (1000.0, 1000.0))])
    assert unknown.contributors == (3,) and unknown.own_ball_agrees
    lost_pose = _team_ball(own, 0.1, [mate(3, (1000.0, 1000.0))])  # own pose too poor
    assert lost_pose.contributors == (3,) and lost_pose.own_ball_agrees
    assert _team_ball(BallModel(), 1.0, []) == TeamBallModel()
