"""Wiring: a real ``spl gc`` process answers GcInputs over zenoh, and shrugs off garbage."""

import subprocess
import threading
import time

import numpy as np

from game_controller.wire import GameState, decode_control_data
from match_runtime import codec
from match_runtime import messages as m
from match_runtime.config import MatchConfig, save_config
from match_runtime.keys import KeySpace
from match_runtime.launcher import spl_command
from match_runtime.transport import decoding_handler, free_loopback_port, open_session

FACTS = m.RefereeFacts((0.0, 0.0), (0.0, 0.0), None, None, 0)


def test_gc_process_answers_each_tick_and_counts_nothing_it_should_not(tmp_path):
    config = MatchConfig(match_id="wire1", players=(1, 1), ready_s=0.05, set_s=0.05)
    save_config(config, tmp_path / "match.json")
    keys = KeySpace(config.match_id)
    endpoint = f"tcp/127.0.0.1:{free_loopback_port()}"
    answers: dict[int, m.GcAnswer] = {}
    hellos: list[m.Hello] = []
    arrived = threading.Condition()

    def on_answer(_key, answer):
        with arrived:
            answers[answer.tick] = answer
            arrived.notify_all()

    with open_session(listen=endpoint) as session:
        drops = codec.DropCounter()
        session.declare_subscriber(keys.gc_answer, decoding_handler(codec.GC_ANSWER, drops, on_answer))
        session.declare_subscriber(keys.gc_hello, decoding_handler(codec.HELLO, drops, lambda _k, h: hellos.append(h)))
        gc = subprocess.Popen(spl_command() + ["gc", "--config", str(tmp_path / "match.json"), "--connect", endpoint],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            deadline = time.monotonic() + 60
            while not hellos and time.monotonic() < deadline:
                time.sleep(0.05)
            assert hellos and hellos[0].role == "gc"
            pub = session.declare_publisher(keys.gc_input)
            rng = np.random.default_rng(0)
            for tick in range(30):
                pub.put(rng.bytes(int(rng.integers(0, 64))))  # garbage on the same key is dropped
                pub.put(codec.GC_INPUT.encode(m.GcInput(tick, tick * 10, FACTS, [], [0, 0])))
                with arrived:
                    assert arrived.wait_for(lambda: tick in answers, timeout=10), f"no answer for tick {tick}"
        finally:
            gc.terminate()
            gc.wait(timeout=10)
    packets = [decode_control_data(a.control_packet) for a in answers.values() if a.control_packet]
    assert packets, "the GC broadcasts on change and every 500 ms"
    assert packets[-1].state == GameState.PLAYING
    assert answers[29].state == "playing"
