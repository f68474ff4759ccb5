"""``spl gc``: the game controller's OS process, a thin adapter around the rules engine."""

from __future__ import annotations

import logging
import os

import msgspec
import zenoh

from game_controller.rules import GameControllerRules
from match_runtime import codec
from match_runtime import messages as m
from match_runtime.config import MatchConfig
from match_runtime.keys import KeySpace
from match_runtime.participant import ParticipantLoop

log = logging.getLogger(__name__)


def run_gc(session: zenoh.Session, config: MatchConfig, incarnation: int = 0,
           udp: bool = False) -> int:
    """A restarted GC (``incarnation`` > 0) starts its rules from Initial: state is lost.
    ``udp``: also serve the GameController3 UDP ports on loopback (game_controller.udp_bridge)."""
    keys = KeySpace(config.match_id)
    rules = GameControllerRules(config)
    bridge = None
    if udp:
        from game_controller.udp_bridge import UdpBridge
        bridge = UdpBridge().start()
    loop: ParticipantLoop

    def compute(inputs: list[m.GcInput]) -> m.GcAnswer:
        """Every input is stepped (facts last one tick); a late GC merges its answers."""
        answers = []
        if bridge is not None:
            for _address, data in bridge.drain_returns():
                rules.note_return(data)
        for inp in inputs:
            for command in inp.commands:
                try:
                    rules.apply(command)
                except ValueError as error:  # a bad manual command must not stop the GC
                    log.warning("ignoring game-controller command %r: %s", command, error)
            answers.append(rules.step(inp))
        last = answers[-1]
        packet = next((a.control_packet for a in reversed(answers) if a.control_packet), None)
        requests = [request for answer in answers for request in answer.requests]
        if bridge is not None and packet is not None:
            bridge.offer(packet)
        decisions = [decision for answer in answers for decision in answer.decisions]
        return msgspec.structs.replace(last, control_packet=packet, requests=requests,
                                       dropped=loop.drops.counts(), decisions=decisions)

    loop = ParticipantLoop(
        session, input_key=keys.gc_input, input_codec=codec.GC_INPUT,
        answer_key=keys.gc_answer, answer_codec=codec.GC_ANSWER, hello_key=keys.gc_hello,
        hello=m.Hello("gc", 0, 0, os.getpid(), incarnation), status_key=keys.match_status, compute=compute)
    loop.install_signal_handlers()
    try:
        return loop.run()
    finally:
        if bridge is not None:
            bridge.close()
