"""TacticSymbolsProvider: shot opening between the posts less the robots' shadows, open
pass targets, ball in the own half and penalty area, nearest to the ball, the goal at +-pi."""

from __future__ import annotations

import math

import pytest

from match_runtime.config import MatchConfig
from match_runtime.field import FIELD
from match_runtime.messages import Pose2D
from robot_agent.framework import Inputs, ModuleContext
from robot_agent.modules.cognition.tactic_symbols_provider import TacticSymbolsProvider
from robot_agent.representations import (
    BallModel,
    FrameInfo,
    GameState,
    RoleAssignment,
    RobotPose,
    TacticSymbols,
    TeamBallModel,
    Teammate,
    TeammateData,
    TeamRobotMap,
    TrackedRobot,
)

NOW = 50_000
HALF = FIELD.half_length_mm
INNER = FIELD.goal_inner_width_mm / 2.0 - FIELD.ball_radius_mm  # the free half mouth


def robot(x: float, y: float, team: int = 2, std_mm: float = 0.0, player: int = 0,
          fallen: bool = False) -> TrackedRobot:
    return TrackedRobot(position_field_mm=(x, y), velocity_field_mmps=(0.0, 0.0),
                        covariance_field_mm2=(std_mm ** 2, 0.0, std_mm ** 2), team=team,
                        fallen=fallen, age_ms=0, teammate_player=player)


def mate(player: int, x: float, y: float, sent_ms: int = NOW, fallen: bool = False) -> Teammate:
    return Teammate(player=player, sent_ms=sent_ms, received_ms=sent_ms,
                    pose_field=Pose2D(x, y, 0.0), pose_quality=1.0, ball_field_mm=None,
                    ball_velocity_field_mmps=(0.0, 0.0), ball_age_ms=-1, fallen=fallen, role=0)


