"""Game-controller state machine on sim time (game_controller.rules), one test per rule.

Rules text: SPL rules (game_process.tex) and GameController3 (params.yaml, actions/*.rs),
summarised in ../shared/reference/spl-facts.md.
"""

from __future__ import annotations

import pytest
from test_gc_support import (
    CONFIG, PLAYING_MS, READY_MS, SET_MS, ToyWorld, gc_input, packet, run_until, tick_of,
    write_profile,
)

from game_controller.commands import (
    GcAddExtraTime, GcEndTimeout, GcFinishHalf, GcGlobalGameStuck, GcGoal, GcSetPlay,
    GcStartPenaltyShootout, GcTimeout,
)
from game_controller.rules import GameControllerRules
from game_controller.wire import (
    CompetitionPhase, GamePhase, GameState, ReturnData, SetPlay, encode_return_data,
)
from match_runtime.config import MOTION_TICK_MS, MatchConfig
from match_runtime.messages import BallOut, PlaceBall, ReturnPacket, SetGameState, TeleportRobot

def cup(profile: str = "champions_cup", **kwargs) -> GameControllerRules:
    values = {"duration_s": 3000.0, "players": (5, 5), "team_numbers": (17, 42), **kwargs}
    return GameControllerRules(MatchConfig(**values), profile=profile)


def step_ms(rules: GameControllerRules, start_ms: int, end_ms: int, **kwargs):
    return run_until(rules, tick_of(start_ms), tick_of(end_ms), **kwargs)


# --------------------------------------------------------------------------- sequence
def test_state_sequence_timing():
    """Custom profile: Initial -> Ready (ready_s) -> Set (set_s) -> Playing -> Finished at
    the end of the half (duration_s, the clock runs from the first Ready)."""
    rules = GameControllerRules(CONFIG)
    assert rules.state is GameState.INITIAL and rules.state_name == "initial"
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


def test_state_sequence_champions_cup():
    """Champions Cup: Initial -> Standby -> Ready (45 s) -> Set -> whistle -> Playing; the
    half clock does not run before the first kick-off of the half."""
    rules = cup()
    answers = step_ms(rules, 0, 5_000)
    assert answers[0].state == "standby"
    assert packet(answers[0]).state is GameState.STANDBY
    ready_at = 5_000
    answers = step_ms(rules, 5_000, ready_at + 45_000 + 5_000 + 20)
    by_ms = {a.tick * MOTION_TICK_MS: a for a in answers}
    assert by_ms[ready_at].state == "ready"
    assert by_ms[ready_at + 45_000 - 10].state == "ready"
    assert by_ms[ready_at + 45_000].state == "set"
    assert by_ms[ready_at + 50_000].state == "playing"
    assert rules.secs_remaining == 600  # not started before the kick-off
    assert packet(by_ms[ready_at]).secondary_time == 45


def test_kick_off_for_first_team_and_clock():
    rules = GameControllerRules(CONFIG)
    answers = run_until(rules, 0, tick_of(PLAYING_MS) + 1)
    first_playing = packet(answers[-1])
    assert first_playing.state is GameState.PLAYING
    assert first_playing.set_play is SetPlay.NONE  # a kick-off is sent as no set play
    assert first_playing.kicking_team == 17
    assert first_playing.secs_remaining == 27
    assert first_playing.secondary_time == 10  # the kick-off: 10 s until the ball is free
    assert first_playing.players_per_team == 4
    assert first_playing.competition_phase is CompetitionPhase.ROUND_ROBIN
    assert [team.team_number for team in first_playing.teams] == [17, 42]
    first_ready = packet(answers[0])
    assert first_ready.state is GameState.READY and first_ready.secs_remaining == 30
    assert first_ready.secondary_time == 2
    penalties = [robot.penalty.name for robot in first_playing.teams[0].players[:5]]
    assert penalties == ["NONE", "NONE", "NONE", "SUBSTITUTE", "SUBSTITUTE"]


