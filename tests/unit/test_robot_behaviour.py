"""BehaviourControl, Drake-style: fixed inputs, check the MotionRequest and the role."""

from __future__ import annotations

import math

import pytest

from match_runtime.config import MatchConfig
from match_runtime.field import FIELD, kickoff_pose
from match_runtime.messages import Pose2D
from robot_agent.framework import Inputs, ModuleContext
from robot_agent.geometry import compose, pose_to_local, to_local
from robot_agent.modules.cognition.behaviour_control import BehaviourControl
from robot_agent.representations import (
    BallModel,
    FrameInfo,
    GameState,
    MotionEngineState,
    MotionRequest,
    RobotPose,
    Teammate,
    TeammateData,
)

OPPONENT_GOAL = (FIELD.half_length_mm, 0.0)  # team 1 attacks +x


def _behaviour(player: int = 2, team: int = 1) -> BehaviourControl:
    return BehaviourControl.create(ModuleContext(team=team, player=player, config=MatchConfig()))


def _ball(pose: Pose2D, field_xy: tuple[float, float] | None, age_ms: int = 0) -> BallModel:
    if field_xy is None:
        return BallModel()
    return BallModel(position_robot_mm=to_local(pose, *field_xy), position_field_mm=field_xy,
                     age_ms=age_ms, seen_this_frame=age_ms == 0)


def _decide(behaviour: BehaviourControl, pose: Pose2D, ball_xy=None, state: str = "playing",
            teammates=(), time_ms: int = 10_000, penalty: int = 0, ball_age_ms: int = 0,
            kicking_team: int = 0, engine: MotionEngineState = MotionEngineState()):
    board = {GameState: GameState(state=state, penalty=penalty, kicking_team=kicking_team),
             RobotPose: RobotPose(pose_field=pose, quality=0.9),
             BallModel: _ball(pose, ball_xy, ball_age_ms),
             TeammateData: TeammateData(teammates=tuple(teammates)),
             FrameInfo: FrameInfo(time_ms=time_ms), MotionEngineState: engine}
    return behaviour.provide(Inputs(board, BehaviourControl.REQUIRES, "test"))


def _target_field(pose: Pose2D, request: MotionRequest) -> Pose2D:
    assert request.kind == "walk_to"
    return compose(pose, request.target_robot)


def _mate(player: int, pose_xy, ball_xy, time_ms: int = 10_000) -> Teammate:
    return Teammate(player=player, sent_ms=time_ms - 100, received_ms=time_ms - 50,
                    pose_field=Pose2D(*pose_xy, 0.0), pose_quality=0.9, ball_field_mm=ball_xy,
                    ball_velocity_field_mmps=(0.0, 0.0), ball_age_ms=100, fallen=False, role=2)


@pytest.mark.parametrize("state, penalty", [("initial", 0), ("set", 0), ("finished", 0),
                                            ("standby", 0), ("playing", 5), ("ready", 5)])
def test_stands_outside_play_and_when_penalized(state, penalty):
    request, status = _decide(_behaviour(), Pose2D(-1000.0, 0.0, 0.0), (0.0, 0.0), state=state,
                               penalty=penalty)
    assert request.kind == "stand"
    assert status.role is None


def test_ready_walks_to_the_kickoff_pose_then_stands():
    behaviour = _behaviour(player=4)
    target = kickoff_pose(1, 4, kicking_team=1)
    start = Pose2D(-3000.0, -3000.0, math.pi / 2)
    request, _ = _decide(behaviour, start, state="ready", kicking_team=1)
    walk = _target_field(start, request)
    assert (walk.x_mm, walk.y_mm) == pytest.approx((target.x_mm, target.y_mm))
    request, _ = _decide(behaviour, target, state="ready", kicking_team=1)
    assert request.kind == "stand"


def _walk_ends_at(pose: Pose2D, target: Pose2D) -> MotionEngineState:
    """The engine's state when the walk will have brought the robot to ``target``."""
    return MotionEngineState(after_preview_robot=pose_to_local(pose, target))


def test_stands_when_the_walk_will_end_at_the_target_not_when_passing_it():
    behaviour = _behaviour(player=4)
    target = kickoff_pose(1, 4, kicking_team=1)
    short = Pose2D(target.x_mm - 400.0, target.y_mm, target.theta_rad)  # 1 s of walk left
    request, _ = _decide(behaviour, short, state="ready", kicking_team=1,
                         engine=_walk_ends_at(short, target))
    assert request.kind == "stand"
    passing = MotionEngineState(after_preview_robot=Pose2D(400.0, 0.0, 0.0))  # walks on
    request, _ = _decide(behaviour, target, state="ready", kicking_team=1, engine=passing)
    assert request.kind == "walk_to"


