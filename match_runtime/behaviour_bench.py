"""``spl bench behaviour``: how the robots play, from lockstep matches of both teams' behaviour.

One supervised lockstep match (``spl match`` as it is, ``custom`` rules) per seed 1..N and
team-message loss level (both teams' links); each writes its MCAP log and summary JSON into
its run folder, and the figures come from those two afterwards. The metric functions take
plain decoded log records (sim ms, values) so that other tools (a sweep) compute the same
figures. Definitions:

* goals and penalties (by kind) per 10 min: the GC summary's ``goals`` and ``penalties``
  over the sim seconds of all runs (per robot: over robot-seconds of both teams);
* illegal position in Set per kick-off: those penalties over the kick-off set plays of the
  GC summary (a dropped ball, team 0, is a kick-off too);
* multiple ball players: per team, the Playing time (GC state ``playing`` in ``gc/answer``)
  in which two or more of its robots hold a ball-playing soccer symbol
  (``beliefs.soccer_symbol`` of the robot answers) at once, counting only the stretches of
  that which last ``multiple_min_s`` (2 s) or longer, over the Playing time; the figure is
  the higher team's (each team counted on its own, pooled over the runs of a loss level);
* budget used: a team's ``message_budget_used`` over the rule's budget pro rata for the
  match (``messages_per_team`` per 1200 s game), the higher team's, pooled over the runs;
* ball contact after a kick-off: from the kick-off's Playing whistle to the first change of
  the referee facts' ``last_touch`` to a robot (``gc/input``); a ball placement clears it,
  so the kick-off's first touch is a change (a robot that touched the ball before the
  whistle and again after it without anybody else in between is missed);
* behaviour cost: CPU ms per cognition frame of BehaviourControl, RoleProvider and
  TacticSymbolsProvider from the robots' ``RobotTimings``.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgspec
from msgspec import Struct
from rich.console import Console

from game_controller.profile import load_profile
from match_runtime import messages as m
from match_runtime.bench import run_match_to_end
from match_runtime.config import MOTION_TICK_MS, ConfigError, MatchConfig, parse_players
from match_runtime.keys import parse_robot_key
from match_runtime.localization_bench import mean, modeling_frame_ms, percentile
from match_runtime.progress import status_text
from match_runtime.recorder import iter_log, relative_topic
from teamcomm.team_message import SoccerSymbol

BEHAVIOUR_MODULES = ("BehaviourControl", "RoleProvider", "TacticSymbolsProvider")
BALL_PLAYING = frozenset({SoccerSymbol.GOING_TO_BALL, SoccerSymbol.DRIBBLING, SoccerSymbol.KICKING,
                          SoccerSymbol.PASSING})
SPL_GAME_S = 1200.0  # two halves of 600 s: the game the rule's team-message budget is for
TEN_MIN_S = 600.0
TEAMS = (1, 2)

Interval = tuple[int, int]  # [start, end) in sim ms


class BehaviourBenchParameters(Struct, frozen=True, forbid_unknown_fields=True):
    """What the bench runs and the thresholds its figures are defined by."""

    players: str = "5v5"
    duration_s: float = 600.0  # sim s per match
    seeds: int = 5  # seeds 1..seeds per loss level
    losses: tuple[float, ...] = (0.0,)  # team-message loss on every link of both teams
    rules: str = "custom"
    multiple_min_s: float = 2.0  # two ball players at once for this long or longer count
    symbol_hold_ms: int = 100  # a robot's soccer symbol holds this long after its last answer
    progress_every_s: float = 10.0

    def __post_init__(self) -> None:
        parse_players(self.players)
        if self.seeds < 1 or self.duration_s <= 0:
            raise ValueError("seeds must be >= 1 and duration_s > 0")
        if not self.losses or not all(0.0 <= loss <= 1.0 for loss in self.losses):
            raise ValueError(f"losses {self.losses} must be one or more values within 0..1")
        if self.multiple_min_s < 0 or self.symbol_hold_ms <= 0:
            raise ValueError("multiple_min_s must be >= 0 and symbol_hold_ms > 0")


def parse_losses(text: str) -> tuple[float, ...]:
    """``"0,0.3,0.5"`` -> (0.0, 0.3, 0.5)."""
    try:
        losses = tuple(float(part) for part in text.split(","))
    except ValueError:
        raise ConfigError(f"--loss {text!r}: expected loss levels P,... within 0..1, e.g. 0,0.5") from None
    if not all(0.0 <= loss <= 1.0 for loss in losses):
        raise ConfigError(f"--loss {text!r}: every loss level must be within 0..1")
    return losses


def loss_key(loss: float) -> str:
    """The JSON key of a loss level: ``0``, ``0.5``."""
    return f"{loss:g}"


# --------------------------------------------------------------------------- intervals
def merged(intervals: Iterable[Interval]) -> list[Interval]:
    """Sorted, empty ones dropped, overlapping and touching ones joined."""
    out: list[Interval] = []
    for start, end in sorted(intervals):
        if end <= start:
            continue
        if out and start <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], end))
        else:
            out.append((start, end))
    return out


def covered_by_at_least(interval_sets: Sequence[Iterable[Interval]], count: int) -> list[Interval]:
    """Where at least ``count`` of the sets cover the time (each set merged first)."""
    events = sorted((ms, step) for intervals in interval_sets for start, end in merged(intervals)
                    for ms, step in ((start, 1), (end, -1)))  # at one instant ends come first
    out, depth, opened = [], 0, None
    for ms, step in events:
        depth += step
        if depth >= count and opened is None:
            opened = ms
        elif depth < count and opened is not None:
            out.append((opened, ms))
            opened = None
    return merged(out)


def intersection(first: Iterable[Interval], second: Iterable[Interval]) -> list[Interval]:
    return covered_by_at_least([first, second], 2)


def lasting_ms(intervals: Iterable[Interval], min_ms: float = 0.0) -> int:
    """Total length of the (merged) intervals that last ``min_ms`` or longer each."""
    return sum(end - start for start, end in merged(intervals) if end - start >= min_ms)


def state_intervals(changes: Sequence[tuple[int, str]], end_ms: int, state: str = "playing") -> list[Interval]:
    """When the game controller's state was ``state``: ``changes`` are (sim ms, state) in
    time order, each holding until the next, the last until ``end_ms``."""
    stops = [ms for ms, _ in changes[1:]] + [end_ms]
    return merged((ms, stop) for (ms, name), stop in zip(changes, stops) if name == state)


def held_intervals(samples: Sequence[tuple[int, bool]], hold_ms: int) -> list[Interval]:
    """When a sampled flag was true: each sample (sim ms, flag) holds until the next one, at
    most ``hold_ms`` (a robot that stops answering does not keep its last flag)."""
    stops = [ms for ms, _ in samples[1:]] + [None]
    return merged((ms, ms + hold_ms if stop is None else min(stop, ms + hold_ms))
                  for (ms, flag), stop in zip(samples, stops) if flag)


# --------------------------------------------------------------------------- metrics (pure)
def multiple_ball_players_ms(symbols: Mapping[tuple[int, int], Sequence[tuple[int, int]]],
                             playing: Sequence[Interval], min_s: float = 2.0,
                             hold_ms: int = 100) -> dict[int, int]:
    """Per team, the Playing time (sim ms) in which two or more of its robots held a
    ball-playing soccer symbol at once, only the stretches of it lasting ``min_s`` or longer
    (a hand-over between two robots is brief; both playing the ball for long is the fault).
    ``symbols``: per (team, player) its (sim ms, SoccerSymbol) samples in time order."""
    out = {}
    for team in TEAMS:
        players = [held_intervals([(ms, symbol in BALL_PLAYING) for ms, symbol in samples], hold_ms)
                   for rid, samples in symbols.items() if rid[0] == team]
        out[team] = lasting_ms(intersection(covered_by_at_least(players, 2), playing), min_s * 1000)
    return out


def budget_used_fraction(used: int, sim_s: float, messages_per_team: int, game_s: float = SPL_GAME_S) -> float:
    """Team messages used over the budget pro rata for ``sim_s`` (``messages_per_team`` per
    ``game_s``)."""
    return used / (messages_per_team * sim_s / game_s)


def per_10min(count: float, seconds: float) -> float | None:
    """A count per 600 s of ``seconds`` (sim s, or robot-seconds for a rate per robot)."""
    return count * TEN_MIN_S / seconds if seconds > 0 else None


def kickoff_times_ms(set_plays: Iterable[Mapping[str, Any]]) -> list[int]:
    """Sim ms of the kick-off set plays of a GC summary's ``set_plays``."""
    return [round(play["sim_time"] * 1000) for play in set_plays if play["kind"] == "kick_off"]


