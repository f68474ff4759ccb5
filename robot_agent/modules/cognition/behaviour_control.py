"""BehaviourControl: a simple striker behaviour (to be replaced by an XABSL-style one).

Initial, Set, Finished, Standby or penalized: stand. Ready: walk to the kick-off pose.
Playing: player 1 keeps goal, between the ball and the goal centre, facing the ball;
of the others, the one closest to the ball (by its own estimate and its teammates'
messages, with hysteresis) is the striker: it walks to the kick pose behind the ball
(the ball before one foot, facing along the line from the ball to the opponent goal),
passing the ball at the side when it is in front of it, and kicks towards the goal. The
others keep a supporting position behind the ball. Without any ball knowledge the
striker stands while the head scans, then turns on the spot. The head looks at the own
ball while it is fresh; else at the teammates' ball for 1 s, then 1 s where that ball would
be seen from the mirrored pose (so that a mirrored belief meets the ball), then it scans.

The walk takes a request about 1 s late (the motion engine's preview), so decisions that
end a walk use the pose the robot will have then (``MotionEngineState.after_preview_robot``
composed onto the believed pose): stand when that pose is at the target, kick when it is
at the kick pose (the engine stops, then kicks once; the kick re-arms when the engine is
back in the walk). Walk targets stay poses relative to the robot now.
Only the robot's beliefs are used (RobotPose, BallModel, TeammateData, and what its own
motion engine plans), never truth. Provides the MotionRequest and the role
(BehaviourStatus).
"""

from __future__ import annotations

import math

from msgspec import Struct

from match_runtime.field import attack_direction, kickoff_pose
from match_runtime.messages import KickRequest, Pose2D
from robot_agent.framework import Inputs, Module, ModuleContext
from robot_agent.geometry import compose, pose_to_local, to_local, to_parent, wrap_angle
from robot_agent.representations import (
    BallModel,
    BehaviourStatus,
    FrameInfo,
    GameState,
    MotionEngineState,
    MotionRequest,
    RobotPose,
    Speed2D,
    TeammateData,
)

_STAND = MotionRequest(kind="stand")
KEEPER = 1


class BehaviourParameters(Struct, frozen=True, forbid_unknown_fields=True):
    ball_lost_ms: int = 3000  # own ball estimate usable for this long after last seen
    teammate_timeout_ms: int = 3000  # a teammate silent for longer is not considered
    teammate_ball_max_age_ms: int = 3000  # at our time: age at sending + time since
    striker_hysteresis_mm: float = 300.0  # the current striker counts as this much closer
    behind_ball_mm: float = 400.0  # detour point half this far behind the ball
    kick_ball_x_mm: float = 155.0  # kick pose: the ball this far ahead (robot frame) ...
    kick_ball_y_mm: float = 60.0  # ... and this far to the side, before the kicking foot
    kick_tolerance_x_mm: float = 40.0  # kick when the after-preview pose is this close
    kick_tolerance_y_mm: float = 30.0  # to the kick pose ...
    kick_tolerance_rad: float = 0.2  # ... and faces the goal this well
    keep_kicking_factor: float = 2.0  # tolerances grow by this once the kick is requested
    kick_speed_mmps: float = 2500.0  # requested ball speed
    avoid_ball_lateral_mm: float = 350.0  # detour beside the ball when in front of it
    face_target_distance_mm: float = 600.0  # further away: walk facing the target point
    position_tolerance_mm: float = 80.0  # ready / support / keeper: stand when this close
    angle_tolerance_rad: float = 0.15
    keeper_depth_mm: float = 300.0  # in front of the own goal line
    support_distance_mm: float = 1500.0  # behind the ball, towards the own goal
    support_lateral_mm: float = 1000.0
    field_margin_mm: float = 200.0  # positions are kept this far inside the field lines
    search_turn_radps: float = 0.8
    search_look_ms: int = 4000  # searching: first stand and scan with the head, then turn
    head_ball_max_age_ms: int = 1000  # look at the ball estimate while it is this fresh
    head_scan_amplitude_rad: float = 1.0
    head_scan_period_ms: int = 4000
    head_team_ball_look_ms: int = 1000  # the team's ball not seen after looking this long:
    # the own pose may be mirrored, so look where the ball would be then (the team ball
    # mirrored through the centre) as long, then scan one period, then look again
    head_yaw_limit_rad: float = 2.0

    def __post_init__(self) -> None:
        for name in self.__struct_fields__:
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0")


