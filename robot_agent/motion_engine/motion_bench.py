"""``spl bench motion``: the motion issue's figures on the articulated Nao in DART.

It joins three measurements, each of which can run on its own:

- walking (``walk_bench.measure_walking``): fastest stable forward speed, sideways and turn
  speed measured, ZMP tracking with and without sensor feedback, push survival ratio;
- kick and stand-up (``kick_standup_bench.measure_kick_and_standup``): ball distance and
  angle error of the front and side kick, stand-up success from front and back;
- motion cycle cost (``benchmark.measure_motion_cycle``): wall time per 10 ms tick of
  pattern generator + controller + IK.

Everything but the cycle cost is simulated and deterministic given the seed. ``quick``
shortens every trial (a smoke run, not the figures of docs/benchmarks.md).
"""

from __future__ import annotations

import sys
import time

# The keys the checks read, in the order they are printed.
MOTION_KEYS = ("max_stable_forward_mps", "sideways_mps", "turn_degps", "zmp_rms_mm_feedback",
               "zmp_rms_mm_no_feedback", "push_survival_ratio", "kick_distance_m_mean",
               "kick_angle_error_deg_mean", "standup_success_front", "standup_success_back",
               "motion_cycle_ms")


def bench_motion(seed: int = 0, quick: bool = False, kicks: int = 20,
                 standups: int = 10) -> dict[str, float | bool]:
    """All motion figures; the issue's keys first, then the details of each part."""
    from robot_agent.motion_engine.benchmark import measure_motion_cycle
    from robot_agent.motion_engine.kick_standup_bench import measure_kick_and_standup
    from robot_agent.motion_engine.walk_bench import measure_walking

    started = time.perf_counter()
    parts: dict[str, float | bool] = {}
    print("bench motion: walking ...", file=sys.stderr, flush=True)
    parts.update(measure_walking(seed=seed, quick=quick))
    print("bench motion: kick and stand-up ...", file=sys.stderr, flush=True)
    if quick:
        kicks, standups = min(kicks, 2), min(standups, 1)
    parts.update(measure_kick_and_standup(seed=seed, kicks=kicks, standups=standups))
    print("bench motion: motion cycle cost ...", file=sys.stderr, flush=True)
    cycle = measure_motion_cycle(repeats=1 if quick else 3)
    parts["motion_cycle_ms"] = cycle["motion_cycle_ms"]
    parts["motion_cycle_p99_ms"] = cycle["p99_ms"]
    missing = [key for key in MOTION_KEYS if key not in parts]
    if missing:
        raise RuntimeError(f"bench motion: the measurements did not report {missing}")
    result: dict[str, float | bool] = {key: parts[key] for key in MOTION_KEYS}
    result.update({key: value for key, value in parts.items() if key not in result})
    result["seed"] = seed
    result["quick"] = quick
    result["wall_s"] = round(time.perf_counter() - started, 1)
    return result