def symbols(ball=(2000.0, 0.0), robots=(), mates=(), team: int = 1, player: int = 2,
            pose: Pose2D = Pose2D(0.0, 0.0, 0.0), times=(), first_half: bool = True
            ) -> TacticSymbols:
    module = TacticSymbolsProvider.create(ModuleContext(team=team, player=player,
                                                        config=MatchConfig()))
    board = {RobotPose: RobotPose(pose_field=pose, quality=1.0),
             TeamBallModel: TeamBallModel() if ball is None else
             TeamBallModel(position_field_mm=ball, age_ms=0),
             BallModel: BallModel(), TeamRobotMap: TeamRobotMap(robots=tuple(robots)),
             TeammateData: TeammateData(teammates=tuple(mates)),
             RoleAssignment: RoleAssignment(times_ms=tuple(times)),
             FrameInfo: FrameInfo(tick=NOW // 10, time_ms=NOW),
             GameState: GameState(state="playing", first_half=first_half)}
    return module.provide(Inputs(board, TacticSymbolsProvider.REQUIRES, "test"))


def mouth_angle(ball) -> float:
    a = math.atan2(INNER - ball[1], HALF - ball[0])
    b = math.atan2(-INNER - ball[1], HALF - ball[0])
    return a - b


def test_a_free_shot_sees_the_whole_mouth_and_aims_at_the_centre():
    result = symbols(ball=(2000.0, 0.0))
    assert result.shot_on_goal_possible
    assert result.shot_opening_rad == pytest.approx(mouth_angle((2000.0, 0.0)))
    assert result.shot_target_field_mm == pytest.approx((HALF, 0.0), abs=1e-6)
    assert result.ball_distance_mm == pytest.approx(2000.0)


def test_a_goalie_in_the_middle_leaves_the_wider_side_as_target():
    result = symbols(ball=(2000.0, 0.0), robots=[robot(HALF - 200.0, 150.0)])
    assert result.shot_on_goal_possible
    assert result.shot_opening_rad < mouth_angle((2000.0, 0.0)) / 2.0
    assert result.shot_target_field_mm[0] == pytest.approx(HALF)
    assert -INNER < result.shot_target_field_mm[1] < 0.0  # the wider, right side


def test_a_robot_in_front_of_the_ball_blocks_the_shot_and_uncertainty_widens_it():
    blocked = symbols(ball=(2000.0, 0.0), robots=[robot(2500.0, 0.0)])
    assert not blocked.shot_on_goal_possible and blocked.shot_opening_rad == 0.0
    # Farther away a robot leaves a gap; once its position is uncertain it no longer does.
    near_post = [robot(3800.0, 350.0), robot(3800.0, -350.0)]
    assert symbols(ball=(2000.0, 0.0), robots=near_post).shot_on_goal_possible
    unsure = [robot(3800.0, 350.0, std_mm=200.0), robot(3800.0, -350.0, std_mm=200.0)]
    assert not symbols(ball=(2000.0, 0.0), robots=unsure).shot_on_goal_possible


def test_the_goal_at_plus_minus_pi_team_2_and_the_second_half():
    """Team 2 attacks -x: from the ball the posts are at about +pi and -pi."""
    ball = (-2000.0, 0.0)
    result = symbols(ball=ball, team=2)
    assert result.shot_on_goal_possible
    assert result.shot_opening_rad == pytest.approx(mouth_angle((2000.0, 0.0)))
    assert result.shot_target_field_mm == pytest.approx((-HALF, 0.0), abs=1e-6)
    blocked = symbols(ball=ball, team=2, robots=[robot(-2400.0, 0.0, team=1)])
    assert not blocked.shot_on_goal_possible
    # Team 1 in the second half attacks -x too.
    assert symbols(ball=ball, team=1, first_half=False).shot_target_field_mm[0] == -HALF
    assert symbols(ball=(2000.0, 0.0), team=1, first_half=False).ball_in_own_half


def test_ball_in_own_half_and_own_penalty_area():
    own_box = (-HALF + 500.0, 300.0)
    result = symbols(ball=own_box)
    assert result.ball_in_own_half and result.ball_in_own_penalty_area
    middle = symbols(ball=(-1500.0, 0.0))
    assert middle.ball_in_own_half and not middle.ball_in_own_penalty_area
    opponent_box = symbols(ball=(HALF - 500.0, 0.0))
    assert not opponent_box.ball_in_own_half and not opponent_box.ball_in_own_penalty_area
    team2 = symbols(ball=(HALF - 500.0, 0.0), team=2)
    assert team2.ball_in_own_half and team2.ball_in_own_penalty_area


def test_an_open_teammate_ahead_is_the_pass_target():
    mates = [mate(3, 2500.0, 1500.0), mate(4, -1000.0, 0.0)]  # 4 is behind the ball
    result = symbols(ball=(0.0, 0.0), mates=mates, robots=[robot(2500.0, 1500.0, team=1, player=3)])
    assert result.pass_to == 3 and result.pass_target_field_mm == (2500.0, 1500.0)


def test_a_marked_or_blocked_or_fallen_teammate_is_no_pass_target():
    ahead = [mate(3, 2500.0, 1500.0)]
    marked = symbols(ball=(0.0, 0.0), mates=ahead, robots=[robot(2900.0, 1500.0)])
    assert marked.pass_to == 0
    corridor = symbols(ball=(0.0, 0.0), mates=ahead, robots=[robot(1250.0, 750.0, team=1)])
    assert corridor.pass_to == 0
    assert symbols(ball=(0.0, 0.0), mates=[mate(3, 2500.0, 1500.0, fallen=True)]).pass_to == 0
    stale = symbols(ball=(0.0, 0.0), mates=[mate(3, 2500.0, 1500.0, sent_ms=NOW - 5000)])
    assert stale.pass_to == 0
    # The most advanced of two open ones.
    two = symbols(ball=(0.0, 0.0), mates=[mate(3, 2500.0, 1500.0), mate(4, 3500.0, -1000.0)])
    assert two.pass_to == 4


def test_opponents_near_the_ball_and_nearest_to_ball():
    robots = [robot(300.0, 0.0), robot(0.0, -800.0, team=0), robot(500.0, 500.0, team=1),
              robot(2500.0, 0.0), robot(200.0, 200.0, team=0, player=3)]
    result = symbols(ball=(0.0, 0.0), robots=robots, times=[(2, 3000), (3, 4000)])
    assert result.opponents_near_ball == 2  # the jersey-less teammate report is not one
    assert result.nearest_to_ball
    assert not symbols(times=[(2, 3000), (3, 2000)]).nearest_to_ball
    assert symbols(times=[(2, 3000), (3, 3000)]).nearest_to_ball  # tie: lower number


def test_no_ball_no_ball_symbols():
    result = symbols(ball=None, times=[(2, 1000)])
    assert not result.ball_known and not result.shot_on_goal_possible
    assert result.ball_distance_mm == -1.0 and result.pass_to == 0 and result.nearest_to_ball
