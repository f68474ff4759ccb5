"""TeammateDataProvider: decodes received team messages into TeammateData.

Keeps the latest message per teammate (by its timestamp), its robot observations with
the match's team numbers (1 or 2, 0 unknown). Malformed messages are
counted and ignored (logged once); messages of another team or of this robot itself are
ignored. Teammates silent for longer than ``forget_after_ms`` are dropped.
"""

from __future__ import annotations

import logging

from msgspec import Struct

from match_runtime.messages import Pose2D
from robot_agent.framework import Inputs, Module, ModuleContext
from robot_agent.representations import (
    FrameInfo,
    ObservedRobot,
    ReceivedTeamMessages,
    Teammate,
    TeammateData,
)
from teamcomm import team_message

log = logging.getLogger(__name__)


class TeammateDataParameters(Struct, frozen=True, forbid_unknown_fields=True):
    forget_after_ms: int = 10000

    def __post_init__(self) -> None:
        if self.forget_after_ms <= 0:
            raise ValueError("forget_after_ms must be > 0")


class TeammateDataProvider(Module):
    REQUIRES = (ReceivedTeamMessages, FrameInfo)
    PROVIDES = (TeammateData,)
    Parameters = TeammateDataParameters

    def __init__(self, params: TeammateDataParameters, context: ModuleContext) -> None:
        super().__init__(params, context)
        self.team_number = context.config.team_numbers[context.team - 1]
        self.teammates: dict[int, Teammate] = {}
        self.dropped = 0
        self._data = TeammateData()

    def provide(self, inputs: Inputs) -> TeammateData:
        now = inputs[FrameInfo].time_ms
        changed = False
        for delivery in inputs[ReceivedTeamMessages].messages:
            try:
                message = team_message.decode(delivery.payload)
            except team_message.TeamMessageError as error:
                if self.dropped == 0:
                    log.warning("player %d.%d: dropping malformed team message: %s",
                                self.context.team, self.context.player, error)
                self.dropped += 1
                changed = True
                continue
            if message.team != self.team_number or message.player == self.context.player:
                continue
            known = self.teammates.get(message.player)
            if known is not None and known.sent_ms > message.timestamp_ms:
                continue  # an older message arriving late
            self.teammates[message.player] = _teammate(message, delivery.arrival_ms,
                                                       self.context.team)
            changed = True
        stale = [player for player, mate in self.teammates.items()
                 if now - mate.received_ms > self.params.forget_after_ms]
        for player in stale:
            del self.teammates[player]
        if changed or stale:
            self._data = TeammateData(
                teammates=tuple(self.teammates[p] for p in sorted(self.teammates)),
                dropped_messages=self.dropped)
        return self._data


def _teammate(message: team_message.TeamMessage, arrival_ms: int, team: int) -> Teammate:
    """``team``: the own (and so the sender's) match team, 1 or 2."""
    known_ball = message.ball_age_ms != team_message.BALL_AGE_NEVER
    match_team = {team_message.TEAM_UNKNOWN: 0, team_message.TEAM_OWN: team,
                  team_message.TEAM_OPPONENT: 3 - team}
    return Teammate(
        player=message.player, sent_ms=message.timestamp_ms, received_ms=arrival_ms,
        pose_field=Pose2D(message.x_mm, message.y_mm, message.theta_rad),
        pose_quality=message.pose_quality,
        ball_field_mm=(message.ball_x_mm, message.ball_y_mm) if known_ball else None,
        ball_velocity_field_mmps=(message.ball_vx_mmps, message.ball_vy_mmps),
        ball_age_ms=message.ball_age_ms, fallen=message.fallen, role=message.role,
        observations=tuple(ObservedRobot(position_field_mm=(o.x_mm, o.y_mm), std_mm=o.std_mm,
                                         age_ms=o.age_ms, team=match_team[o.team], fallen=o.fallen)
                           for o in message.observations))
