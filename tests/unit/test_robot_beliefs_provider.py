"""RobotBeliefsProvider: fixed representations in, the published RobotBeliefs out."""

from __future__ import annotations

from match_runtime.config import MatchConfig
from match_runtime.messages import Pose2D
from robot_agent.framework import Inputs, ModuleContext
from robot_agent.modules.cognition.robot_beliefs_provider import RobotBeliefsProvider
from robot_agent.representations import (
    BallModel,
    BehaviourStatus,
    GameState,
    PoseHypotheses,
    PoseHypothesis,
    RobotPose,
    TeamBallModel,
    TeamRobotMap,
    TrackedRobot,
)

COV = (100.0, 0.0, 0.0, 100.0, 0.0, 0.01)


def _beliefs(ball: BallModel, team_ball: TeamBallModel):
    module = RobotBeliefsProvider.create(ModuleContext(team=1, player=3, config=MatchConfig()))
    hypotheses = PoseHypotheses(hypotheses=(
        PoseHypothesis(pose_field=Pose2D(100.0, 200.0, 0.5), covariance_field=COV, weight=0.75, validity=0.9),
        PoseHypothesis(pose_field=Pose2D(-100.0, -200.0, -2.6), covariance_field=COV, weight=0.25,
                       validity=0.9)))
    robot = TrackedRobot(position_field_mm=(1000.0, -500.0), velocity_field_mmps=(0.0, 0.0),
                         covariance_field_mm2=(1e4, 0.0, 1e4), team=2, fallen=False, age_ms=100)
    board = {RobotPose: RobotPose(pose_field=Pose2D(100.0, 200.0, 0.5), covariance_field=COV,
                                  quality=0.8, hypotheses=2),
             PoseHypotheses: hypotheses, BallModel: ball, TeamBallModel: team_ball,
             TeamRobotMap: TeamRobotMap(robots=(robot,)), GameState: GameState(state="playing"),
             BehaviourStatus: BehaviourStatus(role="striker")}
    return module.provide(Inputs(board, RobotBeliefsProvider.REQUIRES, "test"))


def test_every_belief_reaches_the_published_message():
    beliefs = _beliefs(BallModel(position_field_mm=(1500.0, -1000.0), age_ms=5000),
                       TeamBallModel(position_field_mm=(1480.0, -990.0), age_ms=200))
    assert beliefs.pose_field == Pose2D(100.0, 200.0, 0.5) and beliefs.pose_quality == 0.8
    assert beliefs.pose_covariance == COV
    assert beliefs.hypotheses == [(100.0, 200.0, 0.5, 0.75), (-100.0, -200.0, -2.6, 0.25)]
    assert beliefs.ball_field_mm == (1500.0, -1000.0) and beliefs.ball_age_ms == 5000
    assert beliefs.team_ball_field_mm == (1480.0, -990.0) and beliefs.team_ball_age_ms == 200
    assert beliefs.robots == [(1000.0, -500.0, 2)]
    assert beliefs.role == "striker" and beliefs.game_state == "playing"


def test_unknown_balls_are_none():
    beliefs = _beliefs(BallModel(), TeamBallModel())
    assert beliefs.ball_field_mm is None and beliefs.ball_age_ms == -1
    assert beliefs.team_ball_field_mm is None and beliefs.team_ball_age_ms == -1
