"""TeamRobotMapProvider: the own map, the teammates' poses and their observations merged
within the gate (weighted by uncertainty and age), jerseys never overruled, one source
never merged with itself, and this robot itself left out."""

from __future__ import annotations

import math

import pytest

from match_runtime.config import MatchConfig
from match_runtime.messages import Pose2D
from robot_agent.framework import Inputs, ModuleContext
from robot_agent.modules.cognition.team_robot_map_provider import TeamRobotMapProvider
from robot_agent.representations import (
    FrameInfo,
    ObservedRobot,
    RobotMap,
    RobotPose,
    TeammateData,
    Teammate,
    TeamRobotMap,
    TrackedRobot,
)

CONTEXT = ModuleContext(team=1, player=2, config=MatchConfig())
NOW = 10_000
ME = Pose2D(-2000.0, 0.0, 0.0)


def track(x: float, y: float, team: int = 0, std_mm: float = 50.0, age_ms: int = 0,
          velocity=(0.0, 0.0), fallen: bool = False) -> TrackedRobot:
    return TrackedRobot(position_field_mm=(x, y), velocity_field_mmps=velocity,
                        covariance_field_mm2=(std_mm ** 2, 0.0, std_mm ** 2), team=team,
                        fallen=fallen, age_ms=age_ms)


def seen(x: float, y: float, team: int = 0, std_mm: float = 100.0, age_ms: int = 0,
         fallen: bool = False) -> ObservedRobot:
    return ObservedRobot(position_field_mm=(x, y), std_mm=std_mm, age_ms=age_ms, team=team,
                         fallen=fallen)


def mate(player: int, x: float, y: float, observations=(), sent_ms: int = NOW,
         quality: float = 1.0, fallen: bool = False) -> Teammate:
    return Teammate(player=player, sent_ms=sent_ms, received_ms=NOW, pose_field=Pose2D(x, y, 0.0),
                    pose_quality=quality, ball_field_mm=None, ball_velocity_field_mmps=(0.0, 0.0),
                    ball_age_ms=-1, fallen=fallen, role=0, observations=tuple(observations))


