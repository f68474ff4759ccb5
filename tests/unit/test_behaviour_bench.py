"""The behaviour bench's metrics on hand-built log records, and one short real run."""

from __future__ import annotations

from collections import Counter

import pytest

from match_runtime.behaviour_bench import (
    BehaviourBenchParameters,
    LogRecords,
    aggregate,
    bench_behaviour,
    budget_used_fraction,
    kickoff_contacts_s,
    kickoff_times_ms,
    multiple_ball_players_ms,
    parse_losses,
    playing_starts_ms,
    run_figures,
    state_intervals,
)
from match_runtime.config import ConfigError
from teamcomm.team_message import SoccerSymbol as S

FRAME_MS = 30  # a cognition frame


def symbols(*spans: tuple[int, int, S], frame_ms: int = FRAME_MS) -> list[tuple[int, int]]:
    """Samples every frame over the spans (start ms, end ms, symbol), back to back."""
    return [(ms, int(symbol)) for start, end, symbol in spans for ms in range(start, end, frame_ms)]


PLAYING_ALL = [(0, 20_000)]


def test_two_ball_players_for_2_s_count():
    robots = {(1, 1): symbols((0, 6000, S.KICKING)),
              (1, 2): symbols((0, 1020, S.POSITIONING), (1020, 3020, S.GOING_TO_BALL), (3020, 6000, S.POSITIONING))}
    assert multiple_ball_players_ms(robots, PLAYING_ALL) == {1: 2000, 2: 0}


def test_two_ball_players_for_1_9_s_do_not_count():
    robots = {(1, 1): symbols((0, 6000, S.DRIBBLING)),
              (1, 2): symbols((0, 1020, S.POSITIONING), (1020, 2920, S.PASSING), (2920, 6000, S.POSITIONING))}
    assert multiple_ball_players_ms(robots, PLAYING_ALL) == {1: 0, 2: 0}


def test_only_ball_playing_symbols_of_one_team_count():
    robots = {(1, 1): symbols((0, 6000, S.KICKING)),
              (2, 1): symbols((0, 6000, S.KICKING)),  # the opponent's striker
              (1, 2): symbols((0, 6000, S.RECEIVING_PASS)),
              (1, 3): symbols((0, 6000, S.SEARCHING_BALL))}
    assert multiple_ball_players_ms(robots, PLAYING_ALL) == {1: 0, 2: 0}


def test_three_ball_players_count_once():
    robots = {(2, player): symbols((0, 3000, S.GOING_TO_BALL), (3000, 6000, S.POSITIONING)) for player in (1, 2, 3)}
    assert multiple_ball_players_ms(robots, PLAYING_ALL) == {1: 0, 2: 3000}


def test_only_playing_time_counts():
    robots = {(1, player): symbols((0, 4020, S.GOING_TO_BALL), (4020, 6000, S.POSITIONING)) for player in (1, 2)}
    changes = [(0, "ready"), (2520, "playing")]  # 1.5 s of the 4 s stretch in Playing
    assert multiple_ball_players_ms(robots, state_intervals(changes, 20_000)) == {1: 0, 2: 0}
    changes = [(0, "set"), (1500, "playing"), (3000, "playing")]
    assert multiple_ball_players_ms(robots, state_intervals(changes, 20_000)) == {1: 2520, 2: 0}
    changes = [(0, "playing"), (1500, "ready"), (1600, "playing")]  # the break splits the stretch
    assert multiple_ball_players_ms(robots, state_intervals(changes, 20_000)) == {1: 2420, 2: 0}


def test_a_silent_robot_keeps_its_symbol_only_briefly():
    robots = {(1, 1): symbols((0, 6000, S.KICKING)), (1, 2): [(0, int(S.GOING_TO_BALL))]}
    assert multiple_ball_players_ms(robots, PLAYING_ALL, hold_ms=100) == {1: 0, 2: 0}
    assert multiple_ball_players_ms(robots, PLAYING_ALL, hold_ms=2000) == {1: 2000, 2: 0}


def test_playing_intervals_end_at_the_last_tick():
    changes = [(0, "ready"), (10_000, "set"), (12_000, "playing"), (15_000, "ready"), (25_000, "playing")]
    assert state_intervals(changes, 30_010) == [(12_000, 15_000), (25_000, 30_010)]


def test_budget_pro_rata():
    assert budget_used_fraction(540, 600.0, 1200) == pytest.approx(0.9)
    assert budget_used_fraction(30, 60.0, 1200) == pytest.approx(0.5)
    assert budget_used_fraction(30, 60.0, 600, game_s=600.0) == pytest.approx(0.5)


def test_kickoffs_and_their_whistles():
    plays = [{"kind": "kick_off", "team": 1, "sim_time": 0.0}, {"kind": "kick_in", "team": 2, "sim_time": 20.5},
             {"kind": "kick_off", "team": 2, "sim_time": 29.0}, {"kind": "kick_off", "team": 0, "sim_time": 50.25}]
    kickoffs = kickoff_times_ms(plays)
    assert kickoffs == [0, 29_000, 50_250]
    changes = [(0, "ready"), (10_000, "set"), (12_000, "playing"), (29_000, "ready"), (39_000, "set"),
               (41_000, "playing"), (50_250, "ready")]
    assert playing_starts_ms(kickoffs, changes) == [12_000, 41_000, None]  # the last never started


