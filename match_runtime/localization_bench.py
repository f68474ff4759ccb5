"""``spl bench localization``: how well the robots know where they are, in lockstep matches.

A long 5v5 lockstep match (the world's odometry slip on, the mercy rule off, put back into
Playing after each goal) in phases: the pose error every sim second, the team ball at loss
0.3, then teleport, return (penalty) and mirrored-belief trials interleaved over the robots,
then cooperative rounds (a robot without field features teleported by the ball, which is
placed in the view of a localized teammate that stays where it is; with and without team
messages). Recovered means under 300 mm and 10 deg within the trial's window. More trials
than one match's team-message budget holds go into further matches (seed + 1, ...).
Penalties and placements come from the game controller's decisions; a trial whose robot
the referee penalizes or places is void and run again. The modeling cost per cognition
frame comes from the ``RobotTimings`` in the match log. The definitions, as the figures'
acceptance criteria: docs/benchmarks.md, "Localization".
"""

from __future__ import annotations

import json
import math
import tempfile
import threading
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgspec
import numpy as np
from msgspec import Struct
from rich.console import Console

from game_controller.decisions import GcDecision
from match_runtime import codec
from match_runtime import messages as m
from match_runtime.config import MOTION_TICK_MS
from match_runtime.field import FIELD, FieldDimensions
from match_runtime.keys import KeySpace, parse_robot_key
from match_runtime.recorder import read_messages
from match_runtime.scenario import ScenarioMatch
from match_runtime.transport import decoding_handler
from robot_agent.geometry import wrap_angle

MODELING_MODULES = ("SelfLocator", "BallModelProvider", "RobotMapProvider", "TeamRobotMapProvider",
                    "TeammatesBallProvider", "TeamBallModelProvider", "TeammateDataProvider")
KINDS = ("teleport", "return", "cooperative", "cooperative_no_messages", "symmetry")
RETURN_PENALTY = "request_for_pickup"  # a removal penalty that does not lengthen the team's next ones
BENCH_STREAM = 0x10CA  # the bench's entry in its generator's seed sequence
MAX_MATCH_S = 1000.0  # sim s; the team-message budget (1200 at 0.95 per s) lasts about 1260 s
TICKS_PER_S = 1000 // MOTION_TICK_MS
RE_ENTRY_WAIT_S = 2.0  # a return trial whose robot is not placed back this long after the unpenalize is void