def team_map(own=(), mates=(), **overrides) -> TeamRobotMap:
    module = TeamRobotMapProvider.create(CONTEXT, overrides)
    board = {RobotMap: RobotMap(robots=tuple(own)),
             TeammateData: TeammateData(teammates=tuple(mates)),
             RobotPose: RobotPose(pose_field=ME, quality=1.0),
             FrameInfo: FrameInfo(tick=NOW // 10, time_ms=NOW)}
    return module.provide(Inputs(board, TeamRobotMapProvider.REQUIRES, "test"))


def positions(robots) -> list[tuple[float, float]]:
    return sorted((round(r.position_field_mm[0], 6), round(r.position_field_mm[1], 6))
                  for r in robots)


def test_the_own_map_alone_passes_through():
    own = [track(1000.0, 500.0, team=2, velocity=(100.0, 0.0), age_ms=100)]
    (robot,) = team_map(own=own).robots
    assert robot.position_field_mm == pytest.approx((1000.0, 500.0))
    assert robot.velocity_field_mmps == (100.0, 0.0)
    assert robot.team == 2 and robot.age_ms == 100 and robot.teammate_player == 0
    # 50 mm, the 20 mm floor and 100 ms at 300 mm/s: 50^2 + 20^2 + 30^2.
    assert robot.covariance_field_mm2 == pytest.approx((3800.0, 0.0, 3800.0))


def test_teammates_poses_are_own_team_robots_aged_by_their_sending_time():
    robots = team_map(mates=[mate(3, 0.0, 1000.0, sent_ms=NOW - 500, quality=0.5),
                             mate(4, 500.0, -1000.0, fallen=True)]).robots
    assert [(r.teammate_player, r.team, r.age_ms, r.fallen) for r in robots] == [
        (4, 1, 0, True), (3, 1, 500, False)]  # surest first
    # Quality 0.5: std halfway between 100 and 1500 mm, plus the floor and 0.5 s of growth.
    assert robots[1].covariance_field_mm2[0] == pytest.approx(800.0 ** 2 + 20.0 ** 2 + 150.0 ** 2)


def test_entries_of_one_robot_merge_weighted_by_uncertainty_and_age():
    own = [track(1000.0, 0.0, team=0, std_mm=100.0, velocity=(50.0, 0.0))]
    mates = [mate(3, 0.0, 1000.0, [seen(1100.0, 0.0, team=2, std_mm=100.0)]),
             mate(4, 0.0, -1000.0, [seen(1300.0, 0.0, team=2, std_mm=100.0, age_ms=3000)])]
    robots = team_map(own, mates).robots
    merged = [r for r in robots if r.teammate_player == 0]
    assert len(robots) == 3 and len(merged) == 1
    (robot,) = merged
    assert robot.team == 2 and robot.age_ms == 0 and robot.velocity_field_mmps == (50.0, 0.0)
    # Information weights: own 1/(100^2 + 20^2 + 0), mate 3's 1/(100^2 + 100^2 + 20^2),
    # mate 4's (3 s old) 1/(100^2 + 100^2 + 20^2 + 900^2).
    w = [1.0 / 10400.0, 1.0 / 20400.0, 1.0 / 830400.0]
    x = (w[0] * 1000.0 + w[1] * 1100.0 + w[2] * 1300.0) / sum(w)
    assert robot.position_field_mm == pytest.approx((x, 0.0))
    assert robot.covariance_field_mm2 == pytest.approx((1.0 / sum(w), 0.0, 1.0 / sum(w)))


def test_a_teammates_self_report_absorbs_the_own_track_of_it():
    robots = team_map(own=[track(1020.0, 10.0, team=1)], mates=[mate(3, 1000.0, 0.0)]).robots
    (robot,) = robots
    assert robot.teammate_player == 3 and robot.team == 1


def test_jerseys_that_disagree_are_never_merged():
    robots = team_map(own=[track(1000.0, 0.0, team=1)],
                      mates=[mate(3, 0.0, 1000.0, [seen(1050.0, 0.0, team=2)])]).robots
    assert sorted(r.team for r in robots if r.teammate_player == 0) == [1, 2]


def test_one_source_and_two_teammates_are_never_merged():
    robots = team_map(own=[track(1000.0, 0.0), track(1100.0, 0.0)],
                      mates=[mate(3, -500.0, 0.0), mate(4, -450.0, 0.0)]).robots
    assert len(robots) == 4


def test_entries_beyond_the_gate_stay_apart_and_old_ones_are_left_out():
    robots = team_map(own=[track(1000.0, 0.0)],
                      mates=[mate(3, 0.0, 1000.0, [seen(1600.0, 0.0), seen(-1000.0, 2000.0,
                                                                           age_ms=6500)]),
                             mate(4, 0.0, -1000.0, sent_ms=NOW - 7000)]).robots
    assert positions(robots) == [(0.0, 1000.0), (1000.0, 0.0), (1600.0, 0.0)]
    robots = team_map(mates=[mate(3, 0.0, 1000.0, [seen(-1000.0, 2000.0, age_ms=6500)])],
                      max_age_ms=7000).robots
    assert len(robots) == 2


def test_this_robot_itself_is_left_out():
    me_x, me_y = ME.x_mm, ME.y_mm
    mates = [mate(3, 0.0, 1000.0, [seen(me_x + 100.0, me_y - 50.0, team=1),
                                   seen(me_x - 200.0, me_y + 100.0, team=0),
                                   seen(me_x + 150.0, me_y, team=2)]),  # an opponent beside me
             mate(4, 0.0, -1000.0, [seen(me_x + 600.0, me_y, team=1)])]  # a mate 600 mm away
    robots = team_map(mates=mates).robots
    others = [r for r in robots if r.teammate_player == 0]
    assert sorted(r.team for r in others) == [1, 2]
    assert positions(others) == [(me_x + 150.0, me_y), (me_x + 600.0, me_y)]
    assert all(math.dist(r.position_field_mm, (me_x, me_y)) > 100.0 for r in robots)


def test_an_old_observation_of_this_robot_is_left_out_farther_away():
    """The robot walked since the teammate saw it: the gate grows with the age."""
    me_x, me_y = ME.x_mm, ME.y_mm
    mates = [mate(3, 0.0, 1000.0, [seen(me_x + 700.0, me_y, team=1, age_ms=2000),  # me, 2 s ago
                                   seen(me_x + 700.0, me_y + 300.0, team=1, age_ms=0)]),  # a mate
             mate(4, 0.0, -1000.0, [seen(me_x, me_y - 1200.0, team=1, age_ms=5000)])]  # beyond the cap
    others = [r for r in team_map(mates=mates).robots if r.teammate_player == 0]
    assert positions(others) == [(me_x, me_y - 1200.0), (me_x + 700.0, me_y + 300.0)]

