"""Automatic referee (game_controller.referee) from the world's referee facts, one test per
rule of the SPL rules (goal, kick-in, goal/corner kick, pushing, leaving the field, positions,
motion in Set, fallen / inactive robots, game stuck, penalty area, free-kick distance)."""

from __future__ import annotations

import math

import pytest
from test_gc_support import Robot, ToyWorld, packet, write_profile

from game_controller.commands import GcSetPlay
from game_controller.rules import GameControllerRules
from game_controller.wire import Penalty, SetPlay
from match_runtime.config import MOTION_TICK_MS, MatchConfig
from match_runtime.messages import BallOut, PlaceBall, SetGameState, TeleportRobot

CONFIG = MatchConfig(duration_s=1000.0, ready_s=2.0, set_s=3.0, players=(3, 3))


def playing_world(tmp_path=None, stuck_s: float = 1000.0, **profile) -> ToyWorld:
    """Playing, no set play; robots of team 1 (attacking +x) and 2 in their own halves."""
    referee = {"game_stuck_s": stuck_s, **profile.pop("referee", {})}
    path = write_profile(tmp_path, referee=referee, **profile) if tmp_path is not None else None
    rules = GameControllerRules(CONFIG, profile=path) if path else GameControllerRules(CONFIG)
    world = ToyWorld(rules)
    world.robots = {(1, 1): Robot(-4000.0, 0.0), (1, 2): Robot(-1500.0, 800.0), (1, 3): Robot(-1000.0, -800.0),
                    (2, 1): Robot(4000.0, 0.0, math.pi), (2, 2): Robot(1500.0, 800.0, math.pi),
                    (2, 3): Robot(1000.0, -800.0, math.pi)}
    world.ball = (0.0, 2000.0)
    rules.apply(SetGameState("playing", kicking_team=1))
    world.step()
    return world


def walk(world: ToyWorld, key, dx_per_tick: float, dy_per_tick: float, ticks: int):
    answer = None
    for _ in range(ticks):
        robot = world.robots[key]
        robot.x += dx_per_tick
        robot.y += dy_per_tick
        answer = world.step()
        if world.rules.is_penalized(*key):
            break
    return answer


def last(world: ToyWorld, kind: str):
    return [d for d in world.rules.decisions if d.kind == kind][-1]


# --------------------------------------------------------------------------- goals
def test_goal_counted_once_and_kick_off_for_the_other_team(tmp_path):
    world = playing_world(tmp_path)
    world.ball = (4650.0, 100.0)
    answer = world.step(goal=1)
    assert answer.score == (1, 0) and answer.state == "ready"
    assert world.rules.kicking_team == 2 and world.ball == (0.0, 0.0)
    world.ball = (4650.0, 100.0)  # still in the goal (the world reports a goal once)
    world.step(50)
    assert world.rules.score == [1, 0]
    world.step_until(lambda a: a.state == "playing")
    assert packet(world.answers[-1]).kicking_team == 2
    decision = last(world, "goal")
    assert decision.facts["goal_side"] == 1 and "goal" in decision.reason


def test_own_goal_counts_for_the_other_team(tmp_path):
    world = playing_world(tmp_path)
    world.ball = (-4650.0, 0.0)
    world.touch = (1, 1)
    answer = world.step(goal=2)
    assert answer.score == (0, 1) and world.rules.kicking_team == 1


# --------------------------------------------------------------------------- ball out
def test_ball_over_touchline_is_a_kick_in_at_the_exit_point(tmp_path):
    world = playing_world(tmp_path)
    world.ball, world.touch = (1234.0, 3120.0), (2, 2)
    answer = world.step(ball_out=BallOut("touchline", (1234.0, 3040.0), 2))
    assert PlaceBall(1234.0, 3000.0) in answer.requests and world.ball == (1234.0, 3000.0)
    data = packet(answer)
    assert data.set_play is SetPlay.KICK_IN and data.kicking_team == 1 and data.secondary_time == 30
    decision = last(world, "set_play")
    assert decision.detail == "kick_in" and decision.team == 1 and decision.facts["exit"] == [1234.0, 3040.0]
    world.step(20)
    world.touch = (2, 3)  # the other team's touch does not end it
    world.step(5)
    assert world.rules.set_play == "kick_in"
    world.touch = (1, 2)
    world.step()
    assert world.rules.set_play == "none" and last(world, "set_play_finished").source == "referee"


