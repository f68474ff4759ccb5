"""Walking benchmark: the walking engine driving the articulated Nao in DART.

Why: the engine's unit tests check the plan; whether the plan walks is a question for the
physics. Every trial here puts one Nao (``world_sim.dynamic_robot``, 2 ms substeps, seeded
sensor noise, the default DC-motor servos) in its standing posture, runs the engine once
per 10 ms tick with the robot's own sensor readings (joint angles, IMU, FSRs through
:class:`SensorAdapter`), sends its joint targets and per-joint stiffness to the servos and
measures the torso's motion in the field frame. Figures (:func:`measure_walking`):

* fastest stable forward speed: requests from 0.30 m/s up in 0.02 m/s steps (the
  forward limit raised to the request); a speed is stable when the robot walks the
  whole trial without falling and its measured speed is within 10 % of the request;
* sideways speed at 0.15 m/s asked, turn rate at 60 deg/s asked, an omni-directional
  request (all three measured in the robot frame, within 10 % each);
* stop: a stand request during a walk at 0.2 m/s is met with at most one step after
  the ones already committed to the preview, and the robot comes to rest upright;
* start: from standing straight into the fastest forward request without falling;
* ZMP tracking: RMS distance (mm; also per axis, x forward) between the reference ZMP and
  the ZMP measured by the noiseless FSRs (the mean of each tick's substeps, see
  ``world_sim.dynamic_robot``; placed by the planned feet, walking-engine frame) over a
  0.2 m/s walk, with and without sensor feedback;
* push: the sideways impulse (N*s, at the torso's CoM, towards the robot's left) that
  knocks over the 0.2 m/s walk: the smallest multiple of PUSH_STEP_NS at which fewer than
  half of PUSH_PHASES pushes survive 3 s, the pushes spread evenly over a gait cycle
  (from the start of a left single support), each with its own noise seed. Survival is
  not monotonic in the impulse (a push at one phase may survive 2 N*s and fall at 1.5),
  so a single trial per impulse, or a bisection, measures luck; with and without feedback.

Speeds, stop and start use the default parameters (walking.json: no ZMP/CoM sensor
feedback, no GyroTilt, heading control on). The ZMP and push comparisons use
:data:`FEEDBACK` on top of them ("with feedback": ZMP/CoM observer, roll damping, sideways
step adaptation, ankle strategy, re-phasing) against ``sensorControlRatio``, the
GyroTilt, step adaptation and ankle strategy gains, ``stepAdaptationInward`` and
``rephaseHoldTicks`` at 0 ("without").

Run: ``nice .venv/bin/python -m robot_agent.motion_engine.walk_bench [--quick]`` (prints
JSON to stdout, progress to stderr).
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from match_runtime.messages import Pose2D
from robot_agent.motion_engine import nao_model as nao
from robot_agent.motion_engine.parameters import load_walking
from robot_agent.motion_engine.pattern_generator import SINGLE
from robot_agent.motion_engine.walking_engine import SensorAdapter, WalkingEngine

TICK_S = 0.01
SUBSTEP_S = 0.002
SETTLE_S = 0.5  # standing before the first request
MEASURE_FROM_S = 3.0  # speeds are measured from this long after the request (start-up)
SPEED_TOLERANCE = 0.1  # measured within 10 % of the request
FORWARD_FROM_MPS = 0.30
FORWARD_STEP_MPS = 0.02
FORWARD_UP_TO_MPS = 0.50
SIDEWAYS_MPS = 0.15
TURN_RADPS = math.radians(60.0)
OMNI_SPEED = (0.1, 0.05, 0.5)
TRACKING_MPS = 0.2
PUSH_MAX_NS = 8.0
PUSH_STEP_NS = 0.25
PUSH_PHASES = 8  # pushes per impulse, spread over a gait cycle
PUSH_SURVIVE_S = 3.0
FEEDBACK_OFF: dict[str, Any] = {"sensorControlRatio": 0.0, "tiltControllerParams": [0.0, 0.0, 0.0],
                                "rollControllerParams": [0.0, 0.0, 0.0],
                                "stepAdaptationGain": 0.0, "stepAdaptationForwardGain": 0.0,
                                "stepAdaptationInward": 0.0, "ankleStrategyGain": 0.0,
                                "rephaseHoldTicks": 0}
# The feedback (DC motors, 0.2 m/s, seed 0; docs/notes.md has what was tried and left out):
# the ZMP/CoM observer at ratio 0.1 (0.2 falls within 9 s), roll damping 0.02 on the gyro's
# mean rate (0.05 lets most pushes of 1.25 N*s fall), sideways step adaptation 0.75 beyond
# the 0.02 m deadband whose landings may come 15 mm closer beside the support foot, the
# ankle strategy at 2.0 and re-phasing (hold at most 8 ticks at swing tick 16, 0.02 m
# beyond the deadband). Survivors of 8 pushes at 1.25 / 1.5 / 1.75 / 2.0 / 2.25 / 2.5 N*s:
# 8 / 7 / 6 / 6 / 3 / 3 (threshold 2.25; without feedback 1.5). Before the ankle strategy,
# the inward landings and re-phasing: 7 / 4 / 5 / 3 (threshold 2.0). The ankle strategy
# with the inward landings alone: 8 / 8 / 6 / 6 / 3; re-phasing alone 7 / 6 / 6 / 4 / 2.
# The pushes in the first 0.19 s of a left single support (outwards over the support foot)
# still fall from 1.75 N*s. The ZMP tracks about as well (RMS 48.8 mm against 47.3 mm).
FEEDBACK: dict[str, Any] = {"sensorControlRatio": 0.1, "rollControllerParams": [0.02, 0.0, 0.0],
                            "stepAdaptationGain": 0.75, "stepAdaptationInward": 0.015,
                            "ankleStrategyGain": 2.0, "rephaseHoldTicks": 8}


def _log(message: str) -> None:
    print(f"[walk_bench] {message}", file=sys.stderr, flush=True)


@dataclass
class Trial:
    """What one run recorded: per tick (time s, x m, y m, unwrapped heading rad), fall
    time, ZMP errors (measured - reference, m), and the step numbers of the engine's frames."""

    track: list[tuple[float, float, float, float]] = field(default_factory=list)
    fell_s: float | None = None
    zmp_errors_m: list[tuple[float, float]] = field(default_factory=list)  # (x, y) engine frame
    steps: list[int] = field(default_factory=list)
    standing: list[bool] = field(default_factory=list)
    steps_planned_at_stop: int | None = None

    def robot_frame_speed(self, start_s: float, end_s: float | None = None,
                          period_s: float = 0.0) -> tuple[float, float, float]:
        """The mean (vx, vy, vr) in the robot frame from ``start_s`` to the end (``end_s``).
        With ``period_s`` (a gait cycle) every span of one period that fits, starting at
        each tick, gives the constant speed of the arc between its two poses, and these are
        averaged; without, the span is the whole track (one arc). Why every start: while
        turning, the robot-frame speed of a point depends on where it is on the body
        (v + w x r), and the torso sways about the feet within a cycle; arcs that all start
        at one phase of the sway measure a point off the body's centre (at 0.5 rad/s a
        25 mm sway moves vx by 12 mm/s), averaged over every phase they measure its mean."""
        rows = [r for r in self.track if r[0] >= start_s and (end_s is None or r[0] <= end_s)]
        if len(rows) < 2:
            return (0.0, 0.0, 0.0)
        ticks = len(rows) - 1
        per = ticks
        if period_s > 0.0:
            dt = (rows[-1][0] - rows[0][0]) / ticks
            per = min(ticks, max(1, round(period_s / dt)))
        speeds = [_arc_speed(rows[i], rows[i + per]) for i in range(ticks - per + 1)]
        vx = float(np.mean([v[0] for v in speeds]))
        vy = float(np.mean([v[1] for v in speeds]))
        return (vx, vy, (rows[-1][3] - rows[0][3]) / (rows[-1][0] - rows[0][0]))


