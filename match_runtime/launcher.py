"""``spl match``: starts the world, the game controller and every robot, watches and stops them.

The supervisor is the zenoh hub of the match (peer mode, loopback) unless a router is
given. Children are started in their own session (Ctrl-C reaches only the supervisor,
which stops them in order) and get SIGTERM if the supervisor itself dies, so no process
of a match outlives it.
"""

from __future__ import annotations

import ctypes
import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import zenoh

from match_runtime import codec
from match_runtime import messages as m
from match_runtime.config import MOTION_TICK_MS, MatchConfig, save_config
from match_runtime.keys import KeySpace
from match_runtime.registry import RunningMatch, register, unregister
from match_runtime.transport import decoding_handler, free_loopback_port, open_session, query

log = logging.getLogger(__name__)

POLL_S = 0.05
STOP_GRACE_S = 2.0  # world: time to close its log after StopMatch
TERM_GRACE_S = 1.5  # everyone: time between SIGTERM and SIGKILL
MAX_RESTARTS = 5

EXIT_OK = 0
EXIT_WORLD_FAILED = 4
EXIT_INTERRUPTED = 130

PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    """Runs in the child before exec: SIGTERM when the supervisor goes away."""
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def spl_command() -> list[str]:
    """The ``spl`` console script, so that process lists show ``spl robot --team T ...``."""
    script = Path(sys.executable).with_name("spl")
    if script.exists():
        return [sys.executable, str(script)]
    found = shutil.which("spl")
    return [sys.executable, found] if found else [sys.executable, "-m", "match_runtime.cli"]


@dataclass
class Child:
    name: str  # "world", "gc", "robot_1_3", "view"
    argv: list[str]
    process: subprocess.Popen | None = None
    exit_code: int | None = None
    cpu_seconds: float = 0.0
    peak_rss_mb: float = 0.0
    incarnation: int = 0
    crashes: int = 0
    restarts: int = 0
    participant: tuple[int, int] | None = None  # (team, player) of a robot, (0, 0) for the GC
    restart_requested: bool = False


