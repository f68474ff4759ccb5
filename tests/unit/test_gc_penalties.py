"""Penalties: GameController3 ids and durations, increments, timers, expiry, unpenalize,
removal and return placement (SPL rules "Forbidden Actions and Penalties")."""

from __future__ import annotations

import math

import pytest
from test_gc_support import ToyWorld, gc_input, packet, run_until, tick_of, write_profile

from game_controller.commands import GcPenalize, GcUnpenalize
from game_controller.rules import GameControllerRules
from game_controller.wire import Penalty
from match_runtime.config import MOTION_TICK_MS, MatchConfig
from match_runtime.field import FIELD
from match_runtime.messages import SetGameState, TeleportRobot

CONFIG = MatchConfig(duration_s=3000.0, players=(5, 5), team_numbers=(17, 42), ready_s=5.0, set_s=2.0)


def cup(profile: str = "champions_cup") -> GameControllerRules:
    return GameControllerRules(CONFIG, profile=profile)


def wire_penalty(rules: GameControllerRules, team: int, player: int):
    data = rules.control_data()
    block = next(t for t in data.teams if t.team_number == rules.config.team_numbers[team - 1])
    return block.players[player - 1]


PLAYING_PENALTIES = [
    ("illegal_ball_contact", Penalty.ILLEGAL_BALL_CONTACT, 45),
    ("player_pushing", Penalty.PLAYER_PUSHING, 45),
    ("inactive_player", Penalty.INACTIVE_PLAYER, 45),
    ("illegal_position", Penalty.ILLEGAL_POSITION, 45),
    ("leaving_the_field", Penalty.LEAVING_THE_FIELD, 45),
    ("request_for_pickup", Penalty.REQUEST_FOR_PICKUP, 45),
    ("local_game_stuck", Penalty.LOCAL_GAME_STUCK, 45),
    ("player_stance", Penalty.PLAYER_STANCE, 45),
]


@pytest.mark.parametrize("profile", ["champions_cup", "challenge_shield"])
@pytest.mark.parametrize("name,penalty_id,seconds", PLAYING_PENALTIES)
def test_penalty_ids_and_durations_in_playing(profile, name, penalty_id, seconds):
    rules = cup(profile)
    rules.apply(SetGameState("playing"))
    rules.apply(GcPenalize(2, 3, name))
    robot = wire_penalty(rules, 2, 3)
    assert robot.penalty is penalty_id and robot.secs_till_unpenalised == seconds
    assert rules.decisions[-2].kind == "penalty" and rules.decisions[-2].facts["penalty_id"] == int(penalty_id)


@pytest.mark.parametrize("profile,seconds", [("champions_cup", 45), ("challenge_shield", 35)])
def test_motion_in_standby_duration(profile, seconds):
    rules = cup(profile)
    rules.apply(SetGameState("standby"))
    rules.apply(GcPenalize(1, 2, "illegal_motion_in_standby"))
    robot = wire_penalty(rules, 1, 2)
    assert robot.penalty is Penalty.ILLEGAL_MOTION_IN_STANDBY and robot.secs_till_unpenalised == seconds


def test_motion_in_set_and_illegal_position_in_set_are_15_s_and_not_incremental():
    rules = cup()
    rules.apply(SetGameState("set"))
    rules.apply(GcPenalize(1, 2, "illegal_motion_in_set"))
    rules.apply(GcPenalize(1, 3, "illegal_position"))  # becomes illegal position in set
    assert wire_penalty(rules, 1, 2).penalty is Penalty.ILLEGAL_MOTION_IN_SET
    assert wire_penalty(rules, 1, 3).penalty is Penalty.ILLEGAL_POSITION_IN_SET
    assert wire_penalty(rules, 1, 2).secs_till_unpenalised == 15
    assert wire_penalty(rules, 1, 3).secs_till_unpenalised == 15
    assert rules.penalty_counter == [0, 0]


def test_incremental_penalties_add_10_s_per_earlier_team_penalty():
    rules = cup()
    rules.apply(SetGameState("playing"))
    rules.apply(GcPenalize(1, 1, "player_pushing"))
    rules.apply(GcPenalize(1, 2, "leaving_the_field"))
    rules.apply(GcPenalize(1, 3, "inactive_player"))  # not incremental, does not count
    rules.apply(GcPenalize(1, 4, "illegal_position"))
    rules.apply(GcPenalize(2, 1, "player_pushing"))  # the other team counts on its own
    assert [wire_penalty(rules, 1, n).secs_till_unpenalised for n in (1, 2, 3, 4)] == [45, 55, 45, 65]
    assert wire_penalty(rules, 2, 1).secs_till_unpenalised == 45
    assert rules.penalty_counter == [3, 1]
    assert rules.decisions[-2].facts["team_penalty_count"] == 1


