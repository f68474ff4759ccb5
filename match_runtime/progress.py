"""Runs a supervised match in the foreground and shows its progress.

Interactive terminals get one live status line (sim time, real-time factor, score,
game state, lagging robots); ``--headless`` prints a plain line every few sim seconds.
"""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path

from rich.console import Console

from match_runtime import messages as m
from match_runtime.config import MatchConfig
from match_runtime.launcher import MatchSupervisor

HEADLESS_EVERY_MS = 5000


def status_text(status: m.MatchStatus) -> str:
    lag = f" lagging: {', '.join(status.lagging)}" if status.lagging else ""
    return (f"sim {status.sim_time_ms / 1000:7.1f} s  rtf {status.real_time_factor:5.2f}x  "
            f"score {status.score[0]}:{status.score[1]}  {status.game_state}{lag}")


def _announce_view_url(supervisor: MatchSupervisor, console: Console, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if supervisor.view_url_file.exists() and supervisor.view_url_file.read_text().strip():
            console.print(f"meshcat view: {supervisor.view_url_file.read_text().strip()}")
            return
        time.sleep(0.1)
    console.print(f"meshcat view did not start; see {supervisor.run_dir / 'view.log'}")


def run_match(config: MatchConfig, run_dir: Path, *, router: str | None, restart_crashed: bool,
              headless: bool, secure: bool = True) -> int:
    console = Console(stderr=False, highlight=False)
    stop_requested = threading.Event()
    printed = {"next_ms": 0}

    def on_status(status: m.MatchStatus) -> None:
        if headless:
            if status.sim_time_ms >= printed["next_ms"] or status.finished:
                console.print(status_text(status), soft_wrap=True)
                printed["next_ms"] = status.sim_time_ms + HEADLESS_EVERY_MS
        else:
            console.print(status_text(status), end="\r", soft_wrap=True)

    supervisor = MatchSupervisor(config, run_dir, router=router, restart_crashed=restart_crashed,
                                 view=not headless, on_status=on_status, secure=secure)
    previous = {s: signal.signal(s, lambda *_: stop_requested.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        console.print(f"match {config.match_id}: {config.players[0]}v{config.players[1]}, {config.mode}, "
                      f"{config.duration_s:g} sim s, seed {config.seed}; log {config.log_path}; "
                      f"process logs in {run_dir}/")
        supervisor.start()
        if not headless:
            threading.Thread(target=_announce_view_url, args=(supervisor, console), daemon=True).start()
        code = supervisor.wait(stop_requested)
    finally:
        supervisor.close()
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    console.print()
    for event in supervisor.events:
        console.print(f"event: {event}")
    if supervisor.last_status is not None:
        console.print(f"final: {status_text(supervisor.last_status)} ({supervisor.last_status.exit_reason})")
    console.print(f"log saved: {config.log_path}")
    if config.summary_json:
        console.print(f"summary: {config.summary_json}")
    return code