def test_kick_off_ball_free_after_10_s():
    rules = GameControllerRules(MatchConfig(duration_s=60.0, ready_s=2.0, set_s=1.0))
    answers = run_until(rules, 0, tick_of(PLAYING_MS + 10_000) + 1)
    assert rules.set_play == "none" and rules.kicking_team == 0
    assert packet(answers[-1]).kicking_team == 255
    assert answers[-2].control_packet is None or packet(answers[-2]).kicking_team == 1
    finished = [d for d in rules.decisions if d.kind == "set_play_finished"]
    assert finished[0].sim_time_ms == PLAYING_MS + 10_000 and finished[0].source == "timer"


def test_kick_off_ball_free_when_kicking_team_touches():
    rules = GameControllerRules(CONFIG)
    world = ToyWorld(rules)
    world.add_default_robots()
    world.step(tick_of(PLAYING_MS) + 50)
    assert rules.set_play == "kick_off"
    world.touch = (2, 1)  # the defending team's touch does not free the ball
    world.step(5)
    assert rules.set_play == "kick_off"
    world.touch = (1, 3)
    world.step()
    assert rules.set_play == "none"
    assert rules.decisions[-1].kind == "set_play_finished" and "1.3" in rules.decisions[-1].reason


# --------------------------------------------------------------------------- goals
def test_goal_kick_off_for_other_team_and_ball_to_centre():
    rules = GameControllerRules(CONFIG)
    run_until(rules, 0, tick_of(PLAYING_MS) + 100)
    goal_tick = tick_of(PLAYING_MS) + 100
    answer = rules.step(gc_input(goal_tick, goal=1))
    assert answer.score == (1, 0)
    assert answer.state == "ready"
    assert answer.requests == [PlaceBall(0.0, 0.0)]
    data = packet(answer)
    assert data.kicking_team == 42
    assert data.teams[0].score == 1 and data.teams[1].score == 0
    answers = run_until(rules, goal_tick + 1, goal_tick + tick_of(PLAYING_MS) + 1)
    assert answers[tick_of(READY_MS) - 2].state == "ready"
    assert answers[tick_of(READY_MS) - 1].state == "set"
    assert answers[tick_of(PLAYING_MS) - 1].state == "playing"
    assert all(a.requests == [] for a in answers)
    answer = rules.step(gc_input(goal_tick + tick_of(PLAYING_MS) + 1, goal=2))
    assert answer.score == (1, 1)
    assert packet(answer).kicking_team == 17


def test_goal_counted_once():
    rules = GameControllerRules(CONFIG)
    run_until(rules, 0, tick_of(PLAYING_MS) + 10)
    rules.step(gc_input(tick_of(PLAYING_MS) + 10, goal=1))
    run_until(rules, tick_of(PLAYING_MS) + 11, tick_of(PLAYING_MS) + 20, goal=1)  # in Ready: ignored
    assert rules.score == [1, 0]
    assert [d.team for d in rules.decisions if d.kind == "goal"] == [1]


def test_goal_outside_playing_is_ignored():
    rules = GameControllerRules(CONFIG)
    answers = run_until(rules, 0, tick_of(PLAYING_MS), goal=1)  # ready and set
    assert all(a.score == (0, 0) and a.requests == [] for a in answers)
    assert answers[-1].state == "set"
    rules.apply(SetGameState("finished"))
    answer = rules.step(gc_input(tick_of(PLAYING_MS), goal=2))
    assert answer.score == (0, 0) and answer.state == "finished"


def test_mercy_rule_ends_the_game():
    rules = GameControllerRules(MatchConfig(duration_s=600.0, ready_s=0.1, set_s=0.1))
    tick = 0
    for _ in range(10):
        while rules.state_name != "playing":
            rules.step(gc_input(tick))
            tick += 1
        rules.step(gc_input(tick, goal=2))
        tick += 1
    assert rules.score == [0, 10]
    assert rules.state_name == "finished" and rules.phase == "second_half" and rules.game_over
    assert any(d.kind == "mercy_rule" for d in rules.decisions)
    assert rules.control_data().first_half is False


