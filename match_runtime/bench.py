"""``spl bench match``: a headless lockstep match as fast as it goes, with its costs.

CPU seconds and peak memory per process come from the kernel's rusage of each child
when it is reaped (``os.wait4``), so they are exact and cost nothing while running.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Callable

from match_runtime import messages as m
from match_runtime.config import MatchConfig, parse_players
from match_runtime.launcher import EXIT_OK, MatchSupervisor


def run_match_to_end(config: MatchConfig, run_dir: Path,
                     on_status: Callable[[m.MatchStatus], None] | None = None) -> tuple[dict, dict]:
    """Run a supervised match (its ``summary_json`` set) to its end: its summary and each
    process's CPU and memory use; a match that fails raises."""
    supervisor = MatchSupervisor(config, run_dir, on_status=on_status)
    try:
        supervisor.start()
        code = supervisor.wait()
    finally:
        supervisor.close()
    if code != EXIT_OK:
        raise RuntimeError(f"benchmark match failed with exit code {code}: {supervisor.events}")
    return json.loads(Path(config.summary_json).read_text()), supervisor.process_usage()


def bench_match(players: str, duration_s: float, seed: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="spl-bench-") as tmp:
        run_dir = Path(tmp)
        config = MatchConfig(match_id=f"bench{seed}", players=parse_players(players), duration_s=duration_s,
                             seed=seed, mode="lockstep", log_path=str(run_dir / "bench.mcap"),
                             summary_json=str(run_dir / "summary.json"))
        summary, usage = run_match_to_end(config, run_dir)
    robots = {name: u for name, u in usage.items() if name.startswith("robot_")}
    cpu = {name: round(u["cpu_seconds"], 3) for name, u in usage.items()}
    cpu["robots_total"] = round(sum(u["cpu_seconds"] for u in robots.values()), 3)
    return {
        "players": players,
        "sim_seconds": summary["sim_seconds"],
        "wall_seconds": round(summary["wall_seconds"], 3),
        "real_time_factor": round(summary["real_time_factor"], 3),
        "cpu_seconds": cpu,
        "cpu_seconds_per_sim_second": round(sum(u["cpu_seconds"] for u in usage.values()) / summary["sim_seconds"], 3),
        "peak_rss_mb": round(max(u["peak_rss_mb"] for u in usage.values()), 1),
        "peak_rss_mb_per_process": {name: round(u["peak_rss_mb"], 1) for name, u in usage.items()},
        "peak_rss_mb_sum": round(sum(u["peak_rss_mb"] for u in usage.values()), 1),
        "lagging": sum(r["lagging"] for r in summary["robots"]),
    }


def write_result(result: dict, path: Path | None) -> None:
    text = json.dumps(result, indent=2)
    print(text)
    if path is not None:
        path.write_text(text + "\n")
