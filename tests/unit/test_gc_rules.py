"""Game-controller state machine on sim time (game_controller.rules)."""

from __future__ import annotations

import pytest

from game_controller.rules import GameControllerRules
from game_controller.wire import (
    GameState, ReturnData, decode_control_data, encode_return_data,
)
from match_runtime.config import MOTION_TICK_MS, MatchConfig
from match_runtime.messages import (
    BallOut, GcInput, PlaceBall, RefereeFacts, ReturnPacket, SetGameState,
)

READY_MS, SET_MS = 2000, 1000
CONFIG = MatchConfig(duration_s=30.0, ready_s=READY_MS / 1000, set_s=SET_MS / 1000,
                     players=(3, 4), team_numbers=(17, 42))
PLAYING_MS = READY_MS + SET_MS


def facts(goal: int = 0, ball_out: BallOut | None = None) -> RefereeFacts:
    return RefereeFacts(ball_field_mm=(0.0, 0.0), ball_velocity_mmps=(0.0, 0.0),
                        last_touch=None, ball_out=ball_out, goal_for_team=goal)


def gc_input(tick: int, goal: int = 0, ball_out: BallOut | None = None,
             returns: list[ReturnPacket] | None = None,
             sent: list[int] | None = None) -> GcInput:
    return GcInput(tick=tick, sim_time_ms=tick * MOTION_TICK_MS, facts=facts(goal, ball_out),
                   return_packets=returns or [], team_messages_sent=sent or [0, 0])


def run_until(rules: GameControllerRules, start_tick: int, end_tick: int, **kwargs):
    """Step ticks start_tick .. end_tick - 1; return the answers."""
    return [rules.step(gc_input(tick, **kwargs)) for tick in range(start_tick, end_tick)]


def tick_of(ms: int) -> int:
    return ms // MOTION_TICK_MS


# --------------------------------------------------------------------------- sequence
def test_state_sequence_timing():
    rules = GameControllerRules(CONFIG)
    assert rules.state is GameState.INITIAL
    answers = run_until(rules, 0, tick_of(30_000) + 5)
    states = [answer.state for answer in answers]
    assert states[0] == "ready"
    assert states[tick_of(READY_MS) - 1] == "ready"
    assert states[tick_of(READY_MS)] == "set"
    assert states[tick_of(PLAYING_MS) - 1] == "set"
    assert states[tick_of(PLAYING_MS)] == "playing"
    assert states[tick_of(30_000) - 1] == "playing"
    assert states[tick_of(30_000)] == "finished"
    assert states[-1] == "finished"


def test_kick_off_for_first_team_and_clock():
    rules = GameControllerRules(CONFIG)
    answers = run_until(rules, 0, tick_of(PLAYING_MS) + 1)
    first_playing = decode_control_data(answers[-1].control_packet)
    assert first_playing.state is GameState.PLAYING
    assert first_playing.kicking_team == 17
    assert first_playing.secs_remaining == 27
    assert first_playing.players_per_team == 4
    assert [team.team_number for team in first_playing.teams] == [17, 42]
    first_ready = decode_control_data(answers[0].control_packet)
    assert first_ready.state is GameState.READY and first_ready.secs_remaining == 30
    assert first_ready.secondary_time == 2
    # robots beyond a team's size are substitutes
    penalties = [robot.penalty.name for robot in first_playing.teams[0].players[:5]]
    assert penalties == ["NONE", "NONE", "NONE", "SUBSTITUTE", "SUBSTITUTE"]


# --------------------------------------------------------------------------- goals
def test_goal_kick_off_for_other_team_and_ball_to_centre():
    rules = GameControllerRules(CONFIG)
    run_until(rules, 0, tick_of(PLAYING_MS) + 100)
    goal_tick = tick_of(PLAYING_MS) + 100
    answer = rules.step(gc_input(goal_tick, goal=1))
    assert answer.score == (1, 0)
    assert answer.state == "ready"
    assert answer.requests == [PlaceBall(0.0, 0.0)]
    packet = decode_control_data(answer.control_packet)
    assert packet.kicking_team == 42
    assert packet.teams[0].score == 1 and packet.teams[1].score == 0
    answers = run_until(rules, goal_tick + 1, goal_tick + tick_of(PLAYING_MS) + 1)
    assert answers[tick_of(READY_MS) - 2].state == "ready"
    assert answers[tick_of(READY_MS) - 1].state == "set"
    assert answers[tick_of(PLAYING_MS) - 1].state == "playing"
    assert all(a.requests == [] for a in answers)
    # the other team scores: kick-off goes back to team 1
    answer = rules.step(gc_input(goal_tick + tick_of(PLAYING_MS) + 1, goal=2))
    assert answer.score == (1, 1)
    assert decode_control_data(answer.control_packet).kicking_team == 17