def test_keeper_guards_the_goal_facing_the_ball():
    pose = Pose2D(-4150.0, 400.0, 0.0)  # close to its spot: turns to its final heading
    request, status = _decide(_behaviour(player=1), pose, (-2000.0, 1200.0))
    target = _target_field(pose, request)
    assert target.x_mm == pytest.approx(-FIELD.half_length_mm + 300.0)
    assert 0.0 < target.y_mm <= FIELD.goal_inner_width_mm / 2
    assert target.theta_rad == pytest.approx(math.atan2(1200.0 - target.y_mm, -2000.0 - target.x_mm))
    assert status.role == "keeper"


def _kick_pose(ball, foot: float = 1.0) -> Pose2D:
    """The pose with the ball 155 mm ahead and 60 mm to the ``foot`` side, facing the goal."""
    heading = math.atan2(OPPONENT_GOAL[1] - ball[1], OPPONENT_GOAL[0] - ball[0])
    c, s = math.cos(heading), math.sin(heading)
    return Pose2D(ball[0] - 155.0 * c + foot * 60.0 * s, ball[1] - 155.0 * s - foot * 60.0 * c,
                  heading)


def test_striker_approaches_the_kick_pose_behind_the_ball():
    pose = Pose2D(-2000.0, -1500.0, 0.0)
    ball = (0.0, 0.0)
    request, status = _decide(_behaviour(), pose, ball)
    target = _target_field(pose, request)
    # behind the ball on the goal line, the ball before the left foot (robot right of it)
    assert (target.x_mm, target.y_mm) == pytest.approx((-155.0, -60.0))
    assert status.role == "striker"
    assert request.head_yaw_rad == pytest.approx(math.atan2(1500.0, 2000.0))  # looks at the ball


def test_striker_kicks_towards_the_goal_when_the_walk_ends_at_the_kick_pose():
    ball = (1000.0, 500.0)
    kick_pose = _kick_pose(ball)
    heading = kick_pose.theta_rad
    behaviour = _behaviour()
    request, _ = _decide(behaviour, kick_pose, ball)
    assert request.kind == "kick" and behaviour.decision == "kick"
    assert request.kick.direction_robot_rad == pytest.approx(0.0, abs=1e-9)
    assert request.kick.speed_mmps > 1000.0
    # 300 mm short, still walking: kicks if the walk will end at the kick pose ...
    short = Pose2D(kick_pose.x_mm - 300.0 * math.cos(heading),
                   kick_pose.y_mm - 300.0 * math.sin(heading), heading)
    request, _ = _decide(_behaviour(), short, ball, engine=_walk_ends_at(short, kick_pose))
    assert request.kind == "kick"
    # ... and keeps walking to it when it will stop short of it
    request, _ = _decide(_behaviour(), short, ball, engine=_walk_ends_at(short, short))
    target = _target_field(short, request)
    assert (target.x_mm, target.y_mm) == pytest.approx((kick_pose.x_mm, kick_pose.y_mm))


def test_after_the_engine_kicked_the_request_leaves_the_kick_once_to_re_arm_it():
    ball = (1000.0, 500.0)
    kick_pose = _kick_pose(ball)
    behaviour = _behaviour()
    assert _decide(behaviour, kick_pose, ball)[0].kind == "kick"
    kicking = MotionEngineState(motion="kick")
    assert _decide(behaviour, kick_pose, ball, engine=kicking)[0].kind == "kick"
    rolling = (ball[0] + 400.0, ball[1])  # struck: the request stays until the kick ends
    assert _decide(behaviour, kick_pose, rolling, engine=kicking)[0].kind == "kick"
    request, _ = _decide(behaviour, kick_pose, ball)  # walking again, the ball still there
    assert request.kind == "walk_to" and behaviour.decision == "kicked"
    assert _decide(behaviour, kick_pose, ball)[0].kind == "kick"  # the next kick


def test_striker_in_front_of_the_ball_walks_around_it():
    pose = Pose2D(300.0, 0.0, math.pi)  # between the ball and the opponent goal
    request, _ = _decide(_behaviour(), pose, (0.0, 0.0))
    target = _target_field(pose, request)
    assert abs(target.y_mm) == pytest.approx(350.0)  # beside the ball ...
    assert target.x_mm < 0.0  # ... and behind it


