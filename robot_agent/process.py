"""``spl robot``: one robot's OS process, a thin adapter between zenoh and the stack."""

from __future__ import annotations

import os

import zenoh

from match_runtime import codec
from match_runtime import messages as m
from match_runtime.config import MatchConfig
from match_runtime.keys import KeySpace
from match_runtime.participant import ParticipantLoop
from robot_agent.hardware.sensor_frames import merge_skipped_frames
from robot_agent.stack import RobotStack


def run_robot(session: zenoh.Session, config: MatchConfig, team: int, player: int,
              incarnation: int = 0) -> int:
    keys = KeySpace(config.match_id)
    stack = RobotStack(team, player, config.seed, config)
    sensors_key = keys.robot_sensors(team, player)
    loop: ParticipantLoop

    def compute(frames: list[m.SensorFrame]) -> m.RobotAnswer:
        frame = merge_skipped_frames(frames)
        out = stack.tick(frame)
        # bad packets inside frames are counted under the key they came on, by kind
        dropped = {f"{sensors_key}#{kind}": count for kind, count in out.dropped.items() if count}
        dropped.update(loop.drops.counts())
        return m.RobotAnswer(frame.tick, team, player, incarnation, out.motion, out.team_message,
                             out.gc_return, out.beliefs, dropped)

    loop = ParticipantLoop(
        session, input_key=sensors_key, input_codec=codec.SENSOR_FRAME,
        answer_key=keys.robot_answer(team, player), answer_codec=codec.ROBOT_ANSWER,
        hello_key=keys.robot_hello(team, player),
        hello=m.Hello("robot", team, player, os.getpid(), incarnation),
        status_key=keys.match_status, compute=compute)
    loop.install_signal_handlers()
    return loop.run()
