"""BehaviourControl, Drake-style: fixed inputs, check the MotionRequest, the status and the log.

The options themselves are tested on input symbols in test_soccer_options.py; here the
module: which ball it plays, the after-preview stop, the direction per team, and the
behaviour log it hands to the beliefs."""

from __future__ import annotations

import math

import msgspec
import pytest

from match_runtime.config import MatchConfig
from match_runtime.field import kickoff_pose
from match_runtime.messages import Pose2D, RobotBeliefs
from robot_agent.framework import Inputs, ModuleContext
from robot_agent.geometry import pose_to_local, to_local
from robot_agent.modules.cognition.behaviour_control import BehaviourControl
from robot_agent.representations import (
    BallModel,
    FrameInfo,
    GameState,
    MotionEngineState,
    RobotPose,
    RoleAssignment,
    TacticSymbols,
    TeamBallModel,
    TeamRobotMap,
)
from teamcomm.team_message import SoccerSymbol


def _behaviour(player: int = 2, team: int = 1) -> BehaviourControl:
    return BehaviourControl.create(ModuleContext(team=team, player=player, config=MatchConfig()))


def _decide(behaviour: BehaviourControl, pose: Pose2D, ball_xy=None, state: str = "playing",
            ball_age_ms: int = 0, team_ball_xy=None, role="striker", kicking_team: int = 0,
            engine: MotionEngineState = MotionEngineState(), time_ms: int = 10_000,
            first_half: bool = True):
    ball = BallModel() if ball_xy is None else BallModel(
        position_robot_mm=to_local(pose, *ball_xy), position_field_mm=ball_xy, age_ms=ball_age_ms)
    team_ball = TeamBallModel() if team_ball_xy is None else TeamBallModel(
        position_field_mm=team_ball_xy, age_ms=800)
    board = {GameState: GameState(state=state, kicking_team=kicking_team, first_half=first_half),
             RobotPose: RobotPose(pose_field=pose, quality=0.9), BallModel: ball,
             TeamBallModel: team_ball, TeamRobotMap: TeamRobotMap(),
             RoleAssignment: RoleAssignment(role=role), TacticSymbols: TacticSymbols(),
             FrameInfo: FrameInfo(time_ms=time_ms), MotionEngineState: engine}
    return behaviour.provide(Inputs(board, BehaviourControl.REQUIRES, "test"))


@pytest.mark.parametrize("state", ["initial", "set", "finished"])
def test_stands_outside_play_without_a_role(state):
    request, status = _decide(_behaviour(), Pose2D(-1000.0, 0.0, 0.0), (0.0, 0.0), state=state)
    assert request.kind == "stand" and status.role is None


def test_stands_when_the_walk_will_end_at_the_target_not_when_passing_it():
    behaviour = _behaviour(player=4)
    target = kickoff_pose(1, 4, kicking_team=1)
    short = Pose2D(target.x_mm - 400.0, target.y_mm, target.theta_rad)  # 1 s of walk left
    request, _ = _decide(behaviour, short, state="ready", kicking_team=1,
                         engine=MotionEngineState(after_preview_robot=pose_to_local(short, target)))
    assert request.kind == "stand"
    behaviour = _behaviour(player=4)
    passing = MotionEngineState(after_preview_robot=Pose2D(400.0, 0.0, 0.0))  # walks on
    request, _ = _decide(behaviour, target, state="ready", kicking_team=1, engine=passing)
    assert request.kind == "walk_to"


def test_an_old_own_ball_gives_way_to_the_team_ball():
    behaviour = _behaviour()
    pose = Pose2D(-1000.0, 0.0, 0.0)
    _, status = _decide(behaviour, pose, (0.0, 2000.0), ball_age_ms=5000, team_ball_xy=(1500.0, 0.0))
    assert status.log.inputs["ball_field_mm"] == [1500, 0]
    _, status = _decide(behaviour, pose, (0.0, 2000.0), ball_age_ms=500, team_ball_xy=(1500.0, 0.0))
    assert status.log.inputs["ball_field_mm"] == [0, 2000]  # the own ball while fresh
    request, status = _decide(_behaviour(), pose)
    assert status.log.inputs["ball_field_mm"] is None
    assert status.soccer_symbol == SoccerSymbol.SEARCHING_BALL and request.kind == "stand"


def test_team_two_attacks_minus_x():
    pose = Pose2D(155.0, 60.0, math.pi)  # at team 2's kick pose behind the ball at the centre
    request, status = _decide(_behaviour(team=2), pose, (0.0, 0.0))
    assert request.kind == "kick" and status.soccer_symbol == SoccerSymbol.KICKING
    assert request.kick.direction_robot_rad == pytest.approx(0.0, abs=0.25)


def test_after_half_time_team_one_attacks_minus_x_and_lines_up_in_the_other_half():
    pose = Pose2D(155.0, 60.0, math.pi)
    request, _ = _decide(_behaviour(team=1), pose, (0.0, 0.0), first_half=False)
    assert request.kind == "kick"
    behaviour = _behaviour(team=1, player=3)
    request, _ = _decide(behaviour, Pose2D(3000.0, 3000.0, 0.0), state="ready", first_half=False,
                         role=None)
    target = kickoff_pose(1, 3, 0)
    mirrored = (-target.x_mm, -target.y_mm)
    assert mirrored[0] > 0.0  # the half team 2 defended before
    walk = [o for o in behaviour.body.path if o.option == "walk_to_pose"][0].params
    assert (walk.x_mm, walk.y_mm) == pytest.approx(mirrored)


def test_the_behaviour_log_reaches_the_beliefs_as_json():
    _, status = _decide(_behaviour(), Pose2D(-1000.0, 0.0, 0.0), (1000.0, 0.0))
    names = [(o.name, o.state) for o in status.log.options]
    assert names[:3] == [("play_soccer", "playing"), ("play_role", "striker"),
                         ("striker", "play_ball")]
    assert names[-1][0] == "head_control" and status.log.outputs["motion"] == "walk_to"
    walk = next(o for o in status.log.options if o.name == "walk_to_pose")
    assert set(walk.params) >= {"x_mm", "y_mm", "theta_rad"}
    beliefs = RobotBeliefs(Pose2D(0, 0, 0), 0.9, None, -1, status.role, "playing",
                           soccer_symbol=status.soccer_symbol, behaviour=status.log)
    decoded = msgspec.json.decode(msgspec.json.encode(beliefs))
    assert decoded["behaviour"]["options"][0]["name"] == "play_soccer"
    assert decoded["soccer_symbol"] == SoccerSymbol.GOING_TO_BALL