def playing_starts_ms(kickoffs_ms: Sequence[int], changes: Sequence[tuple[int, str]]) -> list[int | None]:
    """Per kick-off the sim ms at which the game next entered Playing (the whistle), None
    when it did not before the next kick-off."""
    entries = [ms for (ms, state), before in zip(changes, [None, *changes]) if state == "playing"
               and (before is None or before[1] != "playing")]
    stops = list(kickoffs_ms[1:]) + [math.inf]
    return [next((ms for ms in entries if start <= ms < stop), None) for start, stop in zip(kickoffs_ms, stops)]


def first_contact_s(start_ms: int, touches: Sequence[tuple[int, tuple[int, int] | None]],
                    until_ms: float = math.inf) -> float | None:
    """Seconds from ``start_ms`` to the first change of the referee facts' last touch to a
    robot at or after it and before ``until_ms``; ``touches`` are the changes (sim ms,
    (team, player), or None after a ball placement) in time order."""
    return next(((ms - start_ms) / 1000 for ms, touch in touches
                 if start_ms <= ms < until_ms and touch is not None), None)


def kickoff_contacts_s(kickoffs_ms: Sequence[int], changes: Sequence[tuple[int, str]],
                       touches: Sequence[tuple[int, tuple[int, int] | None]], end_ms: int) -> list[float | None]:
    """Per kick-off that reached Playing the time to the first ball contact (None: none
    before the next kick-off or the end of the match)."""
    stops = list(kickoffs_ms[1:]) + [end_ms]
    return [first_contact_s(start, touches, stop)
            for start, stop in zip(playing_starts_ms(kickoffs_ms, changes), stops) if start is not None]