@pytest.mark.parametrize("exit_mm,touch,kind,team,spot", [
    ((4500.0, 1500.0), 2, "corner_kick", 1, (4500.0, 3000.0)),  # team 2 defends +x
    ((4500.0, -1500.0), 1, "goal_kick", 2, (3900.0, -1100.0)),
    ((-4500.0, -2000.0), 1, "corner_kick", 2, (-4500.0, -3000.0)),
    ((-4500.0, 900.0), 2, "goal_kick", 1, (-3900.0, 1100.0)),
    ((4500.0, 2500.0), 0, "goal_kick", 2, (3900.0, 1100.0)),
])
def test_ball_over_goal_line(tmp_path, exit_mm, touch, kind, team, spot):
    world = playing_world(tmp_path)
    answer = world.step(ball_out=BallOut("goal_line", exit_mm, touch))
    assert world.rules.set_play == kind and world.rules.kicking_team == team
    assert PlaceBall(*spot) in answer.requests
    assert packet(answer).set_play is {"corner_kick": SetPlay.CORNER_KICK, "goal_kick": SetPlay.GOAL_KICK}[kind]


def test_robots_on_the_placement_spot_are_moved_away(tmp_path):
    world = playing_world(tmp_path)
    world.robots[(2, 2)] = Robot(1234.0, 2950.0)  # opponent of the kicking team, on the spot
    world.robots[(1, 2)] = Robot(1300.0, 2900.0)  # kicking team, on the spot
    world.step(ball_out=BallOut("touchline", (1234.0, 3040.0), 2))
    opponent, own = world.robots[(2, 2)], world.robots[(1, 2)]
    assert math.hypot(opponent.x - 1234.0, opponent.y - 3000.0) >= 750.0
    assert 300.0 <= math.hypot(own.x - 1234.0, own.y - 3000.0) < 750.0
    moves = [d for d in world.rules.decisions if d.kind == "placement" and d.detail == "robot"]
    assert {(d.team, d.player) for d in moves} == {(1, 2), (2, 2)}


# --------------------------------------------------------------------------- pushing
def push(world: ToyWorld, pusher, pushed, speed_per_tick: float, ticks: int):
    """``pusher`` walks into ``pushed`` (touching) at speed_per_tick mm per tick."""
    key = (tuple(sorted((pusher, pushed)))[0], tuple(sorted((pusher, pushed)))[1])
    world.contacts[key] = 0
    answer = None
    for _ in range(ticks):
        a, b = world.robots[pusher], world.robots[pushed]
        dx, dy = b.x - a.x, b.y - a.y
        norm = math.hypot(dx, dy)
        for robot in (a, b):
            robot.x += speed_per_tick * dx / norm
            robot.y += speed_per_tick * dy / norm
        answer = world.step()
        if world.rules.is_penalized(*pusher):
            break
    world.contacts.pop(key, None)
    return answer


def test_pushing_near_the_ball_is_a_pushing_free_kick(tmp_path):
    world = playing_world(tmp_path)
    world.robots[(2, 2)] = Robot(0.0, 0.0, math.pi)
    world.robots[(1, 2)] = Robot(-250.0, 0.0)
    world.ball = (200.0, 0.0)
    push(world, (1, 2), (2, 2), 1.0, 200)  # 100 mm/s for up to 2 s
    assert world.rules.penalty_of(1, 2) == "player_pushing"
    decision = last(world, "penalty")
    assert decision.facts["contact_ms"] >= 1000 and decision.facts["near_ball"]
    assert world.rules.set_play == "pushing_free_kick" and world.rules.kicking_team == 2
    assert packet(world.answers[-1]).set_play is SetPlay.PUSHING_FREE_KICK
    assert not any(isinstance(r, PlaceBall) for r in world.answers[-1].requests)  # the ball stays
    assert world.robots[(1, 2)].y < -3700.0  # the pusher is removed


def test_pushing_in_the_own_penalty_area_is_a_penalty_kick(tmp_path):
    world = playing_world(tmp_path)
    world.robots[(1, 3)] = Robot(-3500.0, 500.0, math.pi)  # in its own penalty area (-x)... attacked by
    world.robots[(2, 3)] = Robot(-3300.0, 500.0, math.pi)  # team 2, pushed by team 1's defender:
    world.robots[(1, 3)], world.robots[(2, 3)] = Robot(-3000.0, 500.0), Robot(-3700.0, 500.0, math.pi)
    world.ball = (-3600.0, 300.0)
    push(world, (1, 3), (2, 3), 3.0, 50)  # charging at 300 mm/s
    assert world.rules.penalty_of(1, 3) == "player_pushing"
    assert world.rules.set_play == "penalty_kick" and world.rules.kicking_team == 2
    assert world.rules.state_name == "ready"
    world.step_until(lambda a: a.state == "set")
    assert world.ball == (-3200.0, 0.0)  # the penalty mark of team 1's goal


