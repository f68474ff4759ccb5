"""GcReturnProvider: RoboCupGameControlReturnData for the GameController, at most 2 Hz."""

from __future__ import annotations

import logging

from msgspec import Struct

from game_controller import wire
from robot_agent.framework import Inputs, Module, ModuleContext
from robot_agent.representations import BallModel, FallDownState, FrameInfo, GcReturnOutput, RobotPose

log = logging.getLogger(__name__)

_NOTHING = GcReturnOutput()


class GcReturnParameters(Struct, frozen=True, forbid_unknown_fields=True):
    interval_ms: int = 500  # the rules allow at most 2 per second

    def __post_init__(self) -> None:
        if self.interval_ms < 500:
            raise ValueError("interval_ms must be >= 500 (at most 2 messages per second)")


class GcReturnProvider(Module):
    REQUIRES = (RobotPose, BallModel, FallDownState, FrameInfo)
    PROVIDES = (GcReturnOutput,)
    Parameters = GcReturnParameters

    def __init__(self, params: GcReturnParameters, context: ModuleContext) -> None:
        super().__init__(params, context)
        self.team_number = context.config.team_numbers[context.team - 1]
        self._last_sent_ms: int | None = None

    def provide(self, inputs: Inputs) -> GcReturnOutput:
        now = inputs[FrameInfo].time_ms
        if self._last_sent_ms is not None and now - self._last_sent_ms < self.params.interval_ms:
            return _NOTHING
        pose = inputs[RobotPose].pose_field
        ball = inputs[BallModel]
        data = wire.ReturnData(
            player_num=self.context.player, team_num=self.team_number,
            fallen=inputs[FallDownState].fallen, pose=(pose.x_mm, pose.y_mm, pose.theta_rad),
            ball_age_s=ball.age_ms / 1000.0 if ball.known else -1.0,
            ball=ball.position_robot_mm if ball.known else (0.0, 0.0))
        try:
            payload = wire.encode_return_data(data)
        except wire.WireError as error:  # a bug (e.g. a non-finite estimate), never raised on
            log.error("player %d.%d: cannot encode return data: %s",
                      self.context.team, self.context.player, error)
            return _NOTHING
        self._last_sent_ms = now
        return GcReturnOutput(payload=payload)