def test_mercy_rule_difference_not_reached_at_nine():
    rules = GameControllerRules(MatchConfig(duration_s=600.0, ready_s=0.1, set_s=0.1))
    tick = 0
    for _ in range(9):
        while rules.state_name != "playing":
            rules.step(gc_input(tick))
            tick += 1
        rules.step(gc_input(tick, goal=1))
        tick += 1
    assert rules.score == [9, 0] and rules.state_name == "ready" and not rules.game_over


# --------------------------------------------------------------------------- set plays
@pytest.mark.parametrize("kind,wire", [
    ("kick_in", SetPlay.KICK_IN), ("goal_kick", SetPlay.GOAL_KICK),
    ("corner_kick", SetPlay.CORNER_KICK), ("pushing_free_kick", SetPlay.PUSHING_FREE_KICK),
])
def test_free_kick_set_play_lasts_30_s(kind, wire):
    rules = GameControllerRules(MatchConfig(duration_s=200.0))
    rules.apply(SetGameState("playing"))
    rules.step(gc_input(0))
    rules.apply(GcSetPlay(kind, 2))
    answer = rules.step(gc_input(1))
    data = packet(answer)
    assert data.state is GameState.PLAYING and data.set_play is wire
    assert data.kicking_team == 2 and data.secondary_time == 30
    answers = run_until(rules, 2, tick_of(30_000) + 1)  # called at 0 ms (the last step)
    assert answers[-2].state == "playing" and rules.decisions[-1].kind == "set_play_finished"
    assert rules.decisions[-1].sim_time_ms == 30_000
    assert packet(answers[-1]).set_play is SetPlay.NONE and packet(answers[-1]).kicking_team == 255
    assert rules.set_play == "none" and answers[-1].state == "playing"


def test_set_play_for_the_same_team_twice_is_illegal_for_the_other_legal():
    rules = GameControllerRules(MatchConfig(duration_s=200.0))
    rules.apply(SetGameState("playing"))
    rules.apply(GcSetPlay("kick_in", 1))
    with pytest.raises(ValueError):
        rules.apply(GcSetPlay("corner_kick", 1))
    rules.apply(GcSetPlay("goal_kick", 2))
    assert rules.set_play == "goal_kick" and rules.kicking_team == 2


def test_set_plays_only_in_playing():
    rules = GameControllerRules(CONFIG)
    rules.step(gc_input(0))  # ready
    with pytest.raises(ValueError):
        rules.apply(GcSetPlay("kick_in", 1))
    with pytest.raises(ValueError):
        rules.apply(GcSetPlay("free_kick", 1))


def test_penalty_kick_has_ready_and_set():
    """Penalty kick: Ready (30 s in the cups, 5 s in the custom profile), Set, whistle,
    Playing with the penalty kick set play for 30 s; the ball on the penalty mark."""
    rules = GameControllerRules(MatchConfig(duration_s=200.0, set_s=1.0))
    rules.apply(SetGameState("playing"))
    rules.step(gc_input(0))
    rules.apply(GcSetPlay("penalty_kick", 1))
    answer = rules.step(gc_input(1))
    data = packet(answer)
    assert answer.state == "ready" and data.set_play is SetPlay.PENALTY_KICK and data.secondary_time == 5
    answers = run_until(rules, 2, tick_of(5_000) + 1)  # called at 0 ms (the last step)
    assert answers[-2].state == "ready" and answers[-1].state == "set"
    assert PlaceBall(3200.0, 0.0) in answers[-1].requests  # team 2 defends +x in the first half
    answers = run_until(rules, answers[-1].tick + 1, answers[-1].tick + 1 + tick_of(1_000))
    assert answers[-1].state == "playing" and packet(answers[-1]).set_play is SetPlay.PENALTY_KICK
    assert packet(answers[-1]).secondary_time == 30