def _arc_speed(start, end) -> tuple[float, float]:
    """The constant robot-frame (vx, vy) that, with the turn between the two track rows
    (t, x, y, heading), moves the robot from ``start`` to ``end``."""
    (t0, x0, y0, h0), (t1, x1, y1, h1) = start, end
    span = t1 - t0
    c, s = math.cos(h0), math.sin(h0)
    dx, dy = c * (x1 - x0) + s * (y1 - y0), -s * (x1 - x0) + c * (y1 - y0)
    a = h1 - h0
    if abs(a) < 1e-6:
        return (dx / span, dy / span)
    # displacement = M (vx, vy) span, M = [[sin a, cos a - 1], [1 - cos a, sin a]] / a
    m = np.array([[math.sin(a), math.cos(a) - 1.0], [1.0 - math.cos(a), math.sin(a)]]) / a
    vx, vy = np.linalg.solve(m, np.array([dx, dy])) / span
    return (float(vx), float(vy))


def gait_cycle_s(overrides: dict[str, Any] | None = None) -> float:
    """stepDuration (a left and a right step): speeds are taken over whole cycles."""
    return load_walking(overrides=overrides or {}).step_duration


def run_trial(schedule, seconds: float, overrides: dict[str, Any] | None = None,
              seed: int = 0, push: tuple[float, float] | None = None,
              record_zmp_from_s: float | None = None, stop_at_s: float | None = None,
              push_phase_s: float | None = None) -> Trial:
    """One walk in DART. ``schedule``: (vx, vy, vr) requested from SETTLE_S on (``None``:
    stand). ``push``: (time s, impulse N*s to the robot's left); with ``push_phase_s``
    the push comes ``push_phase_s`` after the first tick of a left single support at or
    after that time. ``stop_at_s``: a stand request at that time. Stops early on a fall."""
    # world_sim is imported here: the engine package must not need DART.
    from world_sim.dynamic_robot import DynamicParams, DynamicWorld

    engine = WalkingEngine(load_walking(overrides=overrides or {}))
    world = DynamicWorld([(1, 1)], DynamicParams(substep_s=SUBSTEP_S), seed=seed)
    key = world.robot_keys()[0]
    names = nao.SENSOR_JOINT_NAMES
    world.reset_standing(key, Pose2D(0.0, 0.0, 0.0),
                         dict(zip(names, nao.to_names(engine.stand_joints(), names))))
    robot = world.robot(key)
    adapter = SensorAdapter(TICK_S)
    trial = Trial()
    heading = last = 0.0
    pushed = False
    push_due_s = None if push is None or push_phase_s is not None else push[0]
    for tick in range(round((SETTLE_S + seconds) / TICK_S)):
        t = tick * TICK_S
        if tick == round(SETTLE_S / TICK_S) and schedule is not None:
            engine.request_speed(*schedule)
        if stop_at_s is not None and tick == round(stop_at_s / TICK_S):
            trial.steps_planned_at_stop = engine.pattern.steps
            engine.request_stand()
        s = world.sensors(key)
        sensors = adapter(s.joint_angles_rad, names, s.accelerometer_mps2, s.gyro_radps,
                          s.fsr_left_kg, s.fsr_right_kg)
        frame = engine.tick(sensors)
        if (push_due_s is None and push is not None and t >= push[0] and frame.phase == SINGLE
                and frame.support == nao.LEFT and engine.pattern.current.swing_tick == 1):
            push_due_s = t + push_phase_s
        if push is not None and not pushed and push_due_s is not None and t >= push_due_s - 1e-9:
            c, sn = math.cos(heading), math.sin(heading)
            world.push(key, np.array([-sn * push[1], c * push[1], 0.0]))
            pushed = True
        world.set_targets(key, dict(zip(names, nao.to_names(frame.joints, names))))
        robot.set_stiffness(dict(zip(names, nao.to_names(frame.stiffness, names))))
        world.step(TICK_S)
        pose = robot.pose()
        heading += math.remainder(pose.theta_rad - last, 2.0 * math.pi)
        last = pose.theta_rad
        trial.track.append((t + TICK_S, pose.x_mm / 1000.0, pose.y_mm / 1000.0, heading))
        trial.steps.append(frame.step)
        trial.standing.append(frame.standing)
        if record_zmp_from_s is not None and t >= record_zmp_from_s and not frame.standing:
            truth = robot.truth()  # the FSRs without noise: the RNG stream stays the same
            zmp = engine._measured_zmp(engine.pattern.current, tuple(truth.fsr_left_kg),
                                       tuple(truth.fsr_right_kg))
            if zmp is not None:
                trial.zmp_errors_m.append((zmp[0] - frame.zmp_ref[0], zmp[1] - frame.zmp_ref[1]))
        if robot.fallen:
            trial.fell_s = t + TICK_S
            break
    return trial