class BehaviourControl(Module):
    REQUIRES = (GameState, RobotPose, BallModel, TeammateData, FrameInfo, MotionEngineState)
    PROVIDES = (MotionRequest, BehaviourStatus)
    Parameters = BehaviourParameters
    DEBUG_OUTPUTS = ("decision",)

    def __init__(self, params: BehaviourParameters, context: ModuleContext) -> None:
        super().__init__(params, context)
        field = context.field
        self.attack = attack_direction(context.team)
        self.opponent_goal = (self.attack * field.half_length_mm, 0.0)
        self.own_goal = (-self.attack * field.half_length_mm, 0.0)
        self.striker = False
        self.kicking = False  # the kick is requested
        self._kick_seen = False  # the engine has been kicking since the request
        self.decision = ""
        self._search_since_ms: int | None = None
        self._team_ball_since_ms: int | None = None  # looking for the team's ball since
        self._engine = MotionEngineState()

    def provide(self, inputs: Inputs) -> tuple[MotionRequest, BehaviourStatus]:
        game = inputs[GameState]
        pose = inputs[RobotPose]
        ball = inputs[BallModel]
        now = inputs[FrameInfo].time_ms
        self._engine = inputs[MotionEngineState]
        role: str | None = None
        if game.penalized or game.state in ("initial", "set", "finished", "standby"):
            self.decision = "penalized" if game.penalized else game.state
            request = _STAND
            self.striker = self.kicking = False
        elif game.state == "ready":
            self.decision = "ready"
            target = kickoff_pose(self.context.team, self.context.player, game.kicking_team,
                                  self.context.field)
            request = self._walk_to(pose.pose_field, target, stop_when_close=True)
            self.striker = self.kicking = False
        else:
            role, request = self._playing(pose.pose_field, ball, inputs[TeammateData], now)
        request = _with_head(request, self._head_yaw(pose.pose_field, ball, inputs[TeammateData], now))
        if self.debug_requested("decision"):
            self.debug("decision", self.decision)
        return request, BehaviourStatus(role=role)

    # ----------------------------------------------------------------------- playing
    def _playing(self, pose: Pose2D, ball: BallModel, team: TeammateData, now: int
                 ) -> tuple[str, MotionRequest]:
        ball_field = self._ball_field(ball, team, now)
        if self.context.player == KEEPER:
            self.decision = "keeper"
            return "keeper", self._keeper(pose, ball_field)
        self.striker = self._is_striker(pose, ball, team, now, ball_field)
        if not self.striker:
            self.kicking = False
            self.decision = "support"
            return "supporter", self._support(pose, ball_field)
        if ball_field is None:
            self.kicking = False
            return "striker", self._search(ball, now)
        self._search_since_ms = None
        return "striker", self._strike(pose, ball_field)

    def _search(self, ball: BallModel, now: int) -> MotionRequest:
        """Stand and scan first, then turn towards the side the ball was last seen on."""
        if self._search_since_ms is None:
            self._search_since_ms = now
        if now - self._search_since_ms < self.params.search_look_ms:
            self.decision = "search_look"
            return _STAND
        self.decision = "search_turn"
        side = -1.0 if ball.known and ball.position_robot_mm[1] < 0.0 else 1.0
        return MotionRequest(kind="walk_speed",
                             speed_robot=Speed2D(0.0, 0.0, side * self.params.search_turn_radps))

    def _ball_field(self, ball: BallModel, team: TeammateData, now: int) -> tuple[float, float] | None:
        """Own ball while usable, else the freshest teammate ball, else None."""
        if ball.known and ball.age_ms <= self.params.ball_lost_ms:
            return ball.position_field_mm
        best, best_age = None, math.inf
        for mate in self._fresh_teammates(team, now):
            age = self._teammate_ball_age(mate, now)
            if age is not None and age < best_age:
                best, best_age = mate.ball_field_mm, age
        return best

    def _fresh_teammates(self, team: TeammateData, now: int):
        return [mate for mate in team.teammates
                if now - mate.received_ms <= self.params.teammate_timeout_ms and not mate.fallen]

    def _teammate_ball_age(self, mate, now: int) -> int | None:
        if mate.ball_field_mm is None or mate.ball_age_ms < 0:
            return None
        age = mate.ball_age_ms + max(now - mate.sent_ms, 0)
        return age if age <= self.params.teammate_ball_max_age_ms else None

    def _is_striker(self, pose: Pose2D, ball: BallModel, team: TeammateData, now: int,
                    ball_field: tuple[float, float] | None) -> bool:
        if ball.known and ball.age_ms <= self.params.ball_lost_ms:
            mine = math.hypot(*ball.position_robot_mm)
        elif ball_field is not None:
            mine = math.hypot(ball_field[0] - pose.x_mm, ball_field[1] - pose.y_mm)
        else:
            mine = math.inf
        if self.striker and math.isfinite(mine):
            mine -= self.params.striker_hysteresis_mm
        for mate in self._fresh_teammates(team, now):
            if mate.player == KEEPER or self._teammate_ball_age(mate, now) is None:
                continue
            theirs = math.hypot(mate.ball_field_mm[0] - mate.pose_field.x_mm,
                                mate.ball_field_mm[1] - mate.pose_field.y_mm)
            if theirs < mine or (theirs == mine and mate.player < self.context.player):
                return False
        return True

    def _strike(self, pose: Pose2D, ball: tuple[float, float]) -> MotionRequest:
        p = self.params
        gx, gy = self.opponent_goal[0] - ball[0], self.opponent_goal[1] - ball[1]
        norm = math.hypot(gx, gy) or 1.0
        dx, dy = gx / norm, gy / norm  # unit vector ball -> goal
        heading = math.atan2(dy, dx)
        rx, ry = pose.x_mm - ball[0], pose.y_mm - ball[1]
        along = rx * dx + ry * dy  # < 0: behind the ball
        lateral = -rx * dy + ry * dx
        if along > -p.kick_ball_x_mm / 2.0 and abs(lateral) < p.avoid_ball_lateral_mm \
                and not self.kicking:
            self.decision = "around"  # in front of or beside the ball: pass it at the side
            side = 1.0 if lateral >= 0.0 else -1.0
            x = ball[0] - dy * side * p.avoid_ball_lateral_mm - dx * p.behind_ball_mm / 2.0
            y = ball[1] + dx * side * p.avoid_ball_lateral_mm - dy * p.behind_ball_mm / 2.0
            return self._walk_to(pose, Pose2D(x, y, heading))
        # The ball before the foot on the robot's side of the goal line (left foot: ball
        # to the left of the robot, the robot right of the line).
        foot = 1.0 if lateral <= 0.0 else -1.0
        kick_pose = Pose2D(*to_parent(Pose2D(ball[0], ball[1], heading),
                                      -p.kick_ball_x_mm, -foot * p.kick_ball_y_mm), heading)
        if self._kick_finished():
            self.kicking = False  # leave the kick for one cycle: the engine re-arms it
            self.decision = "kicked"
            return self._walk_to(pose, kick_pose)
        scale = p.keep_kicking_factor if self.kicking else 1.0
        predicted = self._after_preview(pose)
        error = pose_to_local(kick_pose, predicted)
        self.kicking = (self._kick_seen  # the engine kicks: keep the request to its end
                        or abs(error.x_mm) <= p.kick_tolerance_x_mm * scale
                        and abs(error.y_mm) <= p.kick_tolerance_y_mm * scale
                        and abs(error.theta_rad) <= p.kick_tolerance_rad * scale)
        if not self.kicking:
            self._kick_seen = False
            self.decision = "approach"
            return self._walk_to(pose, kick_pose)
        self.decision = "kick"
        return MotionRequest(kind="kick", kick=KickRequest(
            wrap_angle(heading - predicted.theta_rad), p.kick_speed_mmps))

    def _kick_finished(self) -> bool:
        """The engine has kicked since the kick was requested and is walking again."""
        if self.kicking and self._engine.motion == "kick":
            self._kick_seen = True
            return False
        finished = self.kicking and self._kick_seen
        if finished:
            self._kick_seen = False
        return finished

    def _after_preview(self, pose: Pose2D) -> Pose2D:
        """Where the robot will be when a request made now takes effect (field frame)."""
        return compose(pose, self._engine.after_preview_robot)

    def _keeper(self, pose: Pose2D, ball: tuple[float, float] | None) -> MotionRequest:
        field = self.context.field
        x = self.own_goal[0] + self.attack * self.params.keeper_depth_mm
        y = 0.0
        facing = 0.0 if self.attack > 0 else math.pi
        if ball is not None:
            limit = field.goal_inner_width_mm / 2.0
            y = max(-limit, min(limit, ball[1] * 0.5))
            facing = math.atan2(ball[1] - y, ball[0] - x)
        return self._walk_to(pose, Pose2D(x, y, facing), stop_when_close=True)

    def _support(self, pose: Pose2D, ball: tuple[float, float] | None) -> MotionRequest:
        if ball is None:
            return self._walk_to(pose, kickoff_pose(self.context.team, self.context.player, 0,
                                                    self.context.field), stop_when_close=True)
        p = self.params
        side = 1.0 if self.context.player % 2 == 0 else -1.0
        x, y = self._inside(ball[0] - self.attack * p.support_distance_mm,
                            ball[1] + side * p.support_lateral_mm)
        return self._walk_to(pose, Pose2D(x, y, math.atan2(ball[1] - y, ball[0] - x)),
                             stop_when_close=True)

    def _inside(self, x: float, y: float) -> tuple[float, float]:
        field, margin = self.context.field, self.params.field_margin_mm
        hx, hy = field.half_length_mm - margin, field.half_width_mm - margin
        return max(-hx, min(hx, x)), max(-hy, min(hy, y))

    # ----------------------------------------------------------------------- helpers
    def _walk_to(self, pose: Pose2D, target: Pose2D, stop_when_close: bool = False) -> MotionRequest:
        """walk_to the field pose; far away, face the target point while walking.
        ``stop_when_close``: stand once the after-preview pose is at the target."""
        p = self.params
        predicted = self._after_preview(pose) if stop_when_close else pose
        if (stop_when_close
                and math.hypot(target.x_mm - predicted.x_mm, target.y_mm - predicted.y_mm)
                <= p.position_tolerance_mm
                and abs(wrap_angle(target.theta_rad - predicted.theta_rad))
                <= p.angle_tolerance_rad):
            return _STAND
        distance = math.hypot(target.x_mm - pose.x_mm, target.y_mm - pose.y_mm)
        if distance > p.face_target_distance_mm:
            target = Pose2D(target.x_mm, target.y_mm,
                            math.atan2(target.y_mm - pose.y_mm, target.x_mm - pose.x_mm))
        return MotionRequest(kind="walk_to", target_robot=pose_to_local(pose, target))

    def _head_yaw(self, pose: Pose2D, ball: BallModel, team: TeammateData, now: int) -> float:
        p = self.params
        if ball.known and ball.age_ms <= p.head_ball_max_age_ms:
            self._team_ball_since_ms = None
            x, y = ball.position_robot_mm
        else:
            team_ball = self._ball_field(BallModel(), team, now)
            if self._team_ball_since_ms is None or team_ball is None:
                self._team_ball_since_ms = None if team_ball is None else now
            look = p.head_team_ball_look_ms
            cycle = -1 if team_ball is None else \
                (now - self._team_ball_since_ms) % (2 * look + p.head_scan_period_ms)
            if not 0 <= cycle < 2 * look:
                phase = (now % p.head_scan_period_ms) / p.head_scan_period_ms
                triangle = 4.0 * abs(phase - 0.5) - 1.0  # -1 .. 1 .. -1
                return p.head_scan_amplitude_rad * triangle
            sign = 1.0 if cycle < look else -1.0
            x, y = to_local(pose, sign * team_ball[0], sign * team_ball[1])
        return max(-p.head_yaw_limit_rad, min(p.head_yaw_limit_rad, math.atan2(y, x)))


def _with_head(request: MotionRequest, yaw: float) -> MotionRequest:
    return MotionRequest(kind=request.kind, speed_robot=request.speed_robot,
                         target_robot=request.target_robot, kick=request.kick, head_yaw_rad=yaw)