class BenchParameters(Struct, frozen=True, forbid_unknown_fields=True):
    """What the bench runs and the thresholds its figures are defined by."""

    players: str = "5v5"
    perception: str = "oracle"
    pose_phase_s: float = 120.0  # sim s of Playing sampled for the pose error
    team_ball_phase_s: float = 60.0
    team_ball_loss: float = 0.3
    teleport_trials: int = 40
    return_trials: int = 20
    cooperative_trials: int = 20  # with messages; as many without
    symmetry_trials: int = 20
    recovered_mm: float = 300.0
    recovered_deg: float = 10.0
    teleport_window_s: float = 5.0
    return_window_s: float = 5.0
    cooperative_window_s: float = 10.0
    symmetry_window_s: float = 10.0
    penalized_s: float = 3.0  # return trials: removed this long before the unpenalize
    ball_seen_ms: int = 500  # team ball: someone of the team saw the ball this recently
    trials_per_team: int = 2  # trials running at once per team (phase 3)
    cooldown_s: float = 2.0  # a robot rests this long between its trials
    clearance_mm: float = 500.0  # placed robots keep this far from the others
    cooperative_ball_x_mm: float = 3000.0  # the ball of a cooperative round: |x|, |y| within
    cooperative_ball_y_mm: float = 2000.0
    cooperative_distance_mm: tuple[float, float] = (1000.0, 3000.0)
    helper_distance_mm: tuple[float, float] = (1000.0, 2000.0)  # the ball ahead of the helper
    facing_spread_rad: float = 0.35  # placed robots face the ball within this
    check_every_ticks: int = 10  # stepping and sampling interval of the trials
    progress_every_s: float = 10.0

    def __post_init__(self) -> None:
        for name in ("teleport_trials", "return_trials", "cooperative_trials", "symmetry_trials"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0")
        if self.pose_phase_s < 0 or self.team_ball_phase_s < 0:
            raise ValueError("phase lengths must be >= 0")
        if self.perception not in ("oracle", "vision"):
            raise ValueError(f"perception {self.perception!r} is not oracle or vision")
        if self.trials_per_team < 1 or self.check_every_ticks < 1:
            raise ValueError("trials_per_team and check_every_ticks must be >= 1")

    @classmethod
    def for_trials(cls, teleport_trials: int, **fields: Any) -> BenchParameters:
        """``teleport_trials`` and half as many of every other kind (40 : 20 by default)."""
        others = max(1, round(teleport_trials / 2)) if teleport_trials else 0
        return cls(teleport_trials=teleport_trials, return_trials=others, cooperative_trials=others,
                   symmetry_trials=others, **fields)


# --------------------------------------------------------------------------- metrics (pure)
def pose_error(belief: m.Pose2D, truth: m.Pose2D) -> tuple[float, float]:
    """Position error (mm) and absolute heading error (rad, the difference wrapped first)."""
    return (math.hypot(belief.x_mm - truth.x_mm, belief.y_mm - truth.y_mm),
            abs(wrap_angle(belief.theta_rad - truth.theta_rad)))


def is_recovered(error_mm: float, error_rad: float, recovered_mm: float, recovered_deg: float) -> bool:
    return error_mm < recovered_mm and error_rad < math.radians(recovered_deg)


def recovery_time_s(samples: Iterable[tuple[float, float, float]], start_s: float, window_s: float,
                    recovered_mm: float, recovered_deg: float) -> float | None:
    """Seconds from ``start_s`` to the first sample (sim s, error mm, error rad) at or after
    it and within ``window_s`` whose errors are under both thresholds; None if none is."""
    for t_s, error_mm, error_rad in samples:
        if start_s <= t_s <= start_s + window_s and is_recovered(error_mm, error_rad, recovered_mm,
                                                                  recovered_deg):
            return t_s - start_s
    return None


def mean(values: Sequence[float]) -> float | None:
    return float(np.mean(values)) if len(values) else None


def percentile(values: Sequence[float], q: float) -> float | None:
    """The q-th percentile (linear interpolation), None for no values."""
    return float(np.percentile(values, q)) if len(values) else None


def trial_figures(recovery_s: Sequence[float | None]) -> tuple[int, int, float | None, float | None]:
    """Trials, recovered, recovered fraction and p95 of the recovered trials' times (s)."""
    times = [t for t in recovery_s if t is not None]
    trials = len(recovery_s)
    return trials, len(times), (len(times) / trials if trials else None), percentile(times, 95)


def team_ball_seen(team_beliefs: Iterable[m.RobotBeliefs], seen_ms: int) -> bool:
    """Whether at least one robot of the team saw the ball within the last ``seen_ms``."""
    return any(0 <= beliefs.ball_age_ms <= seen_ms for beliefs in team_beliefs)


def team_ball_errors(beliefs: Mapping[tuple[int, int], m.RobotBeliefs], ball_mm: tuple[float, float],
                     seen_ms: int) -> tuple[list[float], int]:
    """One team-ball sample: the errors (mm) of every robot of a team that has seen the ball
    recently, and how many of those robots had no team ball."""
    errors, missing = [], 0
    for team in sorted({rid[0] for rid in beliefs}):
        mates = [b for rid, b in sorted(beliefs.items()) if rid[0] == team]
        if not team_ball_seen(mates, seen_ms):
            continue
        for b in mates:
            if b.team_ball_field_mm is None:
                missing += 1
            else:
                errors.append(math.hypot(b.team_ball_field_mm[0] - ball_mm[0],
                                         b.team_ball_field_mm[1] - ball_mm[1]))
    return errors, missing


def modeling_frame_ms(frames_ms: Iterable[Mapping[str, Sequence[float]]],
                      modules: Sequence[str] = MODELING_MODULES) -> list[float]:
    """Per cognition frame the summed ms of ``modules`` (those present), from the
    ``RobotTimings.cognition_frames_ms`` of every window."""
    sums: list[float] = []
    for window in frames_ms:
        present = [window[name] for name in modules if name in window]
        if present:
            sums.extend(float(sum(frame)) for frame in zip(*present))
    return sums


# --------------------------------------------------------------------------- placements
def random_field_pose(rng: np.random.Generator, avoid: Sequence[tuple[float, float]], clearance_mm: float,
                      field: FieldDimensions = FIELD, tries: int = 200) -> m.Pose2D:
    """x, y uniform inside the field lines and theta uniform, at least ``clearance_mm`` from
    every point of ``avoid`` (rejection sampling: uniform over the free part)."""
    for _ in range(tries):
        x = rng.uniform(-field.half_length_mm, field.half_length_mm)
        y = rng.uniform(-field.half_width_mm, field.half_width_mm)
        theta = rng.uniform(-math.pi, math.pi)
        if all(math.hypot(x - ax, y - ay) >= clearance_mm for ax, ay in avoid):
            return m.Pose2D(x, y, theta)
    raise RuntimeError(f"no free pose {clearance_mm} mm from {len(avoid)} points in {tries} tries")


def pose_near(rng: np.random.Generator, target: tuple[float, float], distance_mm: tuple[float, float],
              avoid: Sequence[tuple[float, float]], clearance_mm: float, facing_spread_rad: float,
              field: FieldDimensions = FIELD, margin_mm: float = 300.0, tries: int = 200) -> m.Pose2D | None:
    """A pose ``distance_mm`` (range) from ``target`` facing it within ``facing_spread_rad``,
    inside the field lines by ``margin_mm``, outside the penalty areas (a crowded one is an
    illegal position) and ``clearance_mm`` from every point of ``avoid``; None if none found."""
    for _ in range(tries):
        distance, bearing = rng.uniform(*distance_mm), rng.uniform(-math.pi, math.pi)
        x, y = target[0] + distance * math.cos(bearing), target[1] + distance * math.sin(bearing)
        if (abs(x) > field.half_length_mm - margin_mm or abs(y) > field.half_width_mm - margin_mm
                or field.penalty_area_side(x, y) != 0
                or any(math.hypot(x - ax, y - ay) < clearance_mm for ax, ay in avoid)):
            continue
        facing = math.atan2(target[1] - y, target[0] - x) + rng.uniform(-facing_spread_rad, facing_spread_rad)
        return m.Pose2D(x, y, wrap_angle(facing))
    return None


# --------------------------------------------------------------------------- one match
@dataclass
class Trial:
    kind: str
    team: int
    player: int
    window_s: float
    start_s: float | None = None  # the teleport, the re-entry or the mirror (sim s)
    recovery_s: float | None = None
    done: bool = False
    void: str | None = None
    samples: list[tuple[float, float, float]] = field(default_factory=list)
    unpenalize_at_s: float | None = None  # return trials
    unpenalized: bool = False
    partner: tuple[int, int] | None = None  # cooperative: the teammate placed by the ball
    teammate_saw_ball: bool = False  # cooperative: some teammate saw the ball during the window
    saw_ball: bool = False  # cooperative: the robot itself saw it
    localized_at_start: bool = True  # under the thresholds when the trial started

    @property
    def rid(self) -> tuple[int, int]:
        return (self.team, self.player)

    def record(self) -> dict[str, Any]:
        out = {"kind": self.kind, "robot": f"{self.team}.{self.player}", "start_s": self.start_s,
               "recovery_s": None if self.recovery_s is None else round(self.recovery_s, 3),
               "localized_at_start": self.localized_at_start}
        if self.samples:  # how far off the intervention put the belief
            out.update(first_error_mm=round(self.samples[0][1], 1),
                       first_error_deg=round(math.degrees(self.samples[0][2]), 1))
        if self.void:
            out["void"] = self.void
        if self.kind.startswith("cooperative"):
            out.update(helper=f"{self.partner[0]}.{self.partner[1]}", teammate_saw_ball=self.teammate_saw_ball,
                       saw_ball=self.saw_ball)
        return out


class GcDecisionFeed:
    """The game controller's decisions as it publishes them in its answers (one answer per
    tick; a re-sent answer is counted once)."""

    def __init__(self, match: ScenarioMatch) -> None:
        self._lock = threading.Lock()
        self._pending: list[GcDecision] = []
        self._last_tick = -1
        self.drops = codec.DropCounter()
        keys = KeySpace(match.config.match_id)
        self._subscriber = match.supervisor.session.declare_subscriber(
            keys.gc_answer, decoding_handler(codec.GC_ANSWER, self.drops, self._on_answer))

    def _on_answer(self, _key: str, answer: m.GcAnswer) -> None:
        with self._lock:
            if answer.tick > self._last_tick:
                self._last_tick = answer.tick
                self._pending.extend(answer.decisions)

    def take(self) -> list[GcDecision]:
        with self._lock:
            taken, self._pending = self._pending, []
        return taken

    def close(self) -> None:
        self._subscriber.undeclare()


@dataclass
class Figures:
    """Every sample and trial of the bench, over all its matches."""

    pose_mm: list[float] = field(default_factory=list)
    pose_rad: list[float] = field(default_factory=list)
    pose_outliers: list[dict[str, Any]] = field(default_factory=list)  # samples not localized
    team_ball_mm: list[float] = field(default_factory=list)
    team_ball_missing: int = 0
    trials: list[Trial] = field(default_factory=list)
    modeling_ms: list[float] = field(default_factory=list)
    modeling_modules: set[str] = field(default_factory=set)
    timing_windows: int = 0
    matches: list[dict[str, Any]] = field(default_factory=list)

    def counted(self, kind: str) -> list[Trial]:
        return [t for t in self.trials if t.kind == kind and t.done and t.void is None]

    def recovery_times(self, kind: str) -> list[float | None]:
        return [t.recovery_s for t in self.counted(kind)]


def _bench_profile(run_dir: Path) -> str:
    """The ``custom`` rules without the mercy rule (a long match must not end early)."""
    path = run_dir / "bench_rules.json"
    path.write_text(json.dumps({"extends": "custom", "name": "localization bench",
                                "mercy_rule_score_difference": 0}))
    return str(path)


class MatchRun:
    """One lockstep match of the bench: phases, trials and their samples."""

    def __init__(self, run_dir: Path, params: BenchParameters, seed: int, figures: Figures,
                 console: Console, duration_s: float) -> None:
        self.p = params
        self.seed = seed
        self.figures = figures
        self.console = console
        self.rng = np.random.default_rng([seed, BENCH_STREAM])
        run_dir.mkdir(parents=True, exist_ok=True)
        self.match = ScenarioMatch(run_dir, params.players, seed=seed, perception=params.perception,
                                   duration_s=duration_s, rules=_bench_profile(run_dir))
        self.gc = GcDecisionFeed(self.match)
        self.robots = self.match.config.robots()
        self.penalized: set[tuple[int, int]] = set()
        self.busy: dict[tuple[int, int], Trial] = {}
        self.rest_until_s: dict[tuple[int, int], float] = {}
        self.state: m.WorldState = self.match.state()
        self.replayed = 0  # times the bench put the game back into Playing
        self.voided: list[str] = []  # kinds of voided trials, to run again
        self._next_progress_s = 0.0
        self.phase = "start"

    # ------------------------------------------------------------------ stepping
    @property
    def now_s(self) -> float:
        return self.state.truth.sim_time_ms / 1000

    def advance(self, ticks: int | None = None) -> None:
        """Step, read the state and the game controller's decisions, keep the game in
        Playing, sample the running trials."""
        self.match.step(ticks or self.p.check_every_ticks)
        self.state = self.match.state()
        for decision in self.gc.take():
            self._note(decision)
        if self.state.game_state != "playing" and self.phase != "start":
            self.match.set_game_state("playing")
            self.replayed += 1
        for trial in list(self.busy.values()):
            self._sample(trial)
        if self.now_s >= self._next_progress_s:
            self.console.print(self.progress_line(), soft_wrap=True)
            self._next_progress_s = self.now_s + self.p.progress_every_s

    def _note(self, decision: GcDecision) -> None:
        rid = (decision.team, decision.player)
        if decision.kind == "penalty":
            self.penalized.add(rid)
        elif decision.kind == "unpenalize":
            self.penalized.discard(rid)
        trial = self.busy.get(rid)
        if trial is None or decision.kind not in ("penalty", "unpenalize", "placement"):
            return
        if trial.kind == "return" and decision.source == "manual" and decision.kind in ("penalty", "unpenalize"):
            return  # the trial's own penalty and its end
        if trial.kind == "return" and decision.kind == "placement":
            if decision.reason.startswith("removed for") and not trial.unpenalized:
                return
            if decision.reason.startswith("returned after") and trial.unpenalized and trial.start_s is None:
                trial.start_s = decision.sim_time_ms / 1000  # the re-entry
                return
        self._end(trial, void=f"{decision.kind} by the game controller: {decision.reason}")

    def robot_truth(self) -> dict[tuple[int, int], m.RobotTruth]:
        return {(r.team, r.player): r for r in self.state.truth.robots}

    def beliefs(self) -> dict[tuple[int, int], m.RobotBeliefs]:
        out = {}
        for name, beliefs in self.state.beliefs.items():
            team, player = (int(part) for part in name.split("."))
            out[(team, player)] = beliefs
        return out

    def error_of(self, rid: tuple[int, int]) -> tuple[float, float] | None:
        beliefs = self.state.beliefs.get(f"{rid[0]}.{rid[1]}")
        truth = self.robot_truth().get(rid)
        if beliefs is None or truth is None:
            return None
        return pose_error(beliefs.pose_field, truth.pose_field)

    def sampled_robots(self) -> list[tuple[int, int]]:
        """Robots that answer and are neither penalized nor fallen."""
        return [rid for rid, truth in self.robot_truth().items()
                if truth.active and not truth.fallen and rid not in self.penalized]

    def localized(self, rid: tuple[int, int]) -> bool:
        error = self.error_of(rid)
        return error is not None and is_recovered(*error, self.p.recovered_mm, self.p.recovered_deg)

    def candidates(self, team: int) -> list[tuple[int, int]]:
        """The team's robots a trial may start on now (in Playing, free, rested, neither
        penalized nor fallen) in random order, the localized ones first (a robot that stays
        lost must not stall the bench; its trials say so)."""
        if self.state.game_state != "playing":
            return []
        sampled = set(self.sampled_robots())
        free = [rid for rid in self.robots if rid[0] == team and rid in sampled and rid not in self.busy
                and self.rest_until_s.get(rid, 0.0) <= self.now_s]
        free = [free[i] for i in self.rng.permutation(len(free))]
        return sorted(free, key=lambda rid: not self.localized(rid))

    def every_second(self, seconds: float, sample) -> None:
        """Step to each full sim second and call ``sample()`` there when the game is in
        Playing, until it has been called for ``seconds`` seconds."""
        sampled = 0
        while sampled < seconds:
            self.advance(TICKS_PER_S - self.state.truth.tick % TICKS_PER_S)
            if self.state.game_state == "playing":
                sample()
                sampled += 1

    # ------------------------------------------------------------------ phases
    def kick_off(self) -> None:
        """Ready from the touchlines, Set, then Playing (the robots know where they start)."""
        self.match.set_game_state("ready")
        while self.state.game_state != "playing":
            self.advance()
        self.phase = "playing"

    def pose_phase(self) -> None:
        self.phase = "pose"
        self.every_second(self.p.pose_phase_s, self._sample_pose)

    def _sample_pose(self) -> None:
        for rid in self.sampled_robots():
            error = self.error_of(rid)
            if error is not None:
                self.figures.pose_mm.append(error[0])
                self.figures.pose_rad.append(error[1])
                if not is_recovered(*error, self.p.recovered_mm, self.p.recovered_deg):
                    self.figures.pose_outliers.append({
                        "sim_s": round(self.now_s, 2), "robot": f"{rid[0]}.{rid[1]}",
                        "error_mm": round(error[0], 1), "error_deg": round(math.degrees(error[1]), 1)})

    def team_ball_phase(self) -> None:
        self.phase = "team_ball"
        self.match.set_channel(loss=self.p.team_ball_loss)
        self.every_second(self.p.team_ball_phase_s, self._sample_team_ball)
        self.match.control(m.ChannelChange(reset=True))

    def _sample_team_ball(self) -> None:
        active = {rid for rid, truth in self.robot_truth().items() if truth.active}
        beliefs = {rid: b for rid, b in self.beliefs().items() if rid in active}
        ball = self.state.truth.ball_field_mm
        errors, missing = team_ball_errors(beliefs, (ball.x, ball.y), self.p.ball_seen_ms)
        self.figures.team_ball_mm.extend(errors)
        self.figures.team_ball_missing += missing

    def trial_phase(self, counts: Mapping[str, int], cap_s: float) -> None:
        """Teleport, return and symmetry trials in a random interleaving, as robots free up."""
        self.phase = "trials"
        queue = [kind for kind in ("teleport", "return", "symmetry") for _ in range(counts.get(kind, 0))]
        queue = [queue[i] for i in self.rng.permutation(len(queue))]
        end_s = self.now_s + cap_s
        while (queue and self.now_s < end_s) or self.busy:
            if self.now_s < end_s:
                for team in (1, 2):
                    running = sum(1 for rid in self.busy if rid[0] == team)
                    free = self.candidates(team)
                    while queue and free and running < self.p.trials_per_team:
                        rid = free.pop(0)
                        kind = next((k for k in queue if k != "symmetry" or self.localized(rid)), None)
                        if kind is None:  # a lost belief mirrored is no symmetry trial
                            break
                        queue.remove(kind)
                        self._start(kind, rid)
                        running += 1
            self.advance()
            queue.extend(self.voided)
            self.voided.clear()
        self._not_run(queue)

    def cooperative_phase(self, rounds: int, cap_s: float) -> None:
        """Rounds by one ball until each cooperative kind has ``rounds`` counted trials."""
        self.phase = "cooperative"
        end_s = self.now_s + cap_s
        number = 0
        need = {"cooperative": rounds, "cooperative_no_messages": rounds}
        while any(need.values()) and self.now_s < end_s:
            silent_team = 1 + number % 2
            kinds = {team: "cooperative_no_messages" if team == silent_team else "cooperative" for team in (1, 2)}
            trials = self._cooperative_round({t: k for t, k in kinds.items() if need[k] > 0}, silent_team)
            if trials is None:
                self.advance()
                continue
            number += 1
            while any(not t.done for t in trials):
                self.advance()
            for trial in trials:
                if trial.void is None:
                    need[trial.kind] -= 1
            self.voided.clear()  # the rounds run until each kind has its trials
            self.match.control(m.ChannelChange(reset=True, team=silent_team))
        self._not_run([kind for kind, left in need.items() for _ in range(left)])

    # ------------------------------------------------------------------ trials
    def _start(self, kind: str, rid: tuple[int, int]) -> Trial:
        windows = {"teleport": self.p.teleport_window_s, "return": self.p.return_window_s,
                   "symmetry": self.p.symmetry_window_s}
        trial = Trial(kind, *rid, window_s=windows[kind], localized_at_start=self.localized(rid))
        if kind == "teleport":
            pose = random_field_pose(self.rng, self._occupied(exclude={rid}), self.p.clearance_mm)
            self.match.teleport(*rid, pose.x_mm, pose.y_mm, pose.theta_rad)
            trial.start_s = self.now_s
        elif kind == "return":
            self.match.penalize(*rid, RETURN_PENALTY)
            trial.unpenalize_at_s = self.now_s + self.p.penalized_s
        else:
            self.match.mirror_belief(*rid)
            trial.start_s = self.now_s
        self.busy[rid] = trial
        self.figures.trials.append(trial)
        return trial

    def _cooperative_round(self, kinds: Mapping[int, str], silent_team: int) -> list[Trial] | None:
        """Per team of ``kinds`` with two candidates, a trial robot and a helper (the better
        localized, left where it is): the ball is placed in the view of a helper whose team
        talks, the trial robots are teleported near it; None when no team has two candidates
        or no placement fits."""
        chosen: dict[int, tuple[tuple[int, int], tuple[int, int]]] = {}
        for team in kinds:
            free = self.candidates(team)
            if len(free) >= 2:
                chosen[team] = (free[1], free[0])
        if not chosen:
            return None
        moved = {robot for robot, _ in chosen.values()}
        talking = [helper for team, (_, helper) in chosen.items() if team != silent_team]
        helper = talking[0] if talking else None
        ball = self._ball_spot_ahead_of(helper, self._occupied(exclude=moved | {helper}, ball=False))
        if ball is None:
            return None
        avoid = self._occupied(exclude=moved, ball=False) + [ball]
        scene: dict[tuple[int, int], tuple[float, float, float]] = {}
        for robot, _ in chosen.values():
            pose = pose_near(self.rng, ball, self.p.cooperative_distance_mm, avoid, self.p.clearance_mm,
                             self.p.facing_spread_rad)
            if pose is None:
                return None
            scene[robot] = (pose.x_mm, pose.y_mm, pose.theta_rad)
            avoid.append((pose.x_mm, pose.y_mm))
        if silent_team in chosen:
            self.match.control(m.ChannelChange(loss=1.0, team=silent_team))
        trials = []
        for team, (robot, helper) in chosen.items():
            self.match.set_field_features(*robot, False)
            trial = Trial(kinds[team], *robot, window_s=self.p.cooperative_window_s, partner=helper,
                          localized_at_start=self.localized(robot))
            trials.append(trial)
        self.match.place_scene(scene, ball)
        for trial in trials:
            trial.start_s = self.now_s
            self.busy[trial.rid] = trial
            self.figures.trials.append(trial)
        return trials

    def _ball_spot_ahead_of(self, helper: tuple[int, int] | None, avoid: list[tuple[float, float]],
                            tries: int = 200) -> tuple[float, float] | None:
        """A ball spot ``helper_distance_mm`` ahead of the helper (within the placement
        spread of its heading; anywhere without a helper), inside the cooperative ball area
        and clear of ``avoid`` (the other robots)."""
        p = self.p
        truth = self.robot_truth()[helper].pose_field if helper is not None else None
        for _ in range(tries):
            if truth is None:
                x = self.rng.uniform(-p.cooperative_ball_x_mm, p.cooperative_ball_x_mm)
                y = self.rng.uniform(-p.cooperative_ball_y_mm, p.cooperative_ball_y_mm)
            else:
                distance = self.rng.uniform(*p.helper_distance_mm)
                bearing = truth.theta_rad + self.rng.uniform(-p.facing_spread_rad, p.facing_spread_rad)
                x = truth.x_mm + distance * math.cos(bearing)
                y = truth.y_mm + distance * math.sin(bearing)
            if (abs(x) <= p.cooperative_ball_x_mm and abs(y) <= p.cooperative_ball_y_mm
                    and all(math.hypot(x - ax, y - ay) >= p.clearance_mm for ax, ay in avoid)):
                return (x, y)
        return None

    def _sample(self, trial: Trial) -> None:
        if trial.done:
            return
        if trial.kind == "return" and not trial.unpenalized and self.now_s >= trial.unpenalize_at_s:
            self.match.unpenalize(*trial.rid)
            trial.unpenalized = True
        if trial.start_s is None:
            if trial.unpenalized and self.now_s >= trial.unpenalize_at_s + RE_ENTRY_WAIT_S:
                self._end(trial, void="not placed back after the unpenalize")
            return
        if trial.kind.startswith("cooperative"):
            for rid, beliefs in self.beliefs().items():
                if rid[0] == trial.team and 0 <= beliefs.ball_age_ms <= self.p.ball_seen_ms:
                    trial.saw_ball |= rid == trial.rid
                    trial.teammate_saw_ball |= rid != trial.rid
        error = self.error_of(trial.rid)
        if error is None:
            return
        trial.samples.append((self.now_s, *error))
        if trial.kind == "symmetry" and len(trial.samples) == 1 and is_recovered(
                *error, self.p.recovered_mm, self.p.recovered_deg):
            self._end(trial, void="the belief was not mirrored")
            return
        trial.recovery_s = recovery_time_s(trial.samples, trial.start_s, trial.window_s,
                                           self.p.recovered_mm, self.p.recovered_deg)
        if trial.recovery_s is not None or self.now_s >= trial.start_s + trial.window_s:
            self._end(trial)

    def _end(self, trial: Trial, void: str | None = None) -> None:
        trial.done, trial.void = True, void
        if void is not None:
            trial.recovery_s = None
        self.busy.pop(trial.rid, None)
        self.rest_until_s[trial.rid] = self.now_s + self.p.cooldown_s
        if void is not None:
            self.voided.append(trial.kind)
        if trial.kind.startswith("cooperative"):
            self.match.set_field_features(*trial.rid, True)
        if trial.kind == "return" and not trial.unpenalized and trial.rid in self.penalized:
            self.match.unpenalize(*trial.rid)  # void while removed: bring it back

    def _not_run(self, kinds: Sequence[str]) -> None:
        for kind in kinds:
            self.figures.matches[-1]["not_run"][kind] = self.figures.matches[-1]["not_run"].get(kind, 0) + 1

    def _occupied(self, exclude: set[tuple[int, int]], ball: bool = True) -> list[tuple[float, float]]:
        points = [(r.pose_field.x_mm, r.pose_field.y_mm) for rid, r in self.robot_truth().items()
                  if rid not in exclude]
        if ball:
            points.append((self.state.truth.ball_field_mm.x, self.state.truth.ball_field_mm.y))
        return points

    # ------------------------------------------------------------------ end
    def progress_line(self) -> str:
        f = self.figures
        parts = [f"sim {self.now_s:6.1f} s", f"{self.phase:<11}", f"score {self.state.score[0]}:{self.state.score[1]}"]
        if f.pose_mm:
            parts.append(f"pose {mean(f.pose_mm):.0f} mm {math.degrees(mean(f.pose_rad)):.1f} deg")
        if f.team_ball_mm:
            parts.append(f"team ball {mean(f.team_ball_mm):.0f} mm")
        for kind in KINDS:
            trials, recovered, _, _ = trial_figures(f.recovery_times(kind))
            if trials:
                parts.append(f"{kind} {recovered}/{trials}")
        return "  ".join(parts)

    def finish(self) -> None:
        """End the match and read the module timings from its log."""
        self.gc.close()
        self.match.finish("localization bench done")
        windows = [payload.get("cognition_frames_ms", {}) for topic, _ms, payload
                   in read_messages(self.match.config.log_path, "/timings")
                   if (parsed := parse_robot_key(topic)) is not None and parsed[2] == "timings"]
        self.figures.timing_windows += len(windows)
        self.figures.modeling_ms.extend(modeling_frame_ms(windows))
        self.figures.modeling_modules.update(name for w in windows for name in w if name in MODELING_MODULES)
        self.figures.matches[-1].update(sim_seconds=self.now_s, replayed_to_playing=self.replayed,
                                        score=list(self.state.score))

    def close(self) -> None:
        self.match.close()


# --------------------------------------------------------------------------- the bench
def match_plan(params: BenchParameters) -> list[dict[str, Any]]:
    """The trials of each match (and its sim-time caps): as many matches as the team-message
    budget needs, the pose and team-ball phases in the first."""
    c_cost = {"teleport": params.teleport_window_s + params.cooldown_s,
              "return": params.penalized_s + params.return_window_s + params.cooldown_s + 1.0,
              "symmetry": params.symmetry_window_s + params.cooldown_s}
    round_cost = (params.cooperative_window_s + params.cooldown_s + 1.0) * 1.5  # voids and waits
    left = {"teleport": params.teleport_trials, "return": params.return_trials,
            "symmetry": params.symmetry_trials, "cooperative": params.cooperative_trials}
    plan = []
    while not plan or any(left.values()):
        fixed = 30.0 + (params.pose_phase_s + params.team_ball_phase_s if not plan else 0.0)
        budget = MAX_MATCH_S - fixed
        take = {kind: 0 for kind in left}
        while any(left.values()):  # one of each kind per turn, while it fits
            added = False
            for kind in left:
                cost = round_cost if kind == "cooperative" else c_cost[kind] / (2 * params.trials_per_team)
                if left[kind] and cost <= budget:
                    take[kind] += 1
                    left[kind] -= 1
                    budget -= cost
                    added = True
            if not added:
                break
        if not any(take.values()) and any(left.values()):
            raise ValueError(f"a trial does not fit a match of {MAX_MATCH_S} sim s: {left}")
        trials_cap = 30.0 + sum(take[k] * c_cost[k] for k in c_cost) / (2 * params.trials_per_team)
        cooperative_cap = 30.0 + take["cooperative"] * round_cost
        plan.append({"trials": take, "trials_cap_s": trials_cap, "cooperative_cap_s": cooperative_cap,
                     "duration_s": fixed + trials_cap + cooperative_cap + 30.0})
    return plan


def bench_localization(params: BenchParameters, seed: int, run_dir: Path | None = None,
                       console: Console | None = None) -> dict[str, Any]:
    """Run the bench's matches; the figures, counts, seeds and per-trial records."""
    console = console or Console(stderr=True, highlight=False)
    figures = Figures()
    started = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="spl-bench-loc-") as tmp:
        base = Path(run_dir or tmp)
        for index, plan in enumerate(match_plan(params)):
            match_seed = seed + index
            figures.matches.append({"seed": match_seed, "trials": plan["trials"], "not_run": {}})
            console.print(f"localization bench: match {index + 1} ({params.players}, seed {match_seed}, "
                          f"{params.perception}): starting", soft_wrap=True)
            run = MatchRun(base / f"match{index}", params, match_seed, figures, console, plan["duration_s"])
            try:
                run.kick_off()
                if index == 0:
                    run.pose_phase()
                    run.team_ball_phase()
                run.trial_phase(plan["trials"], plan["trials_cap_s"])
                run.cooperative_phase(plan["trials"]["cooperative"], plan["cooperative_cap_s"])
                run.finish()
            finally:
                run.close()
            console.print(run.progress_line(), soft_wrap=True)
    return result(figures, params, seed, time.monotonic() - started)