def _within(measured: float, requested: float) -> bool:
    return abs(measured - requested) <= SPEED_TOLERANCE * abs(requested)


def fastest_forward(seconds: float, seed: int, overrides: dict[str, Any]
                    ) -> tuple[float, float, dict[float, dict[str, Any]]]:
    """(fastest stable request, its measured speed, every tried request's outcome)."""
    best_request, best_measured = 0.0, 0.0
    tried: dict[float, dict[str, Any]] = {}
    request = FORWARD_FROM_MPS
    cycle_s = gait_cycle_s(overrides)
    while request <= FORWARD_UP_TO_MPS + 1e-9:
        trial = run_trial((request, 0.0, 0.0), seconds,
                          {**overrides, "maxSpeedXForward": max(request, 0.35)}, seed)
        vx, vy, vr = trial.robot_frame_speed(SETTLE_S + MEASURE_FROM_S, period_s=cycle_s)
        ok = trial.fell_s is None and _within(vx, request)
        tried[round(request, 3)] = {"fell_s": trial.fell_s, "vx": vx, "vy": vy, "vr": vr}
        _log(f"forward {request:.2f} m/s: fell {trial.fell_s} vx {vx:.3f} vy {vy:.3f} "
             f"vr {vr:.3f} -> {'stable' if ok else 'not stable'}")
        if not ok:
            break
        best_request, best_measured = request, vx
        request += FORWARD_STEP_MPS
    return best_request, best_measured, tried