# --------------------------------------------------------------------------- the log
class _SymbolBeliefs(Struct):
    soccer_symbol: int = 0


class _Answer(Struct):
    beliefs: _SymbolBeliefs | None = None


class _GcState(Struct):
    state: str


class _Facts(Struct):
    last_touch: tuple[int, int] | None = None


class _GcInput(Struct):
    facts: _Facts


class _Timings(Struct):
    cognition_frames_ms: dict[str, list[float]] = {}


@dataclass
class LogRecords:
    """What the figures need of a match log: the GC's state changes, each robot's soccer
    symbols, the changes of the facts' last touch, the robots' cognition-frame timings."""

    states: list[tuple[int, str]] = field(default_factory=list)  # (sim ms, state) at each change
    end_ms: int = 0  # end of the last GC tick
    symbols: dict[tuple[int, int], list[tuple[int, int]]] = field(default_factory=dict)
    touches: list[tuple[int, tuple[int, int] | None]] = field(default_factory=list)
    timing_windows: list[dict[str, list[float]]] = field(default_factory=list)


def read_log(path: str | Path) -> LogRecords:
    """One pass over a match log, decoding only the fields the figures use."""
    out = LogRecords()
    decoders = {name: msgspec.json.Decoder(kind) for name, kind in
                (("answer", _Answer), ("timings", _Timings), ("gc/answer", _GcState), ("gc/input", _GcInput))}
    touch: tuple[int, int] | None = None
    for channel, message in iter_log(path):
        topic = relative_topic(channel.topic)
        ms = message.log_time // 1_000_000
        robot = parse_robot_key(topic)
        if robot is not None and robot[2] == "answer":
            beliefs = decoders["answer"].decode(message.data).beliefs
            if beliefs is not None:
                out.symbols.setdefault(robot[:2], []).append((ms, beliefs.soccer_symbol))
        elif robot is not None and robot[2] == "timings":
            out.timing_windows.append(decoders["timings"].decode(message.data).cognition_frames_ms)
        elif topic == "gc/answer":
            state = decoders["gc/answer"].decode(message.data).state
            if not out.states or out.states[-1][1] != state:
                out.states.append((ms, state))
            out.end_ms = max(out.end_ms, ms + MOTION_TICK_MS)
        elif topic == "gc/input":
            last = decoders["gc/input"].decode(message.data).facts.last_touch
            if last != touch or not out.touches:
                out.touches.append((ms, last))
                touch = last
    return out