def _rounded(value: float | None, digits: int = 3) -> float | None:
    return None if value is None else round(value, digits)


def result(figures: Figures, params: BenchParameters, seed: int, wall_s: float) -> dict[str, Any]:
    """The JSON of the bench: the figures first, then what they are made of."""
    out: dict[str, Any] = {
        "pose_error_mm_mean": _rounded(mean(figures.pose_mm), 1),
        "pose_error_mm_p95": _rounded(percentile(figures.pose_mm, 95), 1),
        "pose_error_deg_mean": _rounded(None if not figures.pose_rad else math.degrees(mean(figures.pose_rad)), 2),
    }
    names = {"teleport": ("teleport", "recovered"), "return": ("return", "recovered"),
             "cooperative": ("cooperative", "recovered"),
             "cooperative_no_messages": ("cooperative", "recovered"), "symmetry": ("symmetry", "corrected")}
    for kind, (prefix, verb) in names.items():
        suffix = "_no_messages" if kind == "cooperative_no_messages" else ""
        trials, recovered, fraction, p95 = trial_figures(figures.recovery_times(kind))
        out[f"{prefix}_trials{suffix}"] = trials
        out[f"{prefix}_{verb}{suffix}"] = recovered
        out[f"{prefix}_{verb}_fraction{suffix}"] = _rounded(fraction)
        out[f"{prefix}_recovery_s_p95{suffix}"] = _rounded(p95)
        out[f"{prefix}_recovery_s{suffix}"] = [_rounded(t) for t in figures.recovery_times(kind)]
    out.update({
        "team_ball_error_mm_mean_loss30": _rounded(mean(figures.team_ball_mm), 1),
        "team_ball_samples": len(figures.team_ball_mm),
        "team_ball_missing": figures.team_ball_missing,
        "modeling_ms_per_frame": _rounded(mean(figures.modeling_ms), 4),
        "modeling_ms_p99": _rounded(percentile(figures.modeling_ms, 99), 4),
        "modeling_frames": len(figures.modeling_ms),
        "modeling_modules": sorted(figures.modeling_modules),
        "timing_windows": figures.timing_windows,
        "pose_samples": len(figures.pose_mm),
        "pose_outliers": figures.pose_outliers,
        "seed": seed,
        "matches": figures.matches,
        "voided": {kind: sum(1 for t in figures.trials if t.kind == kind and t.void) for kind in KINDS},
        "started_lost": {kind: sum(1 for t in figures.counted(kind) if not t.localized_at_start) for kind in KINDS},
        "trials": [t.record() for t in figures.trials],
        "parameters": msgspec.to_builtins(params),
        "wall_seconds": round(wall_s, 1),
    })
    return out
