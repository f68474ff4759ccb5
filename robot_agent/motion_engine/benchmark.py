"""Motion cycle cost: wall time per 10 ms tick of pattern generator + controller + IK.

Timing only (``time.perf_counter``); nothing in the engine reads a clock. The benchmark
walks a fixed omni-directional pattern (forward, sideways, turning, stop) through the
walking engine, once per repeat, and reports per-tick statistics in ms; the minimum over
repeats of the mean is the figure least disturbed by other load on the machine.

Run: ``python -m robot_agent.motion_engine.benchmark`` (prints JSON).
"""

from __future__ import annotations

import json
import statistics
import sys
import time

from robot_agent.motion_engine.walking_engine import WalkingEngine

# (seconds, vx m/s, vy m/s, vr rad/s): a fixed omni-directional pattern.
PATTERN = ((2.0, 0.3, 0.0, 0.0), (2.0, 0.0, 0.15, 0.0), (2.0, 0.0, 0.0, 1.0),
           (2.0, 0.2, 0.05, 0.5), (1.5, 0.0, 0.0, 0.0))


def _run_once(engine: WalkingEngine) -> list[float]:
    times = []
    clock = time.perf_counter
    for seconds, vx, vy, vr in PATTERN:
        if vx == vy == vr == 0.0:
            engine.request_stand()
        else:
            engine.request_speed(vx, vy, vr)
        for _ in range(round(seconds / engine.dt)):
            start = clock()
            engine.tick()
            times.append((clock() - start) * 1000.0)
    return times


def measure_motion_cycle(repeats: int = 3) -> dict[str, float]:
    """Per-tick wall time of the walking engine (ms): mean (best repeat), median, p99, max
    over all repeats, and the tick count."""
    means, all_times = [], []
    for _ in range(max(1, repeats)):
        engine = WalkingEngine()
        times = _run_once(engine)
        means.append(statistics.fmean(times))
        all_times.extend(times)
    all_times.sort()
    return {"motion_cycle_ms": min(means), "median_ms": statistics.median(all_times),
            "p99_ms": all_times[int(0.99 * (len(all_times) - 1))], "max_ms": all_times[-1],
            "ticks": float(len(all_times))}


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    repeats = int(args[0]) if args else 3
    print(json.dumps(measure_motion_cycle(repeats), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