def test_pushing_away_from_the_ball_is_only_a_penalty(tmp_path):
    world = playing_world(tmp_path)
    world.robots[(2, 2)] = Robot(1500.0, -2000.0, math.pi)
    world.robots[(1, 2)] = Robot(1250.0, -2000.0)
    world.ball = (-2000.0, 2000.0)
    push(world, (1, 2), (2, 2), 1.0, 200)
    assert world.rules.penalty_of(1, 2) == "player_pushing"
    assert world.rules.set_play == "none"
    assert wire_penalty(world, 1, 2) is Penalty.PLAYER_PUSHING


def wire_penalty(world: ToyWorld, team: int, player: int) -> Penalty:
    data = world.rules.control_data()
    block = next(t for t in data.teams if t.team_number == world.rules.config.team_numbers[team - 1])
    return block.players[player - 1].penalty


def test_charging_is_pushing_at_once(tmp_path):
    world = playing_world(tmp_path)
    world.robots[(2, 2)] = Robot(1500.0, -2000.0, math.pi)
    world.robots[(1, 2)] = Robot(1100.0, -2000.0)
    world.ball = (-2000.0, 2000.0)
    walk(world, (1, 2), 3.0, 0.0, 30)  # run-up at 300 mm/s
    world.contacts[((1, 2), (2, 2))] = 0
    world.step()
    assert world.rules.penalty_of(1, 2) == "player_pushing" and "charging" in last(world, "penalty").reason


def test_no_pushing_by_a_standing_robot_nor_between_teammates(tmp_path):
    world = playing_world(tmp_path)
    world.robots[(2, 2)] = Robot(1500.0, -2000.0, math.pi)
    world.robots[(1, 2)] = Robot(1250.0, -2000.0)
    world.contacts[((1, 2), (2, 2))] = 0
    world.step(300)  # 3 s of contact, nobody moving
    world.contacts = {((1, 2), (1, 3)): 0}
    world.robots[(1, 3)] = Robot(1000.0, -2000.0)
    push(world, (1, 3), (1, 2), 2.0, 150)
    assert not world.rules.is_penalized(1, 2) and not world.rules.is_penalized(2, 2)
    assert not world.rules.is_penalized(1, 3)


# --------------------------------------------------------------------------- leaving
def test_leaving_the_field_is_penalized_and_the_robot_returned(tmp_path):
    world = playing_world(tmp_path)
    walk(world, (1, 2), 0.0, 5.0, 1000)  # walks out over the touchline at y = 3000
    rules = world.rules
    assert rules.penalty_of(1, 2) == "leaving_the_field"
    decision = last(world, "penalty")
    assert decision.facts["beyond_mm"] > 0 and "beyond the field lines" in decision.reason
    assert abs(world.robots[(1, 2)].y) > 3700.0  # removed beyond the carpet
    start = decision.sim_time_ms
    answer = world.step_until(lambda a: not rules.is_penalized(1, 2))
    assert answer.tick * MOTION_TICK_MS - start == 45_000
    back = world.robots[(1, 2)]
    assert back.x == -3200.0 and abs(back.y) == 3000.0  # own half, at the penalty mark
    assert isinstance(answer.requests[-1], TeleportRobot)


def test_leaving_margin_of_the_cups(tmp_path):
    world = playing_world(tmp_path, referee={"leaving_field_margin_mm": 450.0})
    world.robots[(1, 2)] = Robot(-1500.0, 3300.0)  # outside the lines, on the border strip
    world.step(10)
    assert not world.rules.is_penalized(1, 2)
    world.robots[(1, 2)].y = 3550.0
    world.step()
    assert world.rules.penalty_of(1, 2) == "leaving_the_field"


# --------------------------------------------------------------------------- Set
def set_world(tmp_path, kicking_team: int = 1) -> ToyWorld:
    world = playing_world(tmp_path)
    world.rules.apply(SetGameState("ready", kicking_team=kicking_team))
    world.step()
    return world


def test_robot_walking_in_set_is_penalized_in_place(tmp_path):
    world = set_world(tmp_path)
    world.step_until(lambda a: a.state == "set")
    walk(world, (1, 2), 2.0, 0.0, 90)  # keeps walking 0.9 s into Set: within the grace time
    assert not world.rules.is_penalized(1, 2)
    walk(world, (1, 2), 2.0, 0.0, 80)
    assert world.rules.penalty_of(1, 2) == "illegal_motion_in_set"
    assert world.robots[(1, 2)].y == 800.0  # in place, not removed
    assert "moved" in last(world, "penalty").reason


