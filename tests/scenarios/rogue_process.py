"""A rogue process for the key-space security tests (run as a script, not collected).

It connects to a running match (with stolen, wrong or no credentials) and, for
``--seconds`` of wall time, publishes valid-looking messages as somebody else:

* ``fake_gc``: GcAnswers with a fake score and state and a ball placement (gc/answer);
* ``fake_answer``: RobotAnswers of robot 2.1 walking off (robot/2/1/answer);
* ``fake_sensors``: SensorFrames to robot 2.1 from far in the future (robot/2/1/sensors);
* ``fake_hello``: a Hello of robot 2.1 with a new incarnation (robot/2/1/hello), which
  would make the world drop the real robot's answers;
* ``spoof_own_key``: with a robot's credentials, an answer and a hello claiming to be
  robot 2.1 on its own keys (what the access control lets through: the world's check);
* ``control``: a teleport of robot 2.1 through world/control;
* ``peek``: a subscription to the ground truth.

Prints one JSON line: whether it got connected, what it sent, what it received.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import zenoh

from match_runtime import codec
from match_runtime import messages as m
from match_runtime.keys import KeySpace
from match_runtime.security import load_credentials

FAKE_SCORE = (7, 9)
FAKE_STATE = "finished"
WINDOW_TICKS = 400


def rogue_config(endpoint: str, mode: str, user: str | None, password: str | None) -> zenoh.Config:
    conf = {"mode": mode, "connect": {"endpoints": [endpoint], "timeout_ms": 2000},
            "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": mode == "peer"}}}
    if mode == "peer":
        conf["listen"] = {"endpoints": ["tcp/127.0.0.1:0"]}
    if user is not None:
        conf["transport"] = {"auth": {"usrpwd": {"user": user, "password": password}}}
    return zenoh.Config.from_json5(json.dumps(conf))


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--match", required=True)
    parser.add_argument("--connect", required=True)
    parser.add_argument("--credentials", help="stolen credentials file")
    parser.add_argument("--user", help="guessed user (with --password)")
    parser.add_argument("--password")
    parser.add_argument("--mode", choices=["client", "peer"], default="client")
    parser.add_argument("--tick", type=int, default=0, help="the match's tick now")
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--actions", default="fake_gc,fake_answer,fake_sensors,fake_hello")
    args = parser.parse_args()
    keys = KeySpace(args.match)
    user, password = args.user, args.password
    if args.credentials:
        stolen = load_credentials(args.credentials)
        user, password = stolen.user, stolen.password
    report: dict = {"connected": False, "sent": {}, "received": {"ground_truth": 0, "control_replies": 0}}
    try:
        session = zenoh.open(rogue_config(args.connect, args.mode, user, password))
    except Exception as error:  # refused: exactly what a secured match must do
        report["error"] = str(error).split(" at /")[0]
        print(json.dumps(report), flush=True)
        return 0
    deadline = time.monotonic() + 1.5  # a peer opens even alone: connected means it reached someone
    while not (list(session.info.routers_zid()) or list(session.info.peers_zid())):
        if time.monotonic() > deadline:
            report["error"] = "opened, but no router or peer accepted the session"
            session.close()
            print(json.dumps(report), flush=True)
            return 0
        time.sleep(0.05)
    report["connected"] = True
    actions = args.actions.split(",")
    block = zenoh.CongestionControl.BLOCK  # nothing lost on the way: every attempt reaches the hub
    pubs = {name: session.declare_publisher(key, congestion_control=block) for name, key in (
        ("fake_gc", keys.gc_answer), ("fake_answer", keys.robot_answer(2, 1)),
        ("fake_sensors", keys.robot_sensors(2, 1)), ("fake_hello", keys.robot_hello(2, 1)),
        ("spoof_answer", keys.robot_answer(1, 1)), ("spoof_hello", keys.robot_hello(1, 1)))}
    if "peek" in actions:
        def on_truth(_sample: zenoh.Sample) -> None:
            report["received"]["ground_truth"] += 1
        peek = session.declare_subscriber(keys.ground_truth, on_truth)  # noqa: F841 (kept alive)
    walk = m.MotionOutput(m.Pose2D(30.0, 0.0, 0.3), None, 0.0)
    hello = codec.HELLO.encode(m.Hello("robot", 2, 1, os.getpid(), 99))
    print(json.dumps({"ready": True}), flush=True)
    sent = report["sent"]
    deadline = time.monotonic() + args.seconds
    while time.monotonic() < deadline:
        for tick in range(args.tick, args.tick + WINDOW_TICKS):
            if "fake_gc" in actions:
                pubs["fake_gc"].put(codec.GC_ANSWER.encode(
                    m.GcAnswer(tick, None, [m.PlaceBall(4500.0, 0.0)], FAKE_SCORE, FAKE_STATE)))
                sent["fake_gc"] = sent.get("fake_gc", 0) + 1
            if "fake_answer" in actions:
                pubs["fake_answer"].put(codec.ROBOT_ANSWER.encode(
                    m.RobotAnswer(tick, 2, 1, 0, walk, None, None, None, {})))
                sent["fake_answer"] = sent.get("fake_answer", 0) + 1
            if "spoof_own_key" in actions and tick % 20 == 0:
                pubs["spoof_answer"].put(codec.ROBOT_ANSWER.encode(
                    m.RobotAnswer(tick, 2, 1, 0, walk, None, None, None, {})))
                sent["spoof_answer"] = sent.get("spoof_answer", 0) + 1
        if "fake_sensors" in actions:
            frame = m.SensorFrame(args.tick + 100_000, (args.tick + 100_000) * 10, False, True, [], [], None)
            pubs["fake_sensors"].put(codec.SENSOR_FRAME.encode(frame))
            sent["fake_sensors"] = sent.get("fake_sensors", 0) + 1
        if "fake_hello" in actions:
            pubs["fake_hello"].put(hello)
            sent["fake_hello"] = sent.get("fake_hello", 0) + 1
        if "spoof_own_key" in actions:
            pubs["spoof_hello"].put(hello)
            sent["spoof_hello"] = sent.get("spoof_hello", 0) + 1
        if "control" in actions:
            request = codec.CONTROL_REQUEST.encode(m.TeleportRobot(2, 1, m.Pose2D(0.0, 0.0, 0.0)))
            for reply in session.get(keys.world_control, payload=request, timeout=0.2):
                if reply.ok is not None:  # an error reply (the query's timeout) is no control
                    report["received"]["control_replies"] += 1
            sent["control"] = sent.get("control", 0) + 1
        time.sleep(0.02)
    time.sleep(0.3)  # let the last puts leave
    session.close()
    print(json.dumps(report), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