def test_goal_outside_playing_is_ignored():
    rules = GameControllerRules(CONFIG)
    answers = run_until(rules, 0, tick_of(PLAYING_MS), goal=1)  # ready and set
    assert all(a.score == (0, 0) and a.requests == [] for a in answers)
    assert answers[-1].state == "set"
    rules.apply(SetGameState("finished"))
    answer = rules.step(gc_input(tick_of(PLAYING_MS), goal=2))
    assert answer.score == (0, 0) and answer.state == "finished"


# --------------------------------------------------------------------------- ball out
@pytest.mark.parametrize("out,expected", [
    (BallOut("touchline", (1234.0, 3080.0), 1), PlaceBall(1234.0, 3000.0)),
    (BallOut("touchline", (-800.0, -3100.0), 2), PlaceBall(-800.0, -3000.0)),
    (BallOut("goal_line", (4580.0, 1200.0), 2), PlaceBall(3500.0, 1200.0)),
    (BallOut("goal_line", (-4600.0, -2900.0), 1), PlaceBall(-3500.0, -2000.0)),
    (BallOut("goal_line", (4550.0, 2500.0), 0), PlaceBall(3500.0, 2000.0)),
])
def test_ball_out_places_ball(out, expected):
    rules = GameControllerRules(CONFIG)
    rules.apply(SetGameState("playing"))
    answer = rules.step(gc_input(0, ball_out=out))
    assert answer.requests == [expected]
    assert answer.state == "playing"


def test_ball_out_ignored_outside_playing():
    rules = GameControllerRules(CONFIG)
    answer = rules.step(gc_input(0, ball_out=BallOut("touchline", (0.0, 3100.0), 1)))
    assert answer.state == "ready" and answer.requests == []


# --------------------------------------------------------------------------- packets
def test_packet_every_500_ms_and_on_change():
    config = MatchConfig(duration_s=200.0, ready_s=1.234, set_s=0.51)
    rules = GameControllerRules(config)
    answers = run_until(rules, 0, tick_of(140_000))
    packet_ticks = [a.tick for a in answers if a.control_packet is not None]
    # ready at 0; set on the first tick >= 1234 ms (1240); playing 510 ms later (1750)
    change_ticks = {tick_of(0), tick_of(1240), tick_of(1750)}
    expected = sorted({t for t in range(tick_of(140_000)) if (t * MOTION_TICK_MS) % 500 == 0}
                      | change_ticks)
    assert packet_ticks == expected
    numbers = [decode_control_data(a.control_packet).packet_number
               for a in answers if a.control_packet is not None]
    assert len(numbers) > 256
    assert numbers == [n % 256 for n in range(len(numbers))]


def test_manual_state_change_sends_packet_next_step():
    rules = GameControllerRules(CONFIG)
    run_until(rules, 0, 3)
    rules.apply(SetGameState("playing", kicking_team=2))
    assert rules.state is GameState.PLAYING
    answer = rules.step(gc_input(3))
    assert answer.state == "playing"
    packet = decode_control_data(answer.control_packet)
    assert packet.state is GameState.PLAYING and packet.kicking_team == 42
    assert rules.step(gc_input(4)).control_packet is None


def test_manual_set_game_state_before_first_step():
    rules = GameControllerRules(CONFIG)
    rules.apply(SetGameState("set"))
    answers = run_until(rules, 0, tick_of(SET_MS) + 1)
    assert answers[0].state == "set"
    assert answers[-1].state == "playing"
    assert decode_control_data(answers[-1].control_packet).kicking_team == 17


def test_manual_initial_holds_and_standby():
    rules = GameControllerRules(CONFIG)
    rules.apply(SetGameState("initial"))
    answers = run_until(rules, 0, 500)
    assert {a.state for a in answers} == {"initial"}
    rules.apply(SetGameState("standby"))
    assert rules.step(gc_input(500)).state == "standby"


