"""MotionOutputProvider (B-Human's MotionCombinator): what the motion cycle hands to the body."""

from __future__ import annotations

from match_runtime.messages import MotionOutput
from robot_agent.framework import Inputs, Module
from robot_agent.representations import HeadJointRequest, WalkOutput


class MotionOutputProvider(Module):
    REQUIRES = (WalkOutput, HeadJointRequest)
    PROVIDES = (MotionOutput,)

    def provide(self, inputs: Inputs) -> MotionOutput:
        walk = inputs[WalkOutput]
        return MotionOutput(torso_delta_robot=walk.torso_delta_robot, kick=walk.kick,
                            head_yaw_rad=inputs[HeadJointRequest].yaw_rad)
