"""``spl robot``: one robot's OS process, a thin adapter between zenoh and the stack."""

from __future__ import annotations

import os

import zenoh

from match_runtime import codec
from match_runtime import messages as m
from match_runtime.config import MatchConfig
from match_runtime.keys import KeySpace
from match_runtime.participant import ParticipantLoop
from robot_agent.framework import ModuleTiming
from robot_agent.hardware.sensor_frames import merge_skipped_frames
from robot_agent.stack import RobotStack

TIMINGS_WINDOW_MS = 1000  # the answer carries the module timings once per sim second


class TimingWindow:
    """Every module run of one sim second, published as a ``RobotTimings`` message.

    The stack's schedulers keep only the last, mean and max run per module; after each tick
    the window takes the last run of every module whose run count grew
    (``RobotStack.timings``), so it sees every run (wall-clock ms, as the scheduler
    measures them). Windows are cut by sim time, so they are the same in every run.
    """

    def __init__(self, window_ms: int = TIMINGS_WINDOW_MS) -> None:
        self.window_ms = window_ms
        self._runs_seen: dict[tuple[str, str], int] = {}
        self._ms: dict[str, dict[str, list[float]]] = {}  # cycle -> module -> ms per run
        self._start_ms: int | None = None
        self._end_ms = 0

    def note(self, timings: dict[str, dict[str, ModuleTiming]], sim_time_ms: int) -> m.RobotTimings | None:
        """Take the runs of the tick at ``sim_time_ms``; on the first tick of a new window,
        return the window that ended before it."""
        finished = None
        if self._start_ms is not None and sim_time_ms // self.window_ms != self._start_ms // self.window_ms:
            finished = self._message()
            self._ms, self._start_ms = {}, None
        if self._start_ms is None:
            self._start_ms = sim_time_ms
        self._end_ms = sim_time_ms
        for cycle, modules in timings.items():
            for name, timing in modules.items():
                if timing.runs > self._runs_seen.get((cycle, name), 0):
                    self._runs_seen[(cycle, name)] = timing.runs
                    self._ms.setdefault(cycle, {}).setdefault(name, []).append(timing.last_ms)
        return finished

    def _message(self) -> m.RobotTimings:
        cycles = {cycle: {name: m.WindowTiming(round(sum(runs) / len(runs), 4), round(max(runs), 4), len(runs))
                          for name, runs in modules.items()}
                  for cycle, modules in self._ms.items()}
        frames = {name: [round(ms, 4) for ms in runs] for name, runs in self._ms.get("cognition", {}).items()}
        return m.RobotTimings(self._start_ms, self._end_ms, cycles, frames)


def run_robot(session: zenoh.Session, config: MatchConfig, team: int, player: int,
              incarnation: int = 0) -> int:
    keys = KeySpace(config.match_id)
    stack = RobotStack(team, player, config.seed, config)
    window = TimingWindow()
    sensors_key = keys.robot_sensors(team, player)
    loop: ParticipantLoop

    def compute(frames: list[m.SensorFrame]) -> m.RobotAnswer:
        frame = merge_skipped_frames(frames)
        out = stack.tick(frame)
        timings = window.note(stack.timings(), frame.sim_time_ms)
        # bad packets inside frames are counted under the key they came on, by kind
        dropped = {f"{sensors_key}#{kind}": count for kind, count in out.dropped.items() if count}
        dropped.update(loop.drops.counts())
        return m.RobotAnswer(frame.tick, team, player, incarnation, out.motion, out.team_message,
                             out.gc_return, out.beliefs, dropped, timings)

    loop = ParticipantLoop(
        session, input_key=sensors_key, input_codec=codec.SENSOR_FRAME,
        answer_key=keys.robot_answer(team, player), answer_codec=codec.ROBOT_ANSWER,
        hello_key=keys.robot_hello(team, player),
        hello=m.Hello("robot", team, player, os.getpid(), incarnation),
        status_key=keys.match_status, compute=compute)
    loop.install_signal_handlers()
    return loop.run()