def test_global_game_stuck_is_a_dropped_ball():
    rules = GameControllerRules(MatchConfig(duration_s=200.0))
    rules.apply(SetGameState("playing"))
    rules.apply(GcGlobalGameStuck())
    answer = rules.step(gc_input(0))
    data = packet(answer)
    assert answer.state == "ready" and data.kicking_team == 255 and data.set_play is SetPlay.NONE
    assert answer.requests == [PlaceBall(0.0, 0.0)]
    assert [s["team"] for s in rules.summary()["set_plays"]] == [0]


# --------------------------------------------------------------------------- halves
def test_half_time_switch_of_sides(tmp_path):
    """End of the first half: Finished with the half-time break on the secondary clock;
    at its middle the sides switch (the team attacking +x, the team order on the wire,
    firstHalf), robots go to the touchline of their new half; after the break the second
    half starts with a kick-off for the other team."""
    profile = write_profile(tmp_path, half_s=20, half_time_break_s=10)
    config = MatchConfig(duration_s=200.0, ready_s=2.0, set_s=1.0, players=(2, 2), team_numbers=(17, 42))
    rules = GameControllerRules(config, profile=profile)
    world = ToyWorld(rules)
    world.add_default_robots()
    world.step_until(lambda a: a.state == "finished")
    assert world.now_ms == 20_000 + MOTION_TICK_MS
    assert rules.plus_x_team == 1 and packet(world.answers[-1]).secondary_time == 10
    world.step_until(lambda a: a.state == "initial")
    switched = world.answers[-1]
    assert switched.tick * MOTION_TICK_MS == 25_000
    assert rules.plus_x_team == 2 and rules.phase == "second_half"
    data = packet(switched)
    assert data.first_half is False
    assert [t.team_number for t in data.teams] == [42, 17]
    assert data.kicking_team == 42 and data.secs_remaining == 20
    teleports = {(r.team, r.player): r.pose_field for r in switched.requests if isinstance(r, TeleportRobot)}
    assert set(teleports) == {(1, 1), (1, 2), (2, 1), (2, 2)}
    assert all(pose.x_mm > 0 for (team, _), pose in teleports.items() if team == 1)
    assert all(pose.x_mm < 0 for (team, _), pose in teleports.items() if team == 2)
    answer = world.step_until(lambda a: a.state == "ready")
    assert answer.tick * MOTION_TICK_MS == 30_000
    assert packet(answer).kicking_team == 42
    world.step_until(lambda a: a.state == "finished")
    assert rules.game_over and rules.summary()["game_over"]


def test_goal_side_follows_the_half(tmp_path):
    """After the switch team 2 scores at +x."""
    profile = write_profile(tmp_path, half_s=5, half_time_break_s=2)
    rules = GameControllerRules(MatchConfig(duration_s=100.0, ready_s=0.5, set_s=0.5), profile=profile)
    world = ToyWorld(rules)
    world.step_until(lambda a: a.state == "playing" and rules.phase == "second_half")
    world.ball = (4700.0, 0.0)
    answer = world.step(goal=1)  # the world's own attribution is overruled by the side
    assert answer.score == (0, 1)
    assert rules.decisions[[d.kind for d in rules.decisions].index("goal")].facts["goal_side"] == 1


def test_clock_stops_before_first_kick_off_and_runs_in_ready_after_a_goal():
    rules = cup(profile="champions_cup")
    rules.apply(SetGameState("ready"))
    run_until(rules, 0, tick_of(50_000) + 1)
    assert rules.state_name == "playing" and rules.secs_remaining == 600
    run_until(rules, tick_of(50_000) + 1, tick_of(60_000) + 1)
    assert rules.game.primary_ms == 590_000
    rules.step(gc_input(tick_of(60_000) + 1, goal=1))
    run_until(rules, tick_of(60_000) + 2, tick_of(70_000) + 2)
    assert rules.state_name == "ready" and rules.game.primary_ms == 579_990  # 10 ms of Playing, 10 s Ready


