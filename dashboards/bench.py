"""Lockstep benchmark: a headless match with the live view attached vs without.

``bench_view_overhead(players, duration)`` runs the same seeded lockstep match
alternately without and with ``spl view`` (started by the supervisor as ``spl match``
does), optionally with a headless Chromium showing the view (``browser=True``: the
meshcat page rendering at its redraw rate, as a user would have it), and compares the
real-time factors the world measured (sim seconds per wall second from the first tick).
Goal: with the view at least 90 % as fast as without (``ratio`` >= 0.9).

    .venv/bin/python -c "from dashboards.bench import bench_view_overhead as b; print(b('1v1', 20))"
"""

from __future__ import annotations

import json
import statistics
import tempfile
import threading
import time
from pathlib import Path

from match_runtime.config import MatchConfig, parse_players
from match_runtime.launcher import EXIT_OK, MatchSupervisor

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-quic",
                 "--no-first-run", "--disable-component-update", "--disable-sync"]


def _browser_cpu_seconds(profile: str) -> float:
    """CPU seconds of the Chromium processes of this profile (all of its helper processes)."""
    import psutil

    found: dict[int, psutil.Process] = {}
    for proc in psutil.process_iter(["cmdline"]):
        try:
            if any(profile in part for part in proc.info["cmdline"] or ()):
                found[proc.pid] = proc
                found.update((child.pid, child) for child in proc.children(recursive=True))
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            continue
    total = 0.0
    for proc in found.values():
        try:
            times = proc.cpu_times()
            total += times.user + times.system
        except (psutil.NoSuchProcess, psutil.AccessDenied):
            continue
    return total


def _browser_thread(url_file: Path, stop: threading.Event, ready: threading.Event, errors: list,
                    usage: dict | None = None, fps: float | None = None) -> None:
    try:
        from playwright.sync_api import sync_playwright

        deadline = time.monotonic() + 60
        while not (url_file.exists() and url_file.read_text().strip()):
            if time.monotonic() > deadline or stop.is_set():
                raise TimeoutError("the view did not write its URL")
            time.sleep(0.05)
        with sync_playwright() as playwright, tempfile.TemporaryDirectory(prefix="spl-bench-chromium-") as profile:
            context = playwright.chromium.launch_persistent_context(
                profile, executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS,
                viewport={"width": 1280, "height": 800})
            page = context.new_page()
            page.goto(url_file.read_text().strip() + (f"?fps={fps:g}" if fps else ""))
            page.wait_for_function("window.sceneBatches > 0", timeout=30000)
            ready.set()
            start = _browser_cpu_seconds(profile)
            while not stop.wait(0.2):
                pass
            if usage is not None:
                usage["browser_cpu_seconds"] = round(_browser_cpu_seconds(profile) - start, 3)
                usage["scene_batches"] = page.evaluate("window.sceneBatches")
            context.close()
    except Exception as error:  # reported in the result
        errors.append(f"{type(error).__name__}: {error}")
        ready.set()


def run_once(players: str, duration_s: float, seed: int, view: bool, browser: bool = False,
             fps: float | None = None) -> dict:
    with tempfile.TemporaryDirectory(prefix="spl-bench-view-") as tmp:
        run_dir = Path(tmp)
        config = MatchConfig(match_id=f"benchview{seed}{int(view)}{int(browser)}", players=parse_players(players),
                             duration_s=duration_s, seed=seed, mode="lockstep",
                             log_path=str(run_dir / "bench.mcap"), summary_json=str(run_dir / "summary.json"))
        supervisor = MatchSupervisor(config, run_dir, view=view)
        stop, ready, errors, usage_browser = threading.Event(), threading.Event(), [], {}
        watcher = None
        try:
            supervisor.start()
            if view and browser:
                watcher = threading.Thread(target=_browser_thread,
                                           args=(supervisor.view_url_file, stop, ready, errors, usage_browser, fps),
                                           daemon=True)
                watcher.start()
            code = supervisor.wait()
        finally:
            stop.set()
            if watcher is not None:
                watcher.join(timeout=30)
            supervisor.close()
        if code != EXIT_OK:
            raise RuntimeError(f"benchmark match failed with exit code {code}: {supervisor.events}")
        summary = json.loads(Path(config.summary_json).read_text())
        usage = supervisor.process_usage()
    return {"real_time_factor": summary["real_time_factor"], "wall_seconds": summary["wall_seconds"],
            "view_cpu_seconds": round(usage.get("view", {}).get("cpu_seconds", 0.0), 3),
            "match_cpu_seconds": round(sum(u["cpu_seconds"] for name, u in usage.items() if name != "view"), 3),
            "lagging": sum(r["lagging"] for r in summary["robots"]), "browser_errors": errors, **usage_browser}


def bench_view_overhead(players: str = "1v1", duration: float = 20.0, *, repeats: int = 3, seed: int = 1,
                        browser: bool = False, fps: float | None = None) -> dict:
    """Median real-time factor without and with the live view; ``ratio`` = with / without.

    ``browser``: a headless Chromium shows the view (``fps``: the redraw rate it asks for,
    default the view's 10). Without a GPU it renders in software: about 60 ms of CPU per
    redraw for meshcat's viewer even with an empty scene, which on a 2-core machine is
    the browser's cost, not the match's view process's."""
    without, with_view = [], []
    for _ in range(repeats):  # alternate, so drift of the machine's load hits both alike
        without.append(run_once(players, duration, seed, view=False))
        with_view.append(run_once(players, duration, seed, view=True, browser=browser, fps=fps))
    rtf_without = statistics.median(r["real_time_factor"] for r in without)
    rtf_with = statistics.median(r["real_time_factor"] for r in with_view)
    cpu_without = statistics.median(r["match_cpu_seconds"] for r in without)
    cpu_with = statistics.median(r["match_cpu_seconds"] + r["view_cpu_seconds"] for r in with_view)
    return {
        "players": players, "sim_seconds": duration, "repeats": repeats, "browser": browser, "fps": fps,
        "rtf_without_view": round(rtf_without, 3), "rtf_with_view": round(rtf_with, 3),
        "ratio": round(rtf_with / rtf_without, 3) if rtf_without else None,
        "goal_ratio": 0.9,
        # CPU seconds of every process (view included) per run: on a machine shared with
        # other work the wall-clock ratio is noisy; this one is not (its inverse bounds the
        # slow-down of a CPU-bound match)
        "cpu_seconds_without_view": cpu_without, "cpu_seconds_with_view": round(cpu_with, 3),
        "cpu_ratio": round(cpu_without / cpu_with, 3) if cpu_with else None,
        "runs_without": without, "runs_with": with_view,
    }


if __name__ == "__main__":
    import sys

    print(json.dumps(bench_view_overhead(*(sys.argv[1:2] or ["1v1"]), float(sys.argv[2]) if len(sys.argv) > 2 else 20.0,
                                         browser="--browser" in sys.argv), indent=2))
