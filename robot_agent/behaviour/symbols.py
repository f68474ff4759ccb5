"""The behaviour's input and output symbols: what the options read and what they set.

Input symbols are the robot's beliefs of this cognition frame (representations) plus a few
derived values computed once per frame, so that options stay short decisions; output
symbols are the requests the behaviour module turns into its representations. Field
frame, mm, rad, sim ms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from match_runtime.field import FieldDimensions, attack_direction, kickoff_pose
from match_runtime.messages import Pose2D
from robot_agent.geometry import compose, wrap_angle
from robot_agent.representations import (
    BallModel,
    GameState,
    MotionEngineState,
    MotionRequest,
    RoleAssignment,
    TacticSymbols,
    TeamBallModel,
    TrackedRobot,
    Vec2,
)
from teamcomm.team_message import SoccerSymbol

LEGAL_MARGIN_MM = 250.0  # a robot counts as where it is, give or take its body and the walk
KICKOFF_STRIKER_MM = 300.0  # the kicking team's striker: this far behind the centre spot
KICKOFF_OUTSIDE_CIRCLE_MM = 300.0  # the other one: this far outside the centre circle


@dataclass(frozen=True, slots=True)
class BehaviourInputs:
    now_ms: int
    team: int  # match team 1 or 2
    player: int
    field: FieldDimensions
    attack: int  # +1: this team attacks the goal at +x now (the sides switch at half-time)
    game: GameState
    pose: Pose2D  # believed own pose (field frame)
    pose_quality: float  # 0 lost .. 1 certain
    ball: BallModel
    team_ball: TeamBallModel
    ball_field_mm: Vec2 | None  # own ball while fresh, else the team ball, else None
    engine: MotionEngineState
    robots: tuple[TrackedRobot, ...]  # the team robot map (obstacles)
    roles: RoleAssignment
    tactics: TacticSymbols

    @property
    def after_preview(self) -> Pose2D:
        """Where the robot will be when a request made now takes effect (field frame)."""
        return compose(self.pose, self.engine.after_preview_robot)

    @property
    def opponent_goal_mm(self) -> Vec2:
        return (self.attack * self.field.half_length_mm, 0.0)

    @property
    def own_goal_mm(self) -> Vec2:
        return (-self.attack * self.field.half_length_mm, 0.0)

    def distance_to(self, point_mm: Vec2) -> float:
        return math.hypot(point_mm[0] - self.pose.x_mm, point_mm[1] - self.pose.y_mm)

    @property
    def kickoff_target(self) -> Pose2D:
        """Where to stand for the kick-off, by role: the striker just behind the ball when
        the team kicks off, else outside the centre circle; supporters and defenders in
        their formation slot, facing the centre; the goalie (and a robot without a role) at
        its kickoff_pose, on the side the team defends now (kickoff_pose has team 1
        defending -x: mirrored after half-time)."""
        facing = 0.0 if self.attack > 0 else math.pi
        role, slot = self.roles.role, self.roles.target_field_mm
        if role == "striker":
            back = KICKOFF_STRIKER_MM if self.own_set_play else \
                self.field.centre_circle_diameter_mm / 2 + KICKOFF_OUTSIDE_CIRCLE_MM
            return Pose2D(-self.attack * back, 0.0, facing)
        if role in ("supporter", "defender") and slot is not None:
            return Pose2D(slot[0], slot[1], math.atan2(-slot[1], -slot[0]))
        player = 1 if role == "goalie" else self.player
        pose = kickoff_pose(self.team, player, self.game.kicking_team, self.field)
        if self.attack == attack_direction(self.team):
            return pose
        return Pose2D(-pose.x_mm, -pose.y_mm, wrap_angle(pose.theta_rad + math.pi))

    @property
    def own_set_play(self) -> bool:
        """A set play (or kick-off) this team takes."""
        return self.game.kicking_team == self.team

    @property
    def opponent_set_play(self) -> bool:
        """The opponent's set play, or its kick-off before the ball is free (the GameController
        counts the kick-off's seconds down in Playing): keep the legal distance from the ball."""
        game = self.game
        if game.kicking_team in (0, self.team) or game.state != "playing":
            return False
        return game.set_play != "none" or game.secondary_time > 0

    def legal_for_set(self, pose: Pose2D) -> bool:
        """Whether standing at ``pose`` is legal at the start of Set: in the own half (a margin
        inside), and outside the centre circle unless this team kicks off."""
        margin = LEGAL_MARGIN_MM
        if pose.x_mm * self.attack > -margin:
            return False
        if self.own_set_play:
            return True
        radius = self.field.centre_circle_diameter_mm / 2
        return math.hypot(pose.x_mm, pose.y_mm) > radius + margin


@dataclass(slots=True)
class BehaviourOutputs:
    motion: MotionRequest = MotionRequest()
    soccer_symbol: SoccerSymbol = SoccerSymbol.NONE
    head_look_at_field_mm: Vec2 | None = None  # None: the head option decides alone
    head_yaw_rad: float = 0.0
    kick_target_field_mm: Vec2 | None = None