# --------------------------------------------------------------------------- one run
@dataclass
class RunFigures:
    """The counts of one match that the bench's figures are made of."""

    seed: int
    loss: float
    sim_s: float
    robots: int
    score: tuple[int, int]
    goals: int
    penalties: Counter
    kickoffs: int
    contacts_s: list[float | None]  # per kick-off that reached Playing
    playing_ms: int
    multiple_ms: dict[int, int]  # per team
    budget_used: tuple[int, int]
    budget_fraction: tuple[float, float]
    behaviour_frames_ms: list[float]
    real_time_factor: float
    wall_s: float

    def record(self) -> dict[str, Any]:
        """The run's row of the per-run table."""
        return {
            "seed": self.seed, "loss": self.loss, "sim_seconds": self.sim_s, "score": list(self.score),
            "goals": self.goals, "penalties": sum(self.penalties.values()),
            "penalties_by_kind": dict(sorted(self.penalties.items())), "kickoffs": self.kickoffs,
            "contact_after_kickoff_s": [_rounded(t) for t in self.contacts_s],
            "playing_seconds": self.playing_ms / 1000,
            "multiple_ball_players_seconds": [self.multiple_ms[t] / 1000 for t in TEAMS],
            "multiple_ball_players_fraction": _rounded(_fraction(max(self.multiple_ms.values()), self.playing_ms), 4),
            "budget_used": list(self.budget_used),
            "budget_used_fraction": [_rounded(f) for f in self.budget_fraction],
            "behaviour_ms_per_frame": _rounded(mean(self.behaviour_frames_ms), 4),
            "real_time_factor": self.real_time_factor, "wall_seconds": self.wall_s,
        }


def run_figures(log: LogRecords, summary: Mapping[str, Any], loss: float, messages_per_team: int,
                params: BehaviourBenchParameters = BehaviourBenchParameters()) -> RunFigures:
    """A run's counts from its log records and its summary JSON."""
    gc = summary["gc"]
    sim_s = float(summary["sim_seconds"])
    kickoffs = kickoff_times_ms(gc["set_plays"])
    playing = state_intervals(log.states, log.end_ms)
    used = (int(gc["message_budget_used"][0]), int(gc["message_budget_used"][1]))
    return RunFigures(
        seed=int(summary["seed"]), loss=loss, sim_s=sim_s, robots=len(summary["robots"]),
        score=(int(summary["score"][0]), int(summary["score"][1])), goals=len(gc["goals"]),
        penalties=Counter(p["penalty"] for p in gc["penalties"]), kickoffs=len(kickoffs),
        contacts_s=kickoff_contacts_s(kickoffs, log.states, log.touches, log.end_ms),
        playing_ms=lasting_ms(playing),
        multiple_ms=multiple_ball_players_ms(log.symbols, playing, params.multiple_min_s, params.symbol_hold_ms),
        budget_used=used,
        budget_fraction=tuple(budget_used_fraction(u, sim_s, messages_per_team) for u in used),
        behaviour_frames_ms=modeling_frame_ms(log.timing_windows, BEHAVIOUR_MODULES),
        real_time_factor=round(float(summary["real_time_factor"]), 3),
        wall_s=round(float(summary["wall_seconds"]), 1))


# --------------------------------------------------------------------------- over the runs
def _rounded(value: float | None, digits: int = 3) -> float | None:
    return None if value is None else round(value, digits)


def _fraction(part: float, whole: float) -> float | None:
    return part / whole if whole > 0 else None