def test_illegal_positions_at_the_start_of_set_for_a_kick_off(tmp_path):
    world = set_world(tmp_path)
    world.robots[(1, 2)] = Robot(300.0, 0.0)  # kick-off player in the centre circle: legal
    world.robots[(1, 3)] = Robot(-400.0, 200.0)  # second attacker in the circle
    world.robots[(2, 2)] = Robot(500.0, -400.0, math.pi)  # defender in the circle
    world.robots[(2, 3)] = Robot(-1500.0, -1500.0, math.pi)  # defender in the opponent half
    world.step_until(lambda a: a.state == "set")
    rules = world.rules
    assert not rules.is_penalized(1, 2)
    assert [rules.penalty_of(*k) for k in ((1, 3), (2, 2), (2, 3))] == ["illegal_position_in_set"] * 3
    assert rules.penalty_remaining_ms(2, 3) == 15_000 and rules.penalty_counter == [0, 0]
    reasons = {d.player + 10 * d.team: d.reason for d in rules.decisions if d.kind == "penalty"}
    assert "second robot" in reasons[13] and "centre circle" in reasons[22] and "own half" in reasons[23]


def test_defender_entering_the_centre_circle_before_the_ball_is_free(tmp_path):
    world = set_world(tmp_path)
    world.step_until(lambda a: a.state == "playing")
    assert world.rules.set_play == "kick_off"
    world.robots[(2, 2)] = Robot(600.0, 0.0, math.pi)
    world.step()
    assert world.rules.penalty_of(2, 2) == "illegal_position"


def test_penalty_kick_positions_at_set(tmp_path):
    world = playing_world(tmp_path)
    world.rules.apply(GcSetPlay("penalty_kick", 1))  # team 1 attacks +x: goal of team 2
    world.step()
    world.robots[(2, 1)] = Robot(4200.0, 300.0, math.pi)  # keeper in the goal area, off the line
    world.robots[(2, 2)] = Robot(3400.0, 1000.0, math.pi)  # defender in the penalty area
    world.robots[(1, 2)] = Robot(2900.0, 0.0)  # attacker in the area, closest to the mark
    world.robots[(1, 3)] = Robot(3300.0, 1500.0)  # second attacker in the area
    world.step_until(lambda a: a.state == "set")
    rules = world.rules
    assert (world.robots[(2, 1)].x, world.robots[(2, 1)].y) == (4500.0, 300.0)  # on its goal line
    assert not rules.is_penalized(2, 1) and not rules.is_penalized(1, 2)
    assert rules.penalty_of(2, 2) == "illegal_position_in_set"
    assert rules.penalty_of(1, 3) == "illegal_position_in_set"
    assert world.ball == (3200.0, 0.0)


# --------------------------------------------------------------------------- fallen, inactive
def test_fallen_robot_is_an_inactive_player_after_15_s(tmp_path):
    world = playing_world(tmp_path)
    world.robots[(2, 3)].fallen = True
    world.step(1000)
    world.robots[(2, 3)].fallen = False  # got up after 10 s: the count starts again
    world.step()
    world.robots[(2, 3)].fallen = True
    world.step(1500)  # 14.99 s since it fell again
    assert not world.rules.is_penalized(2, 3)
    world.step()
    assert world.rules.penalty_of(2, 3) == "inactive_player"
    assert "fallen" in last(world, "penalty").reason


def test_robot_missing_from_the_facts_is_inactive_after_10_s(tmp_path):
    world = playing_world(tmp_path)
    gone = world.robots.pop((1, 3))
    world.step(999)
    assert not world.rules.is_penalized(1, 3)
    world.step()
    assert world.rules.penalty_of(1, 3) == "inactive_player"
    assert world.robots[(1, 3)] != gone  # removed (the toy world applies the teleport)


# --------------------------------------------------------------------------- game stuck
def test_local_game_stuck_after_30_s_penalizes_the_nearest_robot(tmp_path):
    world = playing_world(tmp_path, stuck_s=30.0)
    world.ball = (-800.0, -600.0)  # next to 1.3 (the ball moved: progress at 10 ms)
    world.step(3000)
    assert not world.rules.is_penalized(1, 3)
    world.step()
    assert world.rules.penalty_of(1, 3) == "local_game_stuck"
    assert last(world, "penalty").facts["stuck_s"] == 30.0


def test_ball_progress_resets_the_game_stuck_time(tmp_path):
    world = playing_world(tmp_path, stuck_s=30.0)
    world.ball = (-800.0, -600.0)
    world.step(2000)
    world.ball = (-400.0, -600.0)  # moved 400 mm
    world.step(2500)
    assert not any(d.kind == "penalty" for d in world.rules.decisions)


