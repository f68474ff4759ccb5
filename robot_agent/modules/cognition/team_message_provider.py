"""TeamMessageProvider: decides when this robot spends a team message, and encodes it.

The SPL budget is about one message per second for the whole team (1200 per game), so a
robot gets ``team_messages_per_s / players`` of it (default 0.85/s for the team: the
budget used stays below 0.9 pro rata with the token bucket's burst), enforced by a token
bucket in sim time: it never sends more than its share plus the bucket's capacity. When
the GameController's packet says how many messages the team has left, the team's rate is
at most ``budget_margin`` times what is left over the game time left (the half's
remaining seconds, plus ``half_duration_s`` in the first half), so a team that spent
early (or a longer game) slows down instead of running out. Within that it sends a
heartbeat every ``heartbeat_interval_ms`` (default: 1.5 times the share's interval,
leaving a third for events), and sooner (but not within ``min_interval_ms``) when what it
says is worth it: the ball moved, was found or lost, the robot moved far, fell or got up,
its role changed, or it started or stopped playing the ball (the soccer symbol), which
its teammates' role assignment waits for. Nothing is sent outside
Ready/Set/Playing/Standby, while penalized, or when the GameController reports the
team's remaining budget at or below the reserve.

The pose quality sent is the self-locator's, times ``unsure_side_quality`` while its side is
unconfirmed (after a switch to its mirror twin, until a cue confirms it): such a robot counts little in its teammates' team ball. Each message
carries the role, the soccer symbol and the kick target of the behaviour,
and the robots of the RobotMap as observations, freshest and then nearest first, as many
as fit the 128 bytes (teamcomm's MAX_OBSERVATIONS), their team as seen from the sender's
(own, opponent, unknown), added only once a message is due: they never make a message
worth sending.
"""

from __future__ import annotations

import dataclasses
import logging
import math

from msgspec import Struct

from robot_agent.framework import Inputs, Module, ModuleContext
from robot_agent.representations import (
    ROLE_CODES,
    BallModel,
    BehaviourStatus,
    FallDownState,
    FrameInfo,
    GameState,
    RobotMap,
    RobotPose,
    TeamMessageOutput,
)
from teamcomm import team_message

log = logging.getLogger(__name__)

_SENDING_STATES = frozenset(("ready", "set", "playing", "standby"))
_NOTHING = TeamMessageOutput()
_BALL_PLAYING = frozenset((team_message.SoccerSymbol.GOING_TO_BALL, team_message.SoccerSymbol.DRIBBLING,
                           team_message.SoccerSymbol.KICKING, team_message.SoccerSymbol.PASSING))


class TeamMessageParameters(Struct, frozen=True, forbid_unknown_fields=True):
    team_messages_per_s: float = 0.85  # the whole team's rate (budget: 1200 per 1200 s)
    budget_margin: float = 0.9  # of the GameController's remaining budget per game time left
    half_duration_s: float = 600.0  # the game time after the first half
    burst_messages: float = 2.0  # token-bucket capacity
    heartbeat_interval_ms: int | None = None  # None: 1.5 / (this robot's share)
    min_interval_ms: int = 1000
    ball_change_mm: float = 500.0
    pose_change_mm: float = 1000.0
    ball_lost_ms: int = 3000  # a ball older than this counts as lost (an event when it changes)
    budget_reserve: int = 10  # stop when the GameController's remaining budget is this low
    unsure_side_quality: float = 0.3  # the quality factor sent while the side is unconfirmed

    def __post_init__(self) -> None:
        if self.team_messages_per_s <= 0 or self.burst_messages < 1:
            raise ValueError("team_messages_per_s must be > 0 and burst_messages >= 1")
        if not 0.0 < self.budget_margin <= 1.0 or self.half_duration_s <= 0:
            raise ValueError("budget_margin must be within (0, 1] and half_duration_s > 0")
        if self.min_interval_ms < 0 or (self.heartbeat_interval_ms is not None
                                        and self.heartbeat_interval_ms <= 0):
            raise ValueError("intervals must be positive")
        if not 0.0 <= self.unsure_side_quality <= 1.0:
            raise ValueError("unsure_side_quality must be within 0..1")