def test_long_game_clock_stops_in_ready_and_set(tmp_path):
    profile = write_profile(tmp_path, long_game=True, clock_runs_in_first_ready_set=False)
    rules = GameControllerRules(MatchConfig(duration_s=600.0, ready_s=5.0, set_s=1.0), profile=profile)
    run_until(rules, 0, tick_of(6_000) + 1)
    assert rules.state_name == "playing" and rules.secs_remaining == 600
    run_until(rules, tick_of(6_000) + 1, tick_of(10_000) + 1)
    rules.step(gc_input(tick_of(10_000) + 1, goal=1))
    run_until(rules, tick_of(10_000) + 2, tick_of(14_000))
    assert rules.state_name == "ready" and rules.secs_remaining == 596
    assert packet(rules.step(gc_input(tick_of(14_000)))).competition_phase is CompetitionPhase.PLAYOFF


# --------------------------------------------------------------------------- delays
def test_broadcast_keeps_playing_15_s_after_a_goal():
    rules = cup()
    rules.apply(SetGameState("playing", kicking_team=1))
    run_until(rules, 0, tick_of(20_000))
    answer = rules.step(gc_input(tick_of(20_000), goal=1))
    assert answer.state == "ready" and answer.score == (1, 0)
    data = packet(answer)
    assert data.state is GameState.PLAYING and data.teams[0].score == 0  # what the robots hear
    answers = run_until(rules, tick_of(20_000) + 1, tick_of(35_000) + 1)
    before, after = answers[-2], answers[-1]
    assert rules.broadcast_state_name == "ready"
    assert packet(after).state is GameState.READY and packet(after).teams[0].score == 1
    assert before.state == "ready"
    last_before = [a for a in answers[:-1] if a.control_packet][-1]
    assert packet(last_before).state is GameState.PLAYING
    assert packet(last_before).secs_remaining == 600 - 35 + 1  # the delayed clock runs on


def test_broadcast_keeps_set_15_s_after_the_whistle():
    rules = cup()
    rules.apply(SetGameState("set", kicking_team=2))
    answers = run_until(rules, 0, tick_of(5_000) + 1)
    assert answers[-1].state == "playing" and packet(answers[-1]).state is GameState.SET
    answers = run_until(rules, tick_of(5_000) + 1, tick_of(20_000) + 1)
    assert packet(answers[-1]).state is GameState.PLAYING
    assert [a for a in answers[:-1] if a.control_packet][-1].control_packet is not None
    assert packet([a for a in answers[:-1] if a.control_packet][-1]).state is GameState.SET
    # the kick-off ended after 10 s; the delayed broadcast of Set was not cut short by it
    assert rules.set_play == "none"


def test_delay_ends_with_another_call():
    rules = cup()
    rules.apply(SetGameState("set", kicking_team=1))
    run_until(rules, 0, tick_of(6_000))
    assert rules.broadcast_state_name == "set" and rules.state_name == "playing"
    rules.apply(GcSetPlay("kick_in", 2))
    answer = rules.step(gc_input(tick_of(6_000)))
    assert packet(answer).state is GameState.PLAYING and packet(answer).set_play is SetPlay.KICK_IN


# --------------------------------------------------------------------------- timeouts
def test_team_timeout():
    """A team timeout: 300 s, sent as Initial + game phase timeout, the clock back to the
    start of the stoppage, the next kick-off for the other team, one per team."""
    rules = cup()
    rules.apply(SetGameState("playing", kicking_team=1))
    run_until(rules, 0, tick_of(100_000))
    rules.step(gc_input(tick_of(100_000), goal=1))
    run_until(rules, tick_of(100_000) + 1, tick_of(110_000))
    assert rules.game.primary_ms == 490_010
    rules.apply(GcTimeout(1))
    answer = rules.step(gc_input(tick_of(110_000)))
    data = packet(answer)
    assert answer.state == "timeout" and rules.state is GameState.INITIAL
    assert data.state is GameState.INITIAL and data.game_phase is GamePhase.TIMEOUT
    assert data.secondary_time == 300 and data.secs_remaining == 500  # rewound by the Ready time
    assert data.kicking_team == 42
    with pytest.raises(ValueError):
        rules.apply(GcTimeout(1))  # one per team
    run_until(rules, tick_of(110_000) + 1, tick_of(410_000) + 1)
    assert rules.state_name == "standby"  # the game goes on with the kick-off sequence
    assert rules.kicking_team == 2