def test_contact_after_kickoff():
    kickoffs = [0, 29_000, 50_000]
    changes = [(0, "ready"), (12_000, "playing"), (29_000, "ready"), (41_000, "playing"),
               (50_000, "ready"), (55_000, "playing")]
    touches = [(0, None), (13_500, (1, 3)), (28_000, (2, 1)), (29_010, None),  # the ball placed
               (40_000, (1, 2)),  # before the whistle: not the kick-off's contact
               (43_000, (2, 4)),
               (50_010, None)]  # no touch after the third kick-off
    assert kickoff_contacts_s(kickoffs, changes, touches, 60_000) == [1.5, 2.0, None]


def _summary(seed: int, sim_s: float, penalties: list[str], set_plays: list[tuple[str, float]], goals: int,
             used: tuple[int, int], players: int = 5) -> dict:
    return {"seed": seed, "sim_seconds": sim_s, "score": [goals, 0], "real_time_factor": 1.0, "wall_seconds": sim_s,
            "robots": [{"team": t, "player": p} for t in (1, 2) for p in range(1, players + 1)],
            "gc": {"penalties": [{"team": 1, "player": 2, "penalty": kind} for kind in penalties],
                   "set_plays": [{"kind": kind, "team": 1, "sim_time": t} for kind, t in set_plays],
                   "goals": [{"team": 1} for _ in range(goals)], "message_budget_used": list(used)}}


def test_aggregate_rates_over_runs():
    log = LogRecords(states=[(0, "ready"), (10_000, "playing")], end_ms=300_000, touches=[(0, None)],
                     timing_windows=[{"BehaviourControl": [0.2, 0.4], "RoleProvider": [0.1, 0.1],
                                      "SelfLocator": [5.0, 5.0]}])
    first = _summary(1, 300.0, ["illegal_position_in_set", "player_pushing", "player_pushing"],
                     [("kick_off", 0.0), ("kick_in", 50.0), ("kick_off", 100.0)], 2, (120, 240))
    second = _summary(2, 300.0, ["illegal_position_in_set"] * 3 + ["leaving_the_field"] * 3,
                      [("kick_off", 0.0), ("kick_off", 150.0)], 1, (300, 30))
    runs = [run_figures(log, first, 0.5, 1200), run_figures(log, second, 0.5, 1200)]
    out = aggregate(runs, 1200)
    assert out["runs"] == 2 and out["sim_seconds"] == 600.0 and out["robot_seconds"] == 6000.0
    assert out["goals_per_10min"] == pytest.approx(3.0)
    assert out["penalties_per_robot_per_10min"] == pytest.approx(0.9)  # 9 over 10 robots x 600 s
    assert out["penalties_per_robot_per_10min_by_kind"] == {
        "illegal_position_in_set": pytest.approx(0.4), "leaving_the_field": pytest.approx(0.3),
        "player_pushing": pytest.approx(0.2)}
    assert out["kickoffs"] == 4
    assert out["illegal_position_in_set_per_kickoff"] == pytest.approx(1.0)
    # team 1: 420 used of 2 x 300 pro rata; team 2: 270; the worst run: 300 of 300
    assert out["budget_used_fraction"] == {"0.5": pytest.approx(0.7)}
    assert out["budget_used_fraction_worst_run"] == {"0.5": pytest.approx(1.0)}
    assert out["behaviour_ms_per_frame"] == pytest.approx(0.4)  # (0.3 + 0.5) / 2: SelfLocator is not behaviour
    assert out["playing_seconds"] == {"0.5": 580.0}
    assert out["goals_per_run"] == [2, 1] and out["seeds"] == [1, 2]
    assert out["penalties_by_kind"] == dict(Counter(illegal_position_in_set=4, leaving_the_field=3,
                                                    player_pushing=2))
    assert [row["budget_used_fraction"] for row in out["per_run"]] == [[0.4, 0.8], [1.0, 0.1]]


def test_parse_losses():
    assert parse_losses("0,0.3,0.5") == (0.0, 0.3, 0.5)
    with pytest.raises(ConfigError):
        parse_losses("0,1.5")
    with pytest.raises(ConfigError):
        parse_losses("half")


def test_a_short_real_run(tmp_path):
    duration = 40.0  # Ready (30 s) and Set (2 s) first
    params = BehaviourBenchParameters(players="1v1", duration_s=duration, seeds=1)
    out = bench_behaviour(params, run_dir=tmp_path)
    assert (tmp_path / "seed1_loss0" / "match.mcap").stat().st_size > 0
    assert (tmp_path / "seed1_loss0" / "summary.json").exists()
    assert out["runs"] == 1 and out["seeds"] == [1] and out["sim_seconds"] == pytest.approx(duration)
    assert out["goals_per_10min"] >= 0 and out["penalties_per_robot_per_10min"] >= 0
    assert set(out["penalties_per_robot_per_10min_by_kind"]) == set(out["penalties_by_kind"])
    assert out["kickoffs"] >= 1 and 0 <= out["illegal_position_in_set_per_kickoff"] <= 1
    assert 0 < out["playing_seconds"]["0"] < duration - 30.0
    assert 0 <= out["multiple_ball_players_fraction"]["0"] <= 1
    row = out["per_run"][0]
    assert out["budget_used_fraction"]["0"] == pytest.approx(max(row["budget_used"]) / duration, abs=1e-3)
    assert 0 < out["budget_used_fraction"]["0"]
    contact = out["ball_contact_after_kickoff_s_median"]
    assert contact is None or 0 <= contact < duration
    assert out["behaviour_frames"] > 1000  # two robots, a frame every 30 ms
    assert 0 < out["behaviour_ms_per_frame"] < out["behaviour_ms_p99"] + 1e-9
