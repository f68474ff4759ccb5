"""Simulated hardware layer: a SensorFrame in, the cycles' input representations out.

This is the robot's NaoQi/LoLA-and-sockets layer in simulation. Every tick it provides
FrameInfo, FallDownState and MotionSensorData (joint angles, IMU, FSRs as the frame
carries them: measured on the articulated robot, synthesized on the kinematic one);
game-controller packets and team messages are buffered like
a socket and handed over on the next cognition tick. On cognition ticks it also turns the
scene snapshot into what the robot's perception starts from: with ``--perception oracle``
the noisy percepts of the PerceptOracle, with ``--perception vision`` the rendered camera
images (CameraHardware) that the vision modules of the cognition cycle process; both
leave out the field features when the scene says they are switched off. It also hands
over what a scenario test asked of this robot (HarnessRequests). It is the only code
above the world that sees the snapshot; nothing it returns carries ground truth.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from match_runtime.messages import SensorFrame, TeamMessageDelivery
from robot_agent.hardware.percept_oracle import PerceptOracle
from robot_agent.motion_engine.provider import motion_sensor_data
from robot_agent.representations import (
    FallDownState,
    FrameInfo,
    GameControllerPackets,
    HarnessRequests,
    MotionSensorData,
    ReceivedTeamMessages,
)

if TYPE_CHECKING:  # the camera brings the vision kernels (numba): imported only with vision
    from robot_agent.hardware.camera_hardware import CameraHardware

_NO_PERCEPTS = tuple(kind() for kind in PerceptOracle.PROVIDES)


class SimHardware:
    # Provided on every tick, read by both cycles.
    TICK_PROVIDES: tuple[type, ...] = (FrameInfo, FallDownState, MotionSensorData)

    def __init__(self, perception: PerceptOracle | CameraHardware) -> None:
        self.perception = perception
        self._oracle = isinstance(perception, PerceptOracle)
        # Provided on cognition ticks only.
        self.cognition_provides: tuple[type, ...] = (
            GameControllerPackets, ReceivedTeamMessages, HarnessRequests, *perception.PROVIDES)
        self._gc_packets: list[bytes] = []
        self._team_messages: list[TeamMessageDelivery] = []
        self._upright = FallDownState(fallen=False)
        self._down = FallDownState(fallen=True)

    def sense(self, frame: SensorFrame) -> tuple[Any, ...]:
        """The representations this frame provides (the cognition ones on cognition ticks)."""
        tick = (FrameInfo(tick=frame.tick, time_ms=frame.sim_time_ms),
                self._down if frame.fallen else self._upright, motion_sensor_data(frame))
        self._gc_packets.extend(frame.gc_packets)
        self._team_messages.extend(frame.team_messages)
        if not self._oracle:
            self.perception.track_body_tilt(frame)
        if not frame.cognition:
            return tick
        cognition = (GameControllerPackets(packets=tuple(self._gc_packets)),
                     ReceivedTeamMessages(messages=tuple(self._team_messages)),
                     HarnessRequests(mirror_belief=frame.mirror_belief))
        self._gc_packets.clear()
        self._team_messages.clear()
        if not self._oracle:
            return tick + cognition + (self.perception.capture(frame),)
        percepts = _NO_PERCEPTS if frame.snapshot is None else \
            self.perception.perceive(frame.snapshot)
        return tick + cognition + percepts