def test_timeout_not_in_playing_and_referee_timeout():
    rules = cup()
    rules.apply(SetGameState("playing"))
    with pytest.raises(ValueError):
        rules.apply(GcTimeout(2))
    rules.apply(SetGameState("initial"))
    rules.apply(GcTimeout(0))
    assert rules.state_name == "timeout" and rules.timeout_budget == [1, 1]
    answer = rules.step(gc_input(0))
    assert packet(answer).secondary_time == 600
    rules.apply(GcEndTimeout())
    assert rules.state_name == "standby"


# --------------------------------------------------------------------------- shoot-out
def test_penalty_shootout_after_a_tied_game(tmp_path):
    profile = write_profile(tmp_path, half_s=2, half_time_break_s=1,
                            referee={"penalty_shootout_if_tied": True, "penalty_shot_prepare_s": 1})
    config = MatchConfig(duration_s=600.0, ready_s=0.5, set_s=0.5, players=(3, 3))
    rules = GameControllerRules(config, profile=profile)
    world = ToyWorld(rules)
    world.add_default_robots()
    world.step_until(lambda a: rules.phase == "penalty_shootout")
    assert rules.state_name == "initial"
    answer = world.step_until(lambda a: a.state == "set")
    data = packet(answer)
    assert data.game_phase is GamePhase.PENALTY_SHOOT_OUT and data.kicking_team == 1
    assert data.teams[0].penalty_shot == 1 and data.secs_remaining == 30
    # one striker and one keeper, the others substitutes
    kicking = next(t for t in data.teams if t.team_number == 1)
    keeping = next(t for t in data.teams if t.team_number == 2)
    assert [p.penalty.name for p in kicking.players[:3]] == ["SUBSTITUTE", "NONE", "SUBSTITUTE"]
    assert [p.penalty.name for p in keeping.players[:3]] == ["NONE", "SUBSTITUTE", "SUBSTITUTE"]
    assert PlaceBall(3200.0, 0.0) in answer.requests
    world.step_until(lambda a: a.state == "playing")
    world.ball = (4700.0, 0.0)
    answer = world.step(goal=1)
    assert answer.state == "finished" and answer.score == (1, 0)
    assert packet(answer).teams[0].single_shots == 1
    # team 2 misses (the time runs out), team 1 scores, team 2 misses: decided 2:0 after 2 each?
    world.step_until(lambda a: a.state == "playing" and rules.kicking_team == 2)
    world.step_until(lambda a: a.state == "finished")
    assert rules.score == [1, 0]
    world.step_until(lambda a: a.state == "playing" and rules.kicking_team == 1)
    world.ball = (4700.0, 0.0)
    world.step(goal=1)
    assert rules.score == [2, 0] and tuple(rules.game.penalty_shot) == (2, 1)
    world.step_until(lambda a: a.state == "playing" and rules.kicking_team == 2)
    world.step_until(lambda a: a.state == "finished")
    assert rules.game_over  # 2:0 with one shot of team 2 left: decided
    assert rules.summary()["phase"] == "penalty_shootout"


def test_penalty_shootout_only_when_tied():
    rules = GameControllerRules(MatchConfig(duration_s=600.0))
    rules.apply(SetGameState("playing"))
    rules.goal(1)
    rules.game.phase = "second_half"
    rules.set_game_state("playing")
    rules.finish_half()
    with pytest.raises(ValueError):
        rules.apply(GcStartPenaltyShootout())
    rules.apply(GcStartPenaltyShootout(force=True))
    assert rules.phase == "penalty_shootout"