def test_the_teammate_closer_to_the_ball_strikes_and_hysteresis_keeps_the_striker():
    pose = Pose2D(-2000.0, 0.0, 0.0)
    ball = (0.0, 0.0)
    close_mate = _mate(3, (-500.0, 0.0), ball)
    request, status = _decide(_behaviour(), pose, ball, teammates=[close_mate])
    assert status.role == "supporter"
    target = _target_field(pose, request)
    assert target.x_mm == pytest.approx(-1500.0)  # behind the ball, towards the own goal

    behaviour = _behaviour()
    _decide(behaviour, pose, ball)  # striker alone first
    slightly_closer = _mate(3, (-1800.0, 0.0), ball)  # 200 mm closer: within the hysteresis
    assert _decide(behaviour, pose, ball, teammates=[slightly_closer])[1].role == "striker"
    keeper_close = _mate(1, (-100.0, 0.0), ball)  # the keeper never takes the striker's job
    assert _decide(_behaviour(), pose, ball, teammates=[keeper_close])[1].role == "striker"


def test_teammates_ball_is_used_when_the_own_is_lost():
    pose = Pose2D(-2000.0, 0.0, 0.0)
    mate = _mate(3, (3500.0, 3000.0), (1000.0, 0.0))  # further from the ball than this robot
    request, status = _decide(_behaviour(), pose, None, teammates=[mate])
    assert status.role == "striker"
    target = _target_field(pose, request)
    assert (target.x_mm, target.y_mm) == pytest.approx((845.0, -60.0))  # kick pose
    assert request.head_yaw_rad == pytest.approx(0.0)  # looks towards the team ball


def test_the_team_ball_not_found_where_the_head_looks_is_looked_for_mirrored_then_scanned():
    """The own pose may be wrong (mirrored): after 1 s at the team ball the head looks 1 s at
    where the ball would be seen from the mirrored pose, then scans a period, then again."""
    behaviour = _behaviour()
    pose = Pose2D(-2000.0, 0.0, 0.0)
    yaws = {}
    for time_ms in range(10_000, 17_500, 250):
        mate = _mate(3, (3500.0, 3000.0), (1000.0, 3000.0), time_ms=time_ms)
        yaws[time_ms] = _decide(behaviour, pose, None, teammates=[mate], time_ms=time_ms)[0].head_yaw_rad
    at_ball = math.atan2(3000.0, 3000.0)
    at_mirror = math.atan2(-3000.0, 1000.0)  # (-1000, -3000) seen from (-2000, 0)
    assert [yaws[t] for t in (10_000, 10_500, 10_750)] == pytest.approx([at_ball] * 3)
    assert [yaws[t] for t in (11_000, 11_500, 11_750)] == pytest.approx([at_mirror] * 3)
    scan = [yaws[t] for t in range(12_000, 16_000, 250)]
    assert max(scan) == pytest.approx(1.0) and min(scan) == pytest.approx(-1.0)
    assert yaws[16_000] == pytest.approx(at_ball)  # and looks again


def test_without_any_ball_the_striker_scans_then_turns():
    behaviour = _behaviour()
    pose = Pose2D(-2000.0, 0.0, 0.0)
    yaws = []
    for time_ms in range(0, 4000, 500):
        request, status = _decide(behaviour, pose, None, time_ms=time_ms)
        yaws.append(request.head_yaw_rad)
        assert request.kind == "stand"  # looks around first
    assert max(yaws) == pytest.approx(1.0) and min(yaws) == pytest.approx(-1.0)
    request, _ = _decide(behaviour, pose, None, time_ms=4000)
    assert request.kind == "walk_speed" and request.speed_robot.theta_radps > 0.0


def test_old_own_ball_counts_as_lost_and_the_search_turns_towards_it():
    behaviour = _behaviour()
    pose = Pose2D(-2000.0, 0.0, 0.0)
    request, status = _decide(behaviour, pose, (-1500.0, -1000.0), ball_age_ms=5000, time_ms=0)
    assert request.kind == "stand" and behaviour.decision == "search_look"
    request, _ = _decide(behaviour, pose, (-1500.0, -1000.0), ball_age_ms=9000, time_ms=4000)
    assert request.kind == "walk_speed" and request.speed_robot.theta_radps < 0.0  # to the right


def test_team_two_attacks_minus_x():
    pose = Pose2D(2000.0, 0.0, math.pi)
    request, _ = _decide(_behaviour(team=2), pose, (0.0, 0.0))
    target = _target_field(pose, request)
    assert (target.x_mm, target.y_mm) == pytest.approx((155.0, 60.0))  # left foot, facing -x