def most_survive(overrides: dict[str, Any], seed: int, push_s: float, impulse_ns: float,
                 phases: int = PUSH_PHASES) -> bool:
    """Whether at least half of ``phases`` pushed 0.2 m/s walks survive ``impulse_ns``
    (N*s, to the left) for PUSH_SURVIVE_S: pushed at ``phases`` even offsets over a gait
    cycle from the start of a left single support, each with its own noise seed (the
    trials stop once the answer is certain)."""
    survived = fell = 0
    for k in range(phases):
        trial = run_trial((TRACKING_MPS, 0.0, 0.0), push_s - SETTLE_S + 1.0 + PUSH_SURVIVE_S,
                          overrides, seed + k, push=(push_s, impulse_ns),
                          push_phase_s=gait_cycle_s(overrides) * k / phases)
        survived, fell = survived + (trial.fell_s is None), fell + (trial.fell_s is not None)
        if 2 * survived >= phases or 2 * fell > phases:
            break
    return 2 * survived >= phases


def push_threshold(overrides: dict[str, Any], seed: int, push_s: float,
                   phases: int = PUSH_PHASES) -> float:
    """The smallest sideways impulse (N*s, a multiple of PUSH_STEP_NS) at which fewer than
    half the pushes of :func:`most_survive` survive, scanning up from PUSH_STEP_NS
    (survival is not monotonic in the impulse, so no bisection); PUSH_MAX_NS if none."""
    impulse = PUSH_STEP_NS
    while impulse < PUSH_MAX_NS - 1e-9:
        survive = most_survive(overrides, seed, push_s, impulse, phases)
        _log(f"  push {impulse:.2f} N*s: {'most survive' if survive else 'most fall'}")
        if not survive:
            return impulse
        impulse += PUSH_STEP_NS
    return PUSH_MAX_NS


def _rms_mm(errors: list[tuple[float, float]], axis: int | None = None) -> float:
    """RMS of the ZMP error vectors' lengths (``axis`` 0 / 1: of their x / y), mm."""
    if not errors:
        return math.nan
    squares = np.square(np.asarray(errors))
    return 1000.0 * float(np.sqrt(np.mean(squares.sum(axis=1) if axis is None else squares[:, axis])))