# --------------------------------------------------------------------------- extra time
def test_extra_time_adds_a_minute_and_60_messages():
    rules = cup()
    rules.apply(SetGameState("playing"))
    run_until(rules, 0, tick_of(120_000))
    rules.apply(SetGameState("finished"))
    assert rules.secs_remaining == 481
    rules.apply(GcAddExtraTime())
    assert rules.secs_remaining == 541 and rules.message_allowance == [1260, 1260]
    rules.apply(GcFinishHalf()) if rules.state_name == "playing" else None
    fresh = cup()
    with pytest.raises(ValueError):
        fresh.apply(GcAddExtraTime())  # not beyond the half duration


# --------------------------------------------------------------------------- packets
def test_packet_every_500_ms_and_on_change():
    config = MatchConfig(duration_s=200.0, ready_s=1.234, set_s=0.51)
    rules = GameControllerRules(config)
    answers = run_until(rules, 0, tick_of(140_000))
    packet_ticks = [a.tick for a in answers if a.control_packet is not None]
    # ready at 0; set on the first tick >= 1234 ms (1240); playing 510 ms later (1750);
    # the kick-off ends ("ball free", kicking team none) 10 s later (11750)
    change_ticks = {tick_of(0), tick_of(1240), tick_of(1750), tick_of(11_750)}
    expected = sorted({t for t in range(tick_of(140_000)) if (t * MOTION_TICK_MS) % 500 == 0}
                      | change_ticks)
    assert packet_ticks == expected
    numbers = [packet(a).packet_number for a in answers if a.control_packet is not None]
    assert len(numbers) > 256
    assert numbers == [n % 256 for n in range(len(numbers))]


def test_manual_state_change_sends_packet_next_step():
    rules = GameControllerRules(CONFIG)
    run_until(rules, 0, 3)
    rules.apply(SetGameState("playing", kicking_team=2))
    assert rules.state is GameState.PLAYING
    answer = rules.step(gc_input(3))
    assert answer.state == "playing"
    data = packet(answer)
    assert data.state is GameState.PLAYING and data.kicking_team == 42
    assert rules.step(gc_input(4)).control_packet is None


def test_manual_set_game_state_before_first_step():
    rules = GameControllerRules(CONFIG)
    rules.apply(SetGameState("set"))
    answers = run_until(rules, 0, tick_of(SET_MS) + 1)
    assert answers[0].state == "set"
    assert answers[-1].state == "playing"
    assert packet(answers[-1]).kicking_team == 17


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
    with pytest.raises(ValueError):
        rules.apply(GcGoal(1))  # not in playing
    with pytest.raises(ValueError):
        rules.apply(object())


# --------------------------------------------------------------------------- budget
def test_budget_counted_only_in_counted_states():
    """Messages of tick k count when the state of the answer of tick k-1 was Standby,
    Ready, Set or Playing."""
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
    # the first tick after standby still counts under initial (not), the first tick in
    # finished still counts under playing
    assert rules.message_budget == (1200 - 19, 1200 - 38)
    rules.apply(SetGameState("finished"))
    send(10, [4, 4])
    assert rules.message_budget == (1181 - 4, 1162 - 4)
    data = packet(rules.step(gc_input(tick_of(50_000))))
    assert [team.message_budget for team in data.teams] == [1177, 1158]
    assert rules.summary()["message_budget_used"] == [23, 42]


def test_budget_in_automatic_sequence():
    rules = GameControllerRules(CONFIG)
    run_until(rules, 0, 100, sent=[1, 0])  # tick 0 follows initial, not counted
    assert rules.message_budget == (1200 - 99, 1200)