def test_penalty_time_runs_in_ready_and_playing_but_not_in_set():
    rules = cup()
    rules.apply(SetGameState("playing"))
    rules.step(gc_input(0))
    rules.apply(GcPenalize(1, 2, "player_pushing"))
    run_until(rules, 1, 1 + tick_of(10_000))
    assert rules.penalty_remaining_ms(1, 2) == 35_000
    rules.set_game_state("set")
    run_until(rules, 1001, 1001 + tick_of(1_500))
    assert rules.penalty_remaining_ms(1, 2) == 35_000
    rules.game.state = "ready"
    run_until(rules, 1151, 1151 + tick_of(5_000))
    assert rules.penalty_remaining_ms(1, 2) == 30_000


def test_motion_in_set_is_lifted_by_itself_in_place():
    rules = cup()
    world = ToyWorld(rules)
    world.add_default_robots()
    rules.apply(SetGameState("set"))
    rules.apply(GcPenalize(1, 2, "illegal_motion_in_set"))
    world.step()
    assert not any(isinstance(r, TeleportRobot) for r in world.placements)  # penalized in place
    world.step_until(lambda a: rules.state_name == "playing")
    start = world.now_ms
    world.step_until(lambda a: not rules.is_penalized(1, 2))
    assert world.now_ms - start == 15_000
    assert rules.decisions[-1].kind == "unpenalize" or any(
        d.kind == "unpenalize" and d.source == "timer" for d in rules.decisions)
    assert not any(isinstance(r, TeleportRobot) and (r.team, r.player) == (1, 2) for r in world.placements)


def test_motion_in_standby_counts_only_in_playing():
    rules = cup()
    rules.apply(SetGameState("standby"))
    rules.apply(GcPenalize(1, 2, "illegal_motion_in_standby"))
    rules.set_game_state("ready")  # the kick-off keeps this penalty's timer
    run_until(rules, 0, tick_of(3_000))
    assert rules.penalty_remaining_ms(1, 2) == 45_000
    rules.set_game_state("playing")
    run_until(rules, 300, 300 + tick_of(3_000))
    assert rules.penalty_remaining_ms(1, 2) == 42_000


def test_other_penalties_stop_at_zero_and_need_unpenalize(tmp_path):
    profile = write_profile(tmp_path, referee={"enabled": False})
    rules = GameControllerRules(MatchConfig(duration_s=600.0), profile=profile)
    rules.apply(SetGameState("playing"))
    rules.step(gc_input(0))
    rules.apply(GcPenalize(2, 1, "leaving_the_field"))
    with pytest.raises(ValueError):
        rules.unpenalize(2, 1)  # the time is not over
    run_until(rules, 1, 1 + tick_of(50_000))
    assert rules.is_penalized(2, 1) and rules.penalty_remaining_ms(2, 1) == 0
    assert wire_penalty(rules, 2, 1).penalty is Penalty.LEAVING_THE_FIELD
    rules.unpenalize(2, 1)
    assert not rules.is_penalized(2, 1)


def test_manual_unpenalize_any_time_and_errors():
    rules = cup()
    rules.apply(SetGameState("playing"))
    rules.apply(GcPenalize(1, 5, "player_pushing"))
    rules.apply(GcUnpenalize(1, 5))
    assert not rules.is_penalized(1, 5)
    with pytest.raises(ValueError):
        rules.apply(GcUnpenalize(1, 5))
    with pytest.raises(ValueError):
        rules.apply(GcPenalize(1, 6, "player_pushing"))  # team 1 has 5 players
    with pytest.raises(ValueError):
        rules.apply(GcPenalize(1, 1, "jumping"))


def test_penalty_legality_by_state():
    rules = cup()
    rules.apply(SetGameState("playing"))
    with pytest.raises(ValueError):
        rules.apply(GcPenalize(1, 1, "illegal_motion_in_set"))
    rules.apply(GcPenalize(1, 1, "player_pushing"))
    with pytest.raises(ValueError):
        rules.apply(GcPenalize(1, 1, "leaving_the_field"))  # already penalized
    rules.apply(SetGameState("ready"))
    with pytest.raises(ValueError):
        rules.apply(GcPenalize(1, 2, "local_game_stuck"))  # only in playing


