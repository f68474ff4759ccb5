"""The body's and the head's option graphs on fixed input symbols."""

from __future__ import annotations

import math
from dataclasses import replace

import msgspec
import pytest

from match_runtime.field import FIELD, kickoff_pose
from match_runtime.messages import Pose2D
from robot_agent.behaviour.head_options import HEAD_GRAPH
from robot_agent.behaviour.option_graph import OptionEngine, to_dot
from robot_agent.behaviour.soccer_options import OPPONENT_SET_PLAY_DISTANCE_MM, SOCCER_GRAPH
from robot_agent.behaviour.symbols import BehaviourInputs, BehaviourOutputs
from robot_agent.representations import (

    BallModel,
    GameState,
    MotionEngineState,
    RoleAssignment,
    TacticSymbols,
    TeamBallModel,
    TrackedRobot,
)
from teamcomm.team_message import SoccerSymbol

def _inputs(now_ms=1000, state="playing", pose=Pose2D(-1000.0, 0.0, 0.0), ball_field=None,
            role="striker", target=None, engine=MotionEngineState(), team_ball=None, **game):
    ball = BallModel()
    if ball_field is not None:
        dx, dy = ball_field[0] - pose.x_mm, ball_field[1] - pose.y_mm
        c, s = math.cos(pose.theta_rad), math.sin(pose.theta_rad)
        ball = BallModel(position_field_mm=ball_field, position_robot_mm=(c * dx + s * dy, -s * dx + c * dy),
                         age_ms=0, seen_this_frame=True, lost=False)
    tb = TeamBallModel() if team_ball is None else TeamBallModel(position_field_mm=team_ball, age_ms=500)
    in_area = ball_field is not None and ball_field[0] < -FIELD.half_length_mm + FIELD.penalty_area_depth_mm \
        and abs(ball_field[1]) < FIELD.penalty_area_width_mm / 2
    return BehaviourInputs(
        now_ms=now_ms, team=1, player=2, field=FIELD, attack=1,
        game=GameState(state=state, **game), pose=pose, pose_quality=1.0, ball=ball, team_ball=tb,
        ball_field_mm=ball_field if ball_field is not None else team_ball, engine=engine, robots=(),
        roles=RoleAssignment(role=role, target_field_mm=target),
        tactics=TacticSymbols(ball_known=ball_field is not None, ball_in_own_penalty_area=in_area))

def _run(engine, inputs):
    outputs = BehaviourOutputs()
    path = engine.execute(inputs, outputs, inputs.now_ms)
    return outputs, [(a.option, a.state) for a in path]

@pytest.mark.parametrize("state", ["initial", "set", "finished"])
def test_waiting_states_stand(state):
    outputs, path = _run(OptionEngine(SOCCER_GRAPH), _inputs(state=state))
    assert outputs.motion.kind == "stand" and path[0] == ("play_soccer", "waiting")

def test_a_penalized_robot_stands_whatever_the_state():
    outputs, path = _run(OptionEngine(SOCCER_GRAPH), _inputs(penalty=5))
    assert outputs.motion.kind == "stand" and path[0] == ("play_soccer", "penalized")

def test_ready_walks_to_the_kickoff_pose_and_stands_there():
    engine = OptionEngine(SOCCER_GRAPH)
    outputs, path = _run(engine, _inputs(state="ready", pose=Pose2D(-3000.0, -3000.0, math.pi / 2),
                                         role=None))
    assert path[:3] == [("play_soccer", "ready"), ("ready_position", "walk"), ("walk_to_pose", "going")]
    # a waypoint 500 mm on the way to (-2500, 1100): ahead, a little to the right
    assert outputs.motion.kind == "walk_to"
    waypoint = outputs.motion.target_robot
    assert math.hypot(waypoint.x_mm, waypoint.y_mm) == pytest.approx(500.0, abs=1.0)
    assert waypoint.x_mm > 400.0 and waypoint.y_mm < 0.0
    assert outputs.soccer_symbol == SoccerSymbol.POSITIONING
    there = kickoff_pose(1, 2, 0)
    outputs, path = _run(engine, _inputs(now_ms=1030, state="ready", pose=there, role=None))
    assert outputs.motion.kind == "stand" and ("walk_to_pose", "there") in path

@pytest.mark.parametrize("role, kicking_team, target", [
    ("striker", 1, (-300.0, 0.0)),  # the own kick-off: right behind the ball
    ("striker", 2, (-1050.0, 0.0)),  # outside the centre circle
    ("defender", 2, (-2500.0, 800.0)),  # the formation slot
    ("goalie", 2, (-4200.0, 0.0)),  # player 1's kick-off pose, whoever keeps goal
])
def test_the_kickoff_position_follows_the_role(role, kicking_team, target):
    inputs = _inputs(state="ready", role=role, kicking_team=kicking_team,
                     target=(-2500.0, 800.0) if role == "defender" else None)
    assert (inputs.kickoff_target.x_mm, inputs.kickoff_target.y_mm) == pytest.approx(target)