def test_budget_exceeded_is_illegal_communication():
    """The 1201st message: score 0 for the game, later goals do not count; it still uses
    budget; the wire shows 0 left."""
    rules = GameControllerRules(MatchConfig(duration_s=600.0, ready_s=0.1, set_s=0.1))
    rules.apply(SetGameState("playing"))
    rules.step(gc_input(0))
    rules.goal(1)
    rules.set_game_state("playing")
    assert rules.score == [1, 0]
    rules.step(gc_input(1, sent=[1200, 3]))
    assert not rules.illegal_communication[0] and rules.score == [1, 0]
    answer = rules.step(gc_input(2, sent=[1, 0]))
    assert rules.illegal_communication == [True, False]
    assert answer.score == (0, 0) and rules.message_budget == (-1, 1197)
    assert packet(answer).teams[0].message_budget == 0
    rules.goal(1)
    assert rules.score == [0, 0]
    assert [d.kind for d in rules.decisions[-6:]].count("goal_not_counted") == 1
    assert rules.summary()["illegal_communication"] == [True, False]
    rules.set_game_state("playing")
    rules.goal(2)
    assert rules.score == [0, 1]


def test_oversize_message_is_illegal_communication():
    rules = GameControllerRules(CONFIG)
    rules.count_team_message(2, size=128)
    assert rules.illegal_communication == [False, False]
    rules.count_team_message(2, size=129)
    assert rules.illegal_communication == [False, True]
    assert rules.messages_used == [0, 2]  # the illegal message used budget too
    assert rules.decisions[-1].kind == "illegal_communication" and rules.decisions[-1].detail == "oversize"


def test_budget_not_counted_in_penalty_shootout():
    rules = GameControllerRules(MatchConfig(duration_s=600.0))
    rules.apply(SetGameState("playing"))
    rules.game.phase = "second_half"
    rules.finish_half()
    rules.start_penalty_shootout()
    rules.set_game_state("playing")  # a penalty shot in progress
    rules.step(gc_input(0))
    rules.step(gc_input(1, sent=[5, 5]))
    assert rules.messages_used == [0, 0]


def test_budget_on_wire_clamps_at_zero():
    rules = GameControllerRules(CONFIG)
    rules.apply(SetGameState("playing"))
    rules.step(gc_input(0))
    answer = rules.step(gc_input(50, sent=[1500, 0]))
    assert rules.message_budget == (-300, 1200)
    assert packet(answer).teams[0].message_budget == 0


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
    return answers, rules.decisions


def test_determinism():
    (first, first_decisions), (second, second_decisions) = scripted_run(), scripted_run()
    assert first == second and first_decisions == second_decisions
    assert first[-1].score == (1, 1)
    assert first[-1].state == "finished"


def test_return_data_from_the_udp_bridge_marks_robots_connected():
    rules = GameControllerRules(CONFIG)
    rules.step(gc_input(0))
    good = ReturnData(player_num=2, team_num=42, fallen=False, pose=(0.0, 0.0, 0.0), ball_age_s=-1.0,
                      ball=(0.0, 0.0))
    assert rules.note_return(good)
    assert rules.is_connected(2, 2)
    assert not rules.note_return(ReturnData(5, 42, False, (0.0, 0.0, 0.0), -1.0, (0.0, 0.0)))
    assert not rules.note_return(ReturnData(1, 99, False, (0.0, 0.0, 0.0), -1.0, (0.0, 0.0)))
    assert rules.rejected_return_packets == 2


def test_message_sizes_when_the_input_carries_them():
    """With GcInput.team_message_sizes (bytes per message, per team) an oversize message
    is illegal communication."""
    import msgspec

    rules = GameControllerRules(CONFIG)
    rules.apply(SetGameState("playing"))
    rules.step(gc_input(0))
    rules.step(msgspec.structs.replace(gc_input(1, sent=[2, 1]), team_message_sizes=[[40, 128], [129]]))
    assert rules.messages_used == [2, 1] and rules.illegal_communication == [False, True]