@dataclass
class MatchSupervisor:
    config: MatchConfig
    run_dir: Path
    router: str | None = None
    restart_crashed: bool = False
    view: bool = False
    on_status: Callable[[m.MatchStatus], None] | None = None
    children: dict[str, Child] = field(default_factory=dict)
    events: list[str] = field(default_factory=list)
    last_status: m.MatchStatus | None = None

    def __post_init__(self) -> None:
        self.keys = KeySpace(self.config.match_id)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.config_path = self.run_dir / "match.json"
        self.view_url_file = self.run_dir / "view_url.txt"
        save_config(self.config, self.config_path)
        self.endpoint = self.router or f"tcp/127.0.0.1:{free_loopback_port()}"
        self.session: zenoh.Session | None = None
        self.drops = codec.DropCounter()
        self._lock = threading.Lock()
        self.world_exit: int | None = None

    # ------------------------------------------------------------------ start
    def start(self) -> None:
        if self.router:
            self.session = open_session(connect=self.router)
        else:
            self.session = open_session(listen=self.endpoint)
        self._status_sub = self.session.declare_subscriber(
            self.keys.match_status, decoding_handler(codec.MATCH_STATUS, self.drops, self._on_status))
        register(RunningMatch(self.config.match_id, self.endpoint, os.getpid()))
        base = spl_command()
        common = ["--config", str(self.config_path), "--connect", self.endpoint]
        self._add(Child("world", base + ["world", *common]))
        self._add(Child("gc", base + ["gc", *common], participant=(0, 0)))
        for team, player in self.config.robots():
            argv = base + ["robot", "--team", str(team), "--player", str(player), *common]
            self._add(Child(f"robot_{team}_{player}", argv, participant=(team, player)))
        if self.view:
            self._add(Child("view", base + ["view", *common, "--url-file", str(self.view_url_file)]))
        for child in self.children.values():
            self._spawn(child)

    def _add(self, child: Child) -> None:
        self.children[child.name] = child

    def _spawn(self, child: Child) -> None:
        argv = child.argv + (["--incarnation", str(child.incarnation)] if child.participant else [])
        log_file = open(self.run_dir / f"{child.name}.log", "ab")
        child.process = subprocess.Popen(
            argv, stdin=subprocess.DEVNULL, stdout=log_file, stderr=subprocess.STDOUT,
            start_new_session=True, preexec_fn=_die_with_parent)
        log_file.close()
        child.exit_code = None

    def _on_status(self, _key: str, status: m.MatchStatus) -> None:
        self.last_status = status
        if self.on_status is not None:
            self.on_status(status)

    # ------------------------------------------------------------------ watch
    def _reap(self, child: Child) -> bool:
        """True when the child has exited now; its CPU time and peak memory are kept."""
        if child.process is None or child.exit_code is not None:
            return False
        try:
            pid, status, usage = os.wait4(child.process.pid, os.WNOHANG)
        except ChildProcessError:
            pid, status, usage = child.process.pid, 0, None
        if pid == 0:
            return False
        child.exit_code = os.waitstatus_to_exitcode(status)
        child.process.returncode = child.exit_code
        if usage is not None:
            child.cpu_seconds += usage.ru_utime + usage.ru_stime
            child.peak_rss_mb = max(child.peak_rss_mb, usage.ru_maxrss / 1024)
        return True

    def poll(self) -> bool:
        """One supervision step; False once the world has exited."""
        for child in list(self.children.values()):
            if not self._reap(child):
                continue
            finishing = self.world_exit is not None or (self.last_status is not None and self.last_status.finished)
            if child.name == "world":
                self.world_exit = child.exit_code
            elif finishing:
                continue  # participants leave on their own once the match is over
            elif child.participant is not None:
                self._participant_died(child)
            else:
                self.event(f"{child.name} exited with code {child.exit_code}")
        return self.world_exit is None

    def _participant_died(self, child: Child) -> None:
        """Tell the world at once (lockstep stops waiting), then restart if asked to."""
        child.crashes += 1
        restart = child.restart_requested or (self.restart_crashed and child.restarts < MAX_RESTARTS)
        child.restart_requested = False
        team, player = child.participant
        name = "game controller" if team == 0 else f"robot {team}.{player}"
        try:
            reply = self.control(m.ParticipantDown(team, player, f"exit code {child.exit_code}", restart))
            when = f"at sim {reply.tick * MOTION_TICK_MS / 1000:.2f} s"
        except (TimeoutError, RuntimeError):
            when = "(world did not answer)"
        self.event(f"{name} died with exit code {child.exit_code} {when}")
        if restart:
            child.restarts += 1
            child.incarnation += 1
            self._spawn(child)
            self.event(f"{name} restarted (incarnation {child.incarnation})")

    def event(self, text: str) -> None:
        with self._lock:
            self.events.append(text)
        log.warning(text)

    def wait(self, stop_requested: threading.Event | None = None) -> int:
        """Supervise until the world exits; returns the match's exit code."""
        while self.poll():
            if stop_requested is not None and stop_requested.is_set():
                return self.stop("interrupted")
            time.sleep(POLL_S)
        self._terminate_all(except_world=True)
        if self.world_exit != 0:
            self.event(f"world exited with code {self.world_exit}; see {self.run_dir / 'world.log'}")
            self._write_failure_summary("world_failed")
            return EXIT_WORLD_FAILED
        return EXIT_OK

    # ------------------------------------------------------------------ control
    def control(self, request: Any, timeout_s: float = 5.0) -> m.ControlReply:
        payload = query(self.session, self.keys.world_control, codec.CONTROL_REQUEST.encode(request), timeout_s)
        return codec.CONTROL_REPLY.decode(payload)

    def world_state(self, timeout_s: float = 5.0) -> m.WorldState:
        payload = query(self.session, self.keys.world_control,
                        codec.CONTROL_REQUEST.encode(m.QueryState()), timeout_s)
        return codec.WORLD_STATE.decode(payload)

    def kill_robot(self, team: int, player: int, signum: int = signal.SIGKILL) -> None:
        child = self.children[f"robot_{team}_{player}"]
        if child.process is not None and child.exit_code is None:
            os.kill(child.process.pid, signum)

    def restart_robot(self, team: int, player: int) -> None:
        """Kill a robot process and start a new incarnation of it (as a crash would)."""
        self.children[f"robot_{team}_{player}"].restart_requested = True
        self.kill_robot(team, player)

    def robot_pid(self, team: int, player: int) -> int | None:
        child = self.children[f"robot_{team}_{player}"]
        return child.process.pid if child.process is not None and child.exit_code is None else None

    # ------------------------------------------------------------------ stop
    def stop(self, reason: str) -> int:
        """Ask the world to end the match and close its log, then stop everything."""
        world = self.children.get("world")
        if world is not None and world.exit_code is None:
            try:
                self.control(m.StopMatch(reason), timeout_s=1.0)
            except (TimeoutError, RuntimeError):
                pass
            deadline = time.monotonic() + STOP_GRACE_S
            while world.exit_code is None and time.monotonic() < deadline:
                self._reap(world)
                time.sleep(POLL_S)
        self._terminate_all(except_world=False)
        return EXIT_INTERRUPTED

    def _terminate_all(self, except_world: bool) -> None:
        alive = [c for c in self.children.values()
                 if c.process is not None and c.exit_code is None and not (except_world and c.name == "world")]
        for child in alive:
            try:
                child.process.send_signal(signal.SIGTERM)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + TERM_GRACE_S
        while time.monotonic() < deadline and any(c.exit_code is None for c in alive):
            for child in alive:
                self._reap(child)
            time.sleep(POLL_S)
        for child in alive:
            if child.exit_code is None:
                try:
                    child.process.kill()
                except ProcessLookupError:
                    pass
                child.process.wait()
                self._reap(child)

    def close(self) -> None:
        self._terminate_all(except_world=False)
        unregister(self.config.match_id)
        if self.session is not None:
            self.session.close()
            self.session = None

    def _write_failure_summary(self, reason: str) -> None:
        if not self.config.summary_json:
            return
        status = self.last_status
        summary = {
            "match_id": self.config.match_id,
            "score": list(status.score) if status else [0, 0],
            "sim_seconds": status.sim_time_ms / 1000 if status else 0.0,
            "wall_seconds": status.wall_seconds if status else 0.0,
            "real_time_factor": status.real_time_factor if status else 0.0,
            "robots": [{"team": c.participant[0], "player": c.participant[1], "crashes": c.crashes,
                        "restarts": c.restarts} for c in self.children.values()
                       if c.participant and c.participant[0] != 0],
            "messages": {}, "dropped": {}, "exit_reason": reason, "events": self.events,
        }
        Path(self.config.summary_json).write_text(json.dumps(summary, indent=2) + "\n")

    def process_usage(self) -> dict[str, dict[str, float]]:
        return {name: {"cpu_seconds": c.cpu_seconds, "peak_rss_mb": c.peak_rss_mb}
                for name, c in self.children.items()}