def test_ready_stops_early_where_the_robot_stands_legally_when_time_runs_out():
    legal = Pose2D(-2000.0, -1500.0, 0.0)
    outputs, path = _run(OptionEngine(SOCCER_GRAPH), _inputs(state="ready", pose=legal, secondary_time=2))
    assert ("ready_position", "stop") in path and outputs.motion.kind == "stand"
    outputs, path = _run(OptionEngine(SOCCER_GRAPH), _inputs(state="ready", pose=legal, secondary_time=8))
    assert ("ready_position", "walk") in path  # time enough: on to the formation
    for illegal in (Pose2D(300.0, -1500.0, 0.0), Pose2D(-500.0, 200.0, 0.0)):  # opponent half, circle
        _, path = _run(OptionEngine(SOCCER_GRAPH), _inputs(state="ready", pose=illegal, secondary_time=2))
        assert ("ready_position", "walk") in path
    # the kicking team may stand in the centre circle
    _, path = _run(OptionEngine(SOCCER_GRAPH), _inputs(state="ready", pose=Pose2D(-500.0, 200.0, 0.0),
                                                       secondary_time=2, kicking_team=1))
    assert ("ready_position", "stop") in path


def test_the_striker_waits_outside_the_circle_until_the_opponents_kick_off_frees_the_ball():
    _, path = _run(OptionEngine(SOCCER_GRAPH), _inputs(ball_field=(0.0, 0.0), kicking_team=2,
                                                       secondary_time=7))
    assert ("striker", "wait_legal") in path
    _, path = _run(OptionEngine(SOCCER_GRAPH), _inputs(ball_field=(0.0, 0.0), kicking_team=2))
    assert ("striker", "play_ball") in path  # the ball is free
    _, path = _run(OptionEngine(SOCCER_GRAPH), _inputs(ball_field=(0.0, 0.0), kicking_team=1,
                                                       secondary_time=7))
    assert ("striker", "play_ball") in path  # the own kick-off


def test_the_striker_goes_to_the_kick_pose_and_kicks_there():
    engine = OptionEngine(SOCCER_GRAPH)
    ball = (1000.0, 300.0)
    outputs, path = _run(engine, _inputs(ball_field=ball))
    assert ("kick_ball", "approach") in path and outputs.motion.kind == "walk_to"
    assert outputs.soccer_symbol == SoccerSymbol.GOING_TO_BALL
    heading = math.atan2(-ball[1], FIELD.half_length_mm - ball[0])
    # the ball before the left foot: 155 mm ahead, 60 mm to the left
    kick_pose = Pose2D(ball[0] - 155.0 * math.cos(heading) + 60.0 * math.sin(heading),
                       ball[1] - 155.0 * math.sin(heading) - 60.0 * math.cos(heading), heading)
    outputs, path = _run(engine, _inputs(now_ms=1030, ball_field=ball, pose=kick_pose))
    assert ("kick_ball", "kick") in path and outputs.motion.kind == "kick"
    assert outputs.motion.kick.direction_robot_rad == pytest.approx(0.0, abs=1e-9)
    assert outputs.soccer_symbol == SoccerSymbol.KICKING
    kicking = MotionEngineState(motion="kick")
    _, path = _run(engine, _inputs(now_ms=1060, ball_field=ball, pose=kick_pose, engine=kicking))
    assert ("kick_ball", "kicking") in path
    _, path = _run(engine, _inputs(now_ms=1090, ball_field=ball, pose=kick_pose))
    assert ("kick_ball", "kicked") in path  # the engine walks again: done, re-armed next frame

def test_a_robot_right_before_the_ball_makes_the_kick_go_past_it():
    ball = (0.0, 0.0)
    opponent = TrackedRobot(position_field_mm=(250.0, 100.0), velocity_field_mmps=(0.0, 0.0),
                            covariance_field_mm2=(1e4, 0.0, 1e4), team=2, fallen=False, age_ms=0)
    free = _run(OptionEngine(SOCCER_GRAPH), _inputs(ball_field=ball))
    inputs = replace(_inputs(ball_field=ball), robots=(opponent,))
    engine = OptionEngine(SOCCER_GRAPH)
    outputs, _ = _run(engine, inputs)
    walk = [a.params for a in engine.path if a.option == "walk_to_pose"][0]
    assert walk.theta_rad == pytest.approx(-0.8)  # the robot stands left of the line: kick right
    assert free[0].motion.kind == "walk_to"
    far = msgspec.structs.replace(opponent, position_field_mm=(1500.0, 100.0))
    engine = OptionEngine(SOCCER_GRAPH)
    _run(engine, replace(_inputs(ball_field=ball), robots=(far,)))
    assert [a.params for a in engine.path if a.option == "walk_to_pose"][0].theta_rad == \
        pytest.approx(0.0)


def test_a_striker_in_front_of_the_ball_walks_around_it():
    _, path = _run(OptionEngine(SOCCER_GRAPH), _inputs(pose=Pose2D(1300.0, 0.0, math.pi),
                                                        ball_field=(1000.0, 0.0)))
    assert ("kick_ball", "around") in path

