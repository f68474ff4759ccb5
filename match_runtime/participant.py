"""The tick loop shared by every process that answers the world (robots, game controller).

It announces itself with a Hello until the first input arrives, answers each tick's
input once, re-sends the cached answer when the world re-sends an input, and, when it
falls behind (realtime), hands ``compute`` every input it missed at once, so that it
answers the newest tick (a late robot loses frames, not the packets inside them).
It stops when the world reports the match finished or on SIGINT/SIGTERM.
"""

from __future__ import annotations

import logging
import signal
import threading
import time
from typing import Any, Callable

import zenoh

from match_runtime import codec
from match_runtime import messages as m
from match_runtime.transport import declare_publisher, decoding_handler

log = logging.getLogger(__name__)

HELLO_INTERVAL_S = 0.25


class ParticipantLoop:
    def __init__(self, session: zenoh.Session, *, input_key: str, input_codec: codec.Codec,
                 answer_key: str, answer_codec: codec.Codec, hello_key: str, hello: m.Hello,
                 status_key: str, compute: Callable[[list[Any]], Any]) -> None:
        self.session = session
        self.drops = codec.DropCounter()
        self._compute = compute
        self._answer_codec = answer_codec
        self._hello = hello
        self._inputs: list[Any] = []
        self._wake = threading.Condition()
        self._stop = threading.Event()
        self._answered_tick = -1
        self._answer_payload: bytes | None = None
        self.exit_reason = ""
        self._answer_pub = declare_publisher(session, answer_key)
        self._hello_pub = declare_publisher(session, hello_key)
        self._subs = [
            session.declare_subscriber(input_key, decoding_handler(input_codec, self.drops, self._on_input)),
            session.declare_subscriber(status_key, decoding_handler(codec.MATCH_STATUS, self.drops, self._on_status)),
        ]

    def _on_input(self, _key: str, message: Any) -> None:
        with self._wake:
            self._inputs.append(message)
            self._wake.notify()

    def _on_status(self, _key: str, status: m.MatchStatus) -> None:
        if status.finished:
            self.stop(f"match finished: {status.exit_reason}")

    def stop(self, reason: str) -> None:
        self.exit_reason = self.exit_reason or reason
        self._stop.set()
        with self._wake:
            self._wake.notify()

    def install_signal_handlers(self) -> None:
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, lambda num, _frame: self.stop(signal.Signals(num).name))

    def _next_inputs(self) -> list[Any]:
        with self._wake:
            while not self._inputs and not self._stop.is_set():
                self._wake.wait(HELLO_INTERVAL_S)
                if not self._inputs and self._answered_tick < 0:
                    self._hello_pub.put(codec.HELLO.encode(self._hello))
            inputs, self._inputs = self._inputs, []
        return inputs

    def run(self) -> int:
        self._hello_pub.put(codec.HELLO.encode(self._hello))
        while not self._stop.is_set():
            inputs = self._next_inputs()
            if not inputs:
                continue
            newest = max(inputs, key=lambda item: item.tick)
            if newest.tick == self._answered_tick:  # the world re-sent: answer again
                self._answer_pub.put(self._answer_payload)
                continue
            if newest.tick < self._answered_tick:
                continue
            fresh = sorted((item for item in inputs if item.tick > self._answered_tick),
                           key=lambda item: item.tick)
            answer = self._compute(fresh)
            self._answer_payload = self._answer_codec.encode(answer)
            self._answered_tick = newest.tick
            self._answer_pub.put(self._answer_payload)
        log.info("stopping: %s", self.exit_reason)
        time.sleep(0.05)  # let the last answer leave before the session closes
        return 0