def measure_walking(seed: int = 0, quick: bool = False) -> dict[str, float | bool]:
    """The walking figures (see the module doc); ``quick`` shortens every trial."""
    walk_s = 6.0 if quick else 30.0
    short_s = 6.0 if quick else 15.0
    result: dict[str, float | bool] = {}
    defaults: dict[str, Any] = {}  # walking.json as it is
    feedback = FEEDBACK
    no_feedback = {**FEEDBACK, **FEEDBACK_OFF}
    cycle_s = gait_cycle_s(defaults)

    best, measured, tried = fastest_forward(walk_s, seed, defaults)
    result["max_stable_forward_request_mps"] = best
    result["max_stable_forward_mps"] = measured
    first = tried[round(FORWARD_FROM_MPS, 3)]  # the 0.3 m/s walk
    result["walk_0_3_fell"] = first["fell_s"] is not None
    result["walk_0_3_mps"] = first["vx"]
    result["walk_0_3_heading_drift_degps"] = math.degrees(first["vr"])

    trial = run_trial((0.0, SIDEWAYS_MPS, 0.0), short_s, defaults, seed)
    _, vy, _ = trial.robot_frame_speed(SETTLE_S + MEASURE_FROM_S, period_s=cycle_s)
    result["sideways_mps"] = vy if trial.fell_s is None else 0.0
    _log(f"sideways: fell {trial.fell_s} vy {vy:.3f}")

    trial = run_trial((0.0, 0.0, TURN_RADPS), short_s, defaults, seed)
    _, _, vr = trial.robot_frame_speed(SETTLE_S + MEASURE_FROM_S, period_s=cycle_s)
    result["turn_degps"] = math.degrees(vr) if trial.fell_s is None else 0.0
    _log(f"turn: fell {trial.fell_s} vr {math.degrees(vr):.1f} deg/s")

    trial = run_trial(OMNI_SPEED, short_s, defaults, seed)
    omni = trial.robot_frame_speed(SETTLE_S + MEASURE_FROM_S, period_s=cycle_s)
    result["omni_vx_mps"], result["omni_vy_mps"], result["omni_vr_radps"] = omni
    result["omni_ok"] = trial.fell_s is None and all(
        _within(m, r) for m, r in zip(omni, OMNI_SPEED))
    _log(f"omni {OMNI_SPEED}: fell {trial.fell_s} measured {np.round(omni, 3).tolist()}")

    stop_s = SETTLE_S + 3.0
    trial = run_trial((TRACKING_MPS, 0.0, 0.0), 3.0 + 4.0, defaults, seed, stop_at_s=stop_s)
    planned = trial.steps_planned_at_stop or 0
    last_step = max(trial.steps) if trial.steps else 0
    rest_index = next((i for i in range(len(trial.standing))
                       if trial.track[i][0] > stop_s and trial.standing[i]), None)
    still = rest_index is not None and math.hypot(
        trial.track[-1][1] - trial.track[rest_index][1],
        trial.track[-1][2] - trial.track[rest_index][2]) < 0.01
    result["stop_steps_after_request"] = float(last_step - planned)
    result["stop_time_s"] = (trial.track[rest_index][0] - stop_s) if rest_index is not None else math.nan
    result["stop_within_one_step"] = (trial.fell_s is None and last_step - planned <= 1 and still)
    _log(f"stop: fell {trial.fell_s} steps after request {last_step - planned} "
         f"standing after {result['stop_time_s']:.2f} s, still {still}")

    trial = run_trial((max(best, FORWARD_FROM_MPS), 0.0, 0.0), 4.0,
                      {**defaults, "maxSpeedXForward": max(best, 0.35)}, seed)
    result["start_from_standing_ok"] = trial.fell_s is None
    _log(f"start from standing at {max(best, FORWARD_FROM_MPS):.2f} m/s: fell {trial.fell_s}")

    for name, overrides in (("feedback", feedback), ("no_feedback", no_feedback)):
        trial = run_trial((TRACKING_MPS, 0.0, 0.0), short_s, overrides, seed,
                          record_zmp_from_s=SETTLE_S + 1.5)
        result[f"zmp_rms_mm_{name}"] = _rms_mm(trial.zmp_errors_m)
        result[f"zmp_rms_x_mm_{name}"] = _rms_mm(trial.zmp_errors_m, 0)
        result[f"zmp_rms_y_mm_{name}"] = _rms_mm(trial.zmp_errors_m, 1)
        result[f"tracking_fell_{name}"] = trial.fell_s is not None
        _log(f"ZMP RMS {name}: {result[f'zmp_rms_mm_{name}']:.1f} mm, fell {trial.fell_s}")

    push_s = SETTLE_S + 3.0
    for name, overrides in (("feedback", feedback), ("no_feedback", no_feedback)):
        _log(f"push threshold, {name}")
        result[f"push_impulse_ns_{name}"] = push_threshold(overrides, seed, push_s)
    result["push_survival_ratio"] = (result["push_impulse_ns_feedback"]
                                     / result["push_impulse_ns_no_feedback"])
    return result


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    print(json.dumps(measure_walking(quick="--quick" in args), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