def test_a_lone_striker_without_ball_looks_then_turns():
    engine = OptionEngine(SOCCER_GRAPH)
    outputs, path = _run(engine, _inputs(now_ms=0))
    assert ("search_ball", "look") in path and outputs.motion.kind == "stand"
    assert outputs.soccer_symbol == SoccerSymbol.SEARCHING_BALL
    for now in range(30, 4100, 30):
        outputs, path = _run(engine, _inputs(now_ms=now))
    assert ("search_ball", "turn") in path and outputs.motion.speed_robot.theta_radps != 0.0

def test_the_striker_keeps_the_legal_distance_in_the_opponents_set_play():
    ball = (0.0, 1000.0)
    outputs, path = _run(OptionEngine(SOCCER_GRAPH),
                         _inputs(ball_field=ball, set_play="kick_in", kicking_team=2))
    assert ("striker", "wait_legal") in path
    params = [a.params for a in OptionEngine(SOCCER_GRAPH).execute(
        _inputs(ball_field=ball, set_play="kick_in", kicking_team=2), BehaviourOutputs(), 0)
        if a.option == "walk_to_pose"][0]
    assert math.hypot(params.x_mm - ball[0], params.y_mm - ball[1]) == \
        pytest.approx(OPPONENT_SET_PLAY_DISTANCE_MM)
    assert params.x_mm < ball[0]  # on the own goal's side

def test_the_goalie_stands_between_ball_and_goal_and_clears_a_close_ball():
    engine = OptionEngine(SOCCER_GRAPH)
    goal_x = -FIELD.half_length_mm
    outputs, path = _run(engine, _inputs(role="goalie", pose=Pose2D(goal_x + 300.0, 0.0, 0.0),
                                         ball_field=(0.0, 2000.0)))
    assert ("goalie", "guard") in path and outputs.soccer_symbol == SoccerSymbol.GUARDING_GOAL
    target = [a.params for a in engine.path if a.option == "walk_to_pose"][0]
    assert 0.0 < target.y_mm <= FIELD.goal_inner_width_mm / 2  # towards the ball's side
    assert target.theta_rad > 0.0  # facing the ball
    _, path = _run(engine, _inputs(now_ms=1030, role="goalie", pose=Pose2D(goal_x + 300.0, 0.0, 0.0),
                                   ball_field=(goal_x + 900.0, 200.0)))
    assert ("goalie", "clear") in path and ("kick_ball", "approach") in path

def test_supporters_and_defenders_go_to_their_formation_slot():
    engine = OptionEngine(SOCCER_GRAPH)
    outputs, path = _run(engine, _inputs(role="defender", target=(-2500.0, 500.0), ball_field=(0.0, 0.0)))
    assert ("play_role", "field_player") in path and outputs.soccer_symbol == SoccerSymbol.DEFENDING
    target = [a.params for a in engine.path if a.option == "walk_to_pose"][0]
    assert (target.x_mm, target.y_mm) == (-2500.0, 500.0) and target.avoid_ball

def test_the_head_looks_at_the_ball_then_for_the_team_ball_and_its_mirror():
    head = OptionEngine(HEAD_GRAPH)
    outputs, _ = _run(head, _inputs(ball_field=(0.0, 1000.0)))  # ball 45 deg to the left
    assert outputs.head_yaw_rad == pytest.approx(math.atan2(1000.0, 1000.0))
    team_ball = (-1000.0, -1000.0)  # straight to the right
    outputs, path = _run(head, _inputs(now_ms=1030, team_ball=team_ball))
    assert path == [("head_control", "team_ball")] and outputs.head_yaw_rad == pytest.approx(-math.pi / 2)
    for now in range(1060, 2100, 30):
        outputs, path = _run(head, _inputs(now_ms=now, team_ball=team_ball))
    assert path == [("head_control", "mirrored_team_ball")]
    assert outputs.head_yaw_rad == pytest.approx(math.atan2(1000.0, 2000.0))  # (1000, 1000) seen from (-1000, 0)
    for now in range(2100, 3200, 30):
        _, path = _run(head, _inputs(now_ms=now, team_ball=team_ball))
    assert path == [("head_control", "scan")]
    outputs, path = _run(OptionEngine(HEAD_GRAPH), _inputs())
    assert path == [("head_control", "scan")] and abs(outputs.head_yaw_rad) <= 1.0

def test_the_whole_graph_draws():
    dot = to_dot(SOCCER_GRAPH)
    for option in ("play_soccer", "play_role", "striker", "goalie", "kick_ball", "walk_to_pose"):
        assert option in dot


def test_the_drawn_graphs_in_the_docs_are_the_graphs_of_the_code(tmp_path):
    from pathlib import Path

    from robot_agent.behaviour.__main__ import main

    assert main([str(tmp_path)]) == 0
    docs = Path(__file__).resolve().parents[2] / "docs" / "behaviour"
    for name in ("option_graph.dot", "head_graph.dot"):
        assert (tmp_path / name).read_text() == (docs / name).read_text(), \
            f"docs/behaviour/{name} is stale: python -m robot_agent.behaviour docs/behaviour"