def test_request_for_pickup():
    rules = cup()
    rules.apply(SetGameState("initial"))
    rules.apply(GcPenalize(1, 1, "request_for_pickup"))
    assert rules.penalty_remaining_ms(1, 1) is None  # no timer in initial
    rules.apply(SetGameState("playing"))
    rules.apply(GcPenalize(1, 2, "inactive_player"))
    rules.step(gc_input(0))
    run_until(rules, 1, 1 + tick_of(20_000))
    assert rules.penalty_remaining_ms(1, 2) == 25_000
    rules.apply(GcPenalize(1, 2, "request_for_pickup"))  # keeps the time (45 s >= 45 s)
    assert rules.penalty_of(1, 2) == "request_for_pickup" and rules.penalty_remaining_ms(1, 2) == 25_000
    assert rules.penalty_counter == [0, 0]


def test_removed_robot_goes_off_the_carpet_and_returns_at_the_penalty_mark():
    """Removal: outside the carpet, in the own half; return on the touchline farther from
    the ball, where the own half's penalty mark projects onto it, facing the field."""
    rules = cup()
    world = ToyWorld(rules)
    world.add_default_robots()
    world.robots[(2, 2)].y = world.robots[(2, 1)].y = 2000.0  # away from the return spot
    world.ball = (1000.0, 1500.0)
    rules.apply(SetGameState("playing", kicking_team=1))
    world.step()
    rules.apply(GcPenalize(2, 3, "player_pushing"))
    start = rules.now_ms
    world.step()
    removed = world.robots[(2, 3)]
    assert abs(removed.y) > FIELD.half_width_mm + FIELD.border_mm and removed.x > 0  # team 2 defends +x
    answer = world.step_until(lambda a: not rules.is_penalized(2, 3))
    assert answer.tick * MOTION_TICK_MS - start == 45_000
    back = world.robots[(2, 3)]
    assert (back.x, back.y) == (3200.0, -3000.0)
    assert back.theta == pytest.approx(math.pi / 2)
    assert rules.decisions[-1].kind == "placement" and "returned" in rules.decisions[-1].reason


def test_return_position_avoids_another_robot():
    rules = cup()
    world = ToyWorld(rules)
    world.add_default_robots()
    world.robots[(2, 5)].x, world.robots[(2, 5)].y = 3200.0, -3000.0
    world.ball = (0.0, 2000.0)
    rules.apply(SetGameState("playing"))
    world.step()
    rules.apply(GcPenalize(2, 3, "player_stance"))
    world.step()
    rules.apply(GcUnpenalize(2, 3))
    world.step()
    back = world.robots[(2, 3)]
    assert back.y == -3000.0 and back.x in (3700.0, 2700.0) and back.x > 0


def test_half_time_lifts_penalties(tmp_path):
    profile = write_profile(tmp_path, half_s=10, half_time_break_s=4)
    rules = GameControllerRules(MatchConfig(duration_s=100.0, ready_s=0.5, set_s=0.5), profile=profile)
    rules.apply(SetGameState("playing"))
    rules.apply(GcPenalize(1, 1, "player_pushing"))
    answers = run_until(rules, 0, tick_of(13_000))
    assert answers[-1].state == "initial" and not rules.is_penalized(1, 1)


def test_kick_off_from_a_halted_state_stops_penalty_timers():
    rules = cup()
    world = ToyWorld(rules)
    world.add_default_robots()
    rules.apply(SetGameState("playing"))
    world.step()
    rules.apply(GcPenalize(1, 4, "leaving_the_field"))
    world.step(10)
    rules.apply(SetGameState("initial"))
    world.step()
    rules.apply(SetGameState("ready"))  # a kick-off from Initial: timers stopped
    world.step()
    assert not rules.is_penalized(1, 4)  # lifted by the referee in Ready, robot returned
    assert world.robots[(1, 4)].y == pytest.approx(-3000.0)


def test_wire_secs_till_unpenalised_rounds_up():
    rules = cup()
    rules.apply(SetGameState("playing"))
    rules.step(gc_input(0))
    rules.apply(GcPenalize(1, 2, "player_pushing"))
    rules.step(gc_input(1))  # 10 ms later: 44.99 s left
    assert rules.penalty_remaining_ms(1, 2) == 44_990
    assert wire_penalty(rules, 1, 2).secs_till_unpenalised == 45
    answer = rules.step(gc_input(100))  # 1 s after the call
    assert rules.penalty_remaining_ms(1, 2) == 44_000
    assert packet(answer).teams[0].players[1].secs_till_unpenalised == 44
