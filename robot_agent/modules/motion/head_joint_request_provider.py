"""HeadJointRequestProvider: moves the head yaw towards the requested angle at a limited speed."""

from __future__ import annotations

from msgspec import Struct

from match_runtime.config import MOTION_TICK_MS
from robot_agent.framework import Inputs, Module, ModuleContext
from robot_agent.representations import HeadJointRequest, MotionRequest


class HeadJointRequestParameters(Struct, frozen=True, forbid_unknown_fields=True):
    max_speed_radps: float = 4.0
    yaw_limit_rad: float = 2.08567  # Nao HeadYaw joint limit

    def __post_init__(self) -> None:
        if self.max_speed_radps <= 0 or self.yaw_limit_rad <= 0:
            raise ValueError("max_speed_radps and yaw_limit_rad must be > 0")


class HeadJointRequestProvider(Module):
    REQUIRES = (MotionRequest,)
    PROVIDES = (HeadJointRequest,)
    Parameters = HeadJointRequestParameters

    def __init__(self, params: HeadJointRequestParameters, context: ModuleContext) -> None:
        super().__init__(params, context)
        self.yaw_rad = 0.0
        self._step_rad = params.max_speed_radps * MOTION_TICK_MS / 1000.0

    def provide(self, inputs: Inputs) -> HeadJointRequest:
        limit = self.params.yaw_limit_rad
        goal = max(-limit, min(limit, inputs[MotionRequest].head_yaw_rad))
        step = self._step_rad
        self.yaw_rad += max(-step, min(step, goal - self.yaw_rad))
        return HeadJointRequest(yaw_rad=self.yaw_rad)