def test_global_game_stuck_is_a_dropped_ball(tmp_path):
    world = playing_world(tmp_path, stuck_s=30.0)
    world.touch = (1, 2)  # the ball was played since the kick-off
    world.step()
    world.ball = (0.0, 2800.0)  # nobody within 1 m
    world.step_until(lambda a: a.state == "ready")
    rules = world.rules
    assert rules.kicking_team == 0 and packet(world.answers[-1]).kicking_team == 255
    assert any(d.kind == "global_game_stuck" for d in rules.decisions)
    assert world.ball == (0.0, 0.0)


# --------------------------------------------------------------------------- areas
def test_more_than_three_robots_in_a_penalty_area(tmp_path):
    config = MatchConfig(duration_s=1000.0, players=(5, 5))
    path = write_profile(tmp_path, referee={"game_stuck_s": 1000})
    rules = GameControllerRules(config, profile=path)
    world = ToyWorld(rules)
    world.add_default_robots()
    rules.apply(SetGameState("playing"))
    world.step()
    for player, y in ((1, 0.0), (2, 500.0), (3, -500.0)):
        world.robots[(1, player)] = Robot(-4000.0, y)
    world.step(100)
    world.robots[(1, 4)] = Robot(-3500.0, 1000.0)  # the fourth one enters
    world.step(500)
    assert not rules.is_penalized(1, 4)
    world.step()
    assert rules.penalty_of(1, 4) == "illegal_position"
    assert [rules.is_penalized(1, p) for p in (1, 2, 3)] == [False] * 3


def test_free_kick_opponents_must_clear_the_ball(tmp_path):
    world = playing_world(tmp_path)
    world.robots[(1, 3)] = Robot(1400.0, 2600.0)  # team 1 stays 500 mm from the spot
    world.step(ball_out=BallOut("touchline", (1234.0, 3040.0), 1))  # kick-in for team 2
    assert world.rules.kicking_team == 2 and not world.rules.is_penalized(1, 3)
    world.step(999)
    assert not world.rules.is_penalized(1, 3)
    world.step()
    assert world.rules.penalty_of(1, 3) == "illegal_position"
    assert "during a kick_in" in last(world, "penalty").reason


# --------------------------------------------------------------------------- decisions
def test_every_decision_has_a_reason_and_its_facts(tmp_path):
    world = playing_world(tmp_path)
    world.step(ball_out=BallOut("touchline", (100.0, -3040.0), 1))
    walk(world, (2, 3), 0.0, -5.0, 600)
    world.ball = (4650.0, 0.0)
    world.step(goal=1)
    kinds = {d.kind for d in world.rules.decisions}
    assert {"state", "set_play", "placement", "penalty", "goal"} <= kinds
    for decision in world.rules.decisions:
        assert decision.reason, decision
        assert decision.source in ("referee", "timer", "manual")
    for decision in world.rules.decisions:
        if decision.kind in ("penalty", "set_play") and decision.source == "referee":
            assert decision.facts, decision


def test_kicking_team_may_enter_the_centre_circle_before_the_ball_is_free(tmp_path):
    world = set_world(tmp_path)
    world.step_until(lambda a: a.state == "playing")
    world.robots[(1, 2)] = Robot(-300.0, 100.0)
    world.robots[(1, 3)] = Robot(-500.0, -300.0)
    world.step(5)
    assert not world.rules.is_penalized(1, 2) and not world.rules.is_penalized(1, 3)
    world.robots[(1, 3)] = Robot(800.0, -1500.0)  # into the opponent half: illegal
    world.step()
    assert world.rules.penalty_of(1, 3) == "illegal_position"


def test_free_kick_distance_is_judged_with_a_robot_width_of_tolerance(tmp_path):
    world = playing_world(tmp_path)
    world.robots[(1, 3)] = Robot(1234.0 + 650.0, 3000.0 - 100.0)  # 658 mm: not a clear violation
    world.step(ball_out=BallOut("touchline", (1234.0, 3040.0), 1))
    world.step(1500)
    assert not world.rules.is_penalized(1, 3)


def test_a_robot_moved_by_hand_in_set_has_moved(tmp_path):
    """A teleport by the test harness (not by the referee) counts as motion in Set."""
    world = set_world(tmp_path)
    world.step_until(lambda a: a.state == "set")
    world.step(110)
    world.robots[(2, 2)].x += 400.0
    world.step()
    assert world.rules.penalty_of(2, 2) == "illegal_motion_in_set"