class TeamMessageProvider(Module):
    REQUIRES = (RobotPose, BallModel, RobotMap, GameState, FallDownState, FrameInfo,
                BehaviourStatus)
    PROVIDES = (TeamMessageOutput,)
    Parameters = TeamMessageParameters

    def __init__(self, params: TeamMessageParameters, context: ModuleContext) -> None:
        super().__init__(params, context)
        self.players = context.config.players[context.team - 1]
        self.team_number = context.config.team_numbers[context.team - 1]
        self.rate_per_ms = params.team_messages_per_s / self.players / 1000.0
        self.tokens = params.burst_messages
        self.sent = 0
        self._last_time_ms: int | None = None
        self._last_sent_ms: int | None = None
        self._last_said: team_message.TeamMessage | None = None

    def rate_for(self, game: GameState) -> float:
        """This robot's share of the team's rate, messages per ms (see the module doc)."""
        p = self.params
        team_rate = p.team_messages_per_s
        if game.message_budget >= 0 and game.packets_received > 0:
            left_s = game.secs_remaining + (p.half_duration_s if game.first_half else 0.0)
            team_rate = min(team_rate, p.budget_margin * game.message_budget / max(left_s, 1.0))
        return team_rate / self.players / 1000.0

    def provide(self, inputs: Inputs) -> TeamMessageOutput:
        now = inputs[FrameInfo].time_ms
        game = inputs[GameState]
        self.rate_per_ms = self.rate_for(game)
        if self._last_time_ms is not None:
            self.tokens = min(self.params.burst_messages,
                              self.tokens + (now - self._last_time_ms) * self.rate_per_ms)
        self._last_time_ms = now
        if (game.state not in _SENDING_STATES or game.penalized or self.tokens < 1.0
                or 0 <= game.message_budget <= self.params.budget_reserve):
            return _NOTHING
        message = self._message(inputs, now)
        since = math.inf if self._last_sent_ms is None else now - self._last_sent_ms
        heartbeat_ms = (self.params.heartbeat_interval_ms or 1.5 / max(self.rate_per_ms, 1e-9))
        if not (since >= heartbeat_ms
                or (since >= self.params.min_interval_ms and self._changed(message))):
            return _NOTHING
        message = dataclasses.replace(message, observations=self._observations(
            inputs[RobotMap], inputs[RobotPose]))
        try:
            payload = team_message.encode(message)
        except team_message.TeamMessageError as error:  # a bug, never the world's fault
            log.error("player %d.%d: cannot encode team message: %s",
                      self.context.team, self.context.player, error)
            return _NOTHING
        self.tokens -= 1.0
        self.sent += 1
        self._last_sent_ms = now
        self._last_said = message
        return TeamMessageOutput(payload=payload)

    def _message(self, inputs: Inputs, now: int) -> team_message.TeamMessage:
        pose = inputs[RobotPose]
        ball = inputs[BallModel]
        behaviour = inputs[BehaviourStatus]
        bx, by = ball.position_field_mm if ball.known else (0.0, 0.0)
        vx, vy = ball.velocity_field_mmps if ball.known else (0.0, 0.0)
        return team_message.TeamMessage(
            team=self.team_number, player=self.context.player, timestamp_ms=now,
            x_mm=pose.pose_field.x_mm, y_mm=pose.pose_field.y_mm,
            theta_rad=pose.pose_field.theta_rad, pose_quality=self.sent_quality(pose),
            ball_x_mm=bx, ball_y_mm=by, ball_vx_mmps=vx, ball_vy_mmps=vy,
            ball_age_ms=ball.age_ms, fallen=inputs[FallDownState].fallen,
            role=ROLE_CODES.get(behaviour.role, 0) if behaviour.role else 0,
            soccer_symbol=behaviour.soccer_symbol, kick_target_mm=behaviour.kick_target_field_mm)

    def sent_quality(self, pose: RobotPose) -> float:
        """The pose quality the teammates get: the self-locator's, lowered while the robot's
        side is unconfirmed (symmetry confidence 0: since it switched to its mirror twin; its teammates then give its ball and pose little weight, else a robot that
        switched wrongly would pull them over)."""
        unconfirmed = pose.symmetry_confidence <= 0.0
        return pose.quality * (self.params.unsure_side_quality if unconfirmed else 1.0)

    def _observations(self, robot_map: RobotMap, pose: RobotPose
                      ) -> tuple[team_message.RobotObservation, ...]:
        """The tracked robots, freshest (in the wire's age steps), then nearest first."""
        x, y = pose.pose_field.x_mm, pose.pose_field.y_mm
        unit = team_message.OBSERVATION_AGE_UNIT_MS
        robots = sorted(robot_map.robots, key=lambda r: (
            r.age_ms // unit, math.hypot(r.position_field_mm[0] - x, r.position_field_mm[1] - y)))
        own = self.context.team
        return tuple(team_message.RobotObservation(
            x_mm=r.position_field_mm[0], y_mm=r.position_field_mm[1],
            team=(team_message.TEAM_UNKNOWN if r.team == 0 else
                  team_message.TEAM_OWN if r.team == own else team_message.TEAM_OPPONENT),
            fallen=r.fallen, age_ms=r.age_ms,
            std_mm=math.sqrt((r.covariance_field_mm2[0] + r.covariance_field_mm2[2]) / 2.0))
            for r in robots[:team_message.MAX_OBSERVATIONS])

    def _changed(self, message: team_message.TeamMessage) -> bool:
        said = self._last_said
        if said is None:
            return True
        p = self.params
        said_ball = 0 <= said.ball_age_ms <= p.ball_lost_ms
        has_ball = 0 <= message.ball_age_ms <= p.ball_lost_ms
        playing_ball = message.soccer_symbol in _BALL_PLAYING
        return (said_ball != has_ball or said.fallen != message.fallen
                or said.role != message.role
                or (said.soccer_symbol in _BALL_PLAYING) != playing_ball
                or (has_ball and math.hypot(message.ball_x_mm - said.ball_x_mm,
                                            message.ball_y_mm - said.ball_y_mm) > p.ball_change_mm)
                or math.hypot(message.x_mm - said.x_mm, message.y_mm - said.y_mm) > p.pose_change_mm)