def aggregate(runs: Sequence[RunFigures], messages_per_team: int) -> dict[str, Any]:
    """The bench's figures over the runs, the per-loss ones per loss level, then the counts."""
    sim_s = sum(r.sim_s for r in runs)
    robot_s = sum(r.robots * r.sim_s for r in runs)
    penalties = sum((r.penalties for r in runs), Counter())
    kickoffs = sum(r.kickoffs for r in runs)
    contacts = [t for r in runs for t in r.contacts_s]
    frames = [ms for r in runs for ms in r.behaviour_frames_ms]
    losses = sorted({r.loss for r in runs})
    multiple, multiple_by_team, budget, budget_worst, playing_s = {}, {}, {}, {}, {}
    for loss in losses:
        level = [r for r in runs if r.loss == loss]
        playing_ms = sum(r.playing_ms for r in level)
        by_team = [_fraction(sum(r.multiple_ms[t] for r in level), playing_ms) for t in TEAMS]
        key = loss_key(loss)
        multiple_by_team[key] = [_rounded(f, 4) for f in by_team]
        multiple[key] = None if None in by_team else _rounded(max(by_team), 4)
        budget[key] = _rounded(max(budget_used_fraction(sum(r.budget_used[i] for r in level),
                                                        sum(r.sim_s for r in level), messages_per_team)
                                   for i in range(len(TEAMS))))
        budget_worst[key] = _rounded(max(f for r in level for f in r.budget_fraction))
        playing_s[key] = playing_ms / 1000
    return {
        "goals_per_10min": _rounded(per_10min(sum(r.goals for r in runs), sim_s)),
        "penalties_per_robot_per_10min": _rounded(per_10min(sum(penalties.values()), robot_s), 4),
        "penalties_per_robot_per_10min_by_kind": {kind: _rounded(per_10min(count, robot_s), 4)
                                                  for kind, count in sorted(penalties.items())},
        "illegal_position_in_set_per_kickoff": _rounded(_fraction(penalties["illegal_position_in_set"], kickoffs), 4),
        "multiple_ball_players_fraction": multiple,
        "multiple_ball_players_fraction_by_team": multiple_by_team,
        "budget_used_fraction": budget,
        "budget_used_fraction_worst_run": budget_worst,
        "ball_contact_after_kickoff_s_median": _rounded(percentile([t for t in contacts if t is not None], 50)),
        "behaviour_ms_per_frame": _rounded(mean(frames), 4),
        "behaviour_ms_p99": _rounded(percentile(frames, 99), 4),
        "runs": len(runs),
        "sim_seconds": round(sim_s, 3),
        "playing_seconds": playing_s,
        "robot_seconds": round(robot_s, 3),
        "goals": sum(r.goals for r in runs),
        "goals_per_run": [r.goals for r in runs],
        "penalties": sum(penalties.values()),
        "penalties_by_kind": dict(sorted(penalties.items())),
        "kickoffs": kickoffs,
        "kickoffs_without_contact": sum(1 for t in contacts if t is None),
        "behaviour_frames": len(frames),
        "behaviour_modules": list(BEHAVIOUR_MODULES),
        "messages_per_team": messages_per_team,
        "seeds": sorted({r.seed for r in runs}),
        "losses": losses,
        "per_run": [r.record() for r in runs],
    }


# --------------------------------------------------------------------------- the bench
def run_match(params: BehaviourBenchParameters, seed: int, loss: float, run_dir: Path, label: str,
              console: Console) -> RunFigures:
    """One lockstep match into ``run_dir`` (log and summary), progress on ``console``; its
    figures."""
    config = MatchConfig(match_id=f"behav{os.getpid()}s{seed}l{round(loss * 1000)}",
                         players=parse_players(params.players), duration_s=params.duration_s, seed=seed,
                         mode="lockstep", loss=loss, rules=params.rules, log_path=str(run_dir / "match.mcap"),
                         summary_json=str(run_dir / "summary.json"))
    printed = {"next_ms": 0}

    def on_status(status: m.MatchStatus) -> None:
        if status.sim_time_ms >= printed["next_ms"] or status.finished:
            console.print(f"{label}: {status_text(status)}", soft_wrap=True)
            printed["next_ms"] = status.sim_time_ms + round(params.progress_every_s * 1000)

    summary, _usage = run_match_to_end(config, run_dir, on_status)
    return run_figures(read_log(config.log_path), summary, loss, load_profile(params.rules).messages_per_team,
                       params)


def bench_behaviour(params: BehaviourBenchParameters, run_dir: Path | None = None,
                    console: Console | None = None) -> dict[str, Any]:
    """Run a match per loss level and seed (log and summary kept in
    ``run_dir/seed<N>_loss<P>/`` when given, else in a temporary folder removed after each
    run); the figures, the counts and the per-run table."""
    console = console or Console(stderr=True, highlight=False)
    started = time.monotonic()
    plan = [(loss, seed) for loss in params.losses for seed in range(1, params.seeds + 1)]
    runs = []
    for index, (loss, seed) in enumerate(plan):
        label = f"behaviour bench run {index + 1}/{len(plan)} ({params.players}, seed {seed}, loss {loss:g})"
        if run_dir is None:
            with tempfile.TemporaryDirectory(prefix="spl-bench-behaviour-") as tmp:
                runs.append(run_match(params, seed, loss, Path(tmp), label, console))
        else:
            runs.append(run_match(params, seed, loss, run_dir / f"seed{seed}_loss{loss:g}", label, console))
    out = aggregate(runs, load_profile(params.rules).messages_per_team)
    out.update(parameters=msgspec.to_builtins(params), wall_seconds=round(time.monotonic() - started, 1))
    return out