def test_manual_bad_commands():
    rules = GameControllerRules(CONFIG)
    with pytest.raises(ValueError):
        rules.apply(SetGameState("kickoff"))
    with pytest.raises(ValueError):
        rules.apply(SetGameState("ready", kicking_team=3))


# --------------------------------------------------------------------------- budget
def test_budget_counted_only_in_counted_states():
    rules = GameControllerRules(CONFIG)
    rules.apply(SetGameState("initial"))
    tick = 0

    def send(count: int, sent: list[int]) -> None:
        nonlocal tick
        for _ in range(count):
            rules.step(gc_input(tick, sent=sent))
            tick += 1

    send(10, [3, 1])
    assert rules.message_budget == (1200, 1200)
    for state in ("standby", "ready", "set", "playing"):
        rules.apply(SetGameState(state))
        send(5, [1, 2])
    assert rules.message_budget == (1200 - 20, 1200 - 40)
    rules.apply(SetGameState("finished"))
    send(10, [4, 4])
    assert rules.message_budget == (1180, 1160)
    packet = decode_control_data(rules.step(gc_input(tick_of(50_000))).control_packet)
    assert [team.message_budget for team in packet.teams] == [1180, 1160]


def test_budget_in_automatic_sequence():
    rules = GameControllerRules(CONFIG)
    run_until(rules, 0, 100, sent=[1, 0])  # tick 0 starts in initial, not counted
    assert rules.message_budget == (1200 - 99, 1200)


def test_budget_on_wire_clamps_at_zero():
    rules = GameControllerRules(CONFIG)
    rules.apply(SetGameState("playing"))
    answer = rules.step(gc_input(0, sent=[1500, 0]))
    assert rules.message_budget == (-300, 1200)
    assert decode_control_data(answer.control_packet).teams[0].message_budget == 0


# --------------------------------------------------------------------------- return packets
def return_packet(team: int, player: int, team_num: int | None = None,
                  player_num: int | None = None) -> ReturnPacket:
    payload = encode_return_data(ReturnData(
        player_num=player if player_num is None else player_num,
        team_num=CONFIG.team_numbers[team - 1] if team_num is None else team_num,
        fallen=False, pose=(0.0, 0.0, 0.0), ball_age_s=-1.0, ball=(0.0, 0.0)))
    return ReturnPacket(team, player, payload)


def test_return_packets():
    rules = GameControllerRules(CONFIG)
    good = [return_packet(1, 2), return_packet(2, 4)]
    bad = [ReturnPacket(1, 1, b"RGrt" + bytes(20)),  # short
           ReturnPacket(1, 1, b""),
           return_packet(1, 3, team_num=42),  # claims the other team
           return_packet(2, 1, player_num=2),  # claims another player
           return_packet(1, 4),  # team 1 has 3 players
           ReturnPacket(2, 2, return_packet(2, 2).payload[:7] + b"\x02"
                        + return_packet(2, 2).payload[8:])]  # fallen = 2
    rules.step(gc_input(0, returns=good + bad))
    assert rules.rejected_return_packets == len(bad)
    assert rules.last_heard_ms == {(1, 2): 0, (2, 4): 0}
    rules.step(gc_input(150, returns=[return_packet(1, 2)]))
    assert rules.last_heard_ms == {(1, 2): 1500, (2, 4): 0}
    assert rules.is_connected(1, 2) and rules.is_connected(2, 4)
    rules.step(gc_input(201))
    assert rules.is_connected(1, 2) and not rules.is_connected(2, 4)
    assert not rules.is_connected(1, 1)


# --------------------------------------------------------------------------- determinism
def scripted_run() -> list:
    rules = GameControllerRules(CONFIG)
    answers = []
    for tick in range(tick_of(30_000) + 10):
        goal = 1 if tick == 700 else 2 if tick == 1500 else 0
        out = BallOut("touchline", (tick * 1.0, 3050.0), 1) if tick == 900 else None
        answers.append(rules.step(gc_input(tick, goal=goal, ball_out=out,
                                           sent=[int(tick % 3 == 0), int(tick % 7 == 0)],
                                           returns=[return_packet(1, 1)] if tick % 50 == 0
                                           else [])))
    return answers


def test_determinism():
    first, second = scripted_run(), scripted_run()
    assert first == second
    assert first[-1].score == (1, 1)
    assert first[-1].state == "finished"
