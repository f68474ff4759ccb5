"""The body's option graph: game states, roles and the basic skills (report ch. 4).

Layers, root first:

- ``play_soccer`` (global functions): the game state and penalties choose stand, walk to the
  kick-off position (Ready) or play (Playing);
- ``play_role`` (action selection): the role of RoleAssignment;
- ``striker``, ``goalie``, ``field_position`` (basic behaviours);
- ``kick_ball``, ``search_ball``, ``walk_to_pose``, ``stand`` (motion control: they set the
  MotionRequest).

Soccer symbols (teamcomm SoccerSymbol) are set by the state that knows what the robot
does. The walk takes a request about 1 s late (the motion engine's preview), so decisions
that end a walk use the after-preview pose. Every option reads only the input symbols.
"""

from __future__ import annotations

import math

from match_runtime.messages import KickRequest, Pose2D
from robot_agent.behaviour.option_graph import (
    Option,
    OptionGraph,
    OptionParams,
    common_transition,
    initial_state,
    state,
    target_state,
)
from robot_agent.behaviour.path_planner import PathPlanner
from robot_agent.behaviour.symbols import BehaviourInputs as In
from robot_agent.behaviour.symbols import BehaviourOutputs as Out
from robot_agent.geometry import pose_to_local, to_parent, wrap_angle
from robot_agent.representations import MotionRequest, Speed2D
from teamcomm.team_message import SoccerSymbol

PLANNER = PathPlanner()  # stateless: one for all robots of the process
OPPONENT_SET_PLAY_DISTANCE_MM = 900.0  # rules: 0.75 m, plus a margin
KICK_RANGE_MM = 3000.0  # about how far a kick takes the ball (the kick target sent)


def _game_state(f) -> str:
    game = f.inputs.game
    if game.penalized:
        return "penalized"
    return game.state if game.state in ("ready", "playing") else "waiting"


# --------------------------------------------------------------------------- global functions
class PlaySoccer(Option[In, Out]):
    """Root: what the game state allows."""

    @common_transition(to=("penalized", "waiting", "ready", "playing"))
    def game_state(self, f):
        return _game_state(f)

    @initial_state(calls=("stand",))
    class waiting:  # initial, set, finished, standby
        def action(self, f):
            f.outputs.soccer_symbol = SoccerSymbol.STANDING
            f.call("stand")

    @state(calls=("stand",))
    class penalized:
        def action(self, f):
            f.outputs.soccer_symbol = SoccerSymbol.NONE
            f.call("stand")

    @state(calls=("ready_position",))
    class ready:
        def action(self, f):
            f.call("ready_position")

    @state(calls=("play_role",))
    class playing:
        def action(self, f):
            f.call("play_role")


class ReadyPosition(Option[In, Out]):
    """Ready: walk to the kick-off position of the formation; when Ready is about to end
    and the robot stands legally already, stop there (a robot still walking when Set
    begins is penalized for moving in Set: the walk needs about a second to stop)."""

    class Params(OptionParams):
        stop_before_end_s: int = 3  # the GameController's Ready seconds left

    @common_transition(to=("walk", "stop"))
    def time_left(self, f):
        i = f.inputs
        ending = 0 < i.game.secondary_time <= f.params.stop_before_end_s
        return "stop" if ending and i.legal_for_set(i.after_preview) else "walk"

    @initial_state(calls=("walk_to_pose",))
    class walk:
        def action(self, f):
            target = f.inputs.kickoff_target
            f.outputs.soccer_symbol = SoccerSymbol.POSITIONING
            f.call("walk_to_pose", x_mm=target.x_mm, y_mm=target.y_mm, theta_rad=target.theta_rad)

    @state(calls=("stand",))
    class stop:
        def action(self, f):
            f.outputs.soccer_symbol = SoccerSymbol.STANDING
            f.call("stand")


class PlayRole(Option[In, Out]):
    """Action selection: the role this robot has in the team's assignment."""

    @common_transition(to=("striker", "goalie", "field_player"))
    def role(self, f):
        role = f.inputs.roles.role
        return role if role in ("striker", "goalie") else "field_player"

    @initial_state(calls=("striker",))
    class striker:
        def action(self, f):
            f.call("striker")

    @state(calls=("goalie",))
    class goalie:
        def action(self, f):
            f.call("goalie")

    @state(calls=("field_position",))
    class field_player:
        def action(self, f):
            f.call("field_position")


# --------------------------------------------------------------------------- basic behaviours
class Striker(Option[In, Out]):
    """Play the ball: kick it towards the opponent goal; search it when nobody knows it; in
    the opponent's set play (and its kick-off until the ball is free) wait at the legal
    distance on the own goal's side."""

    @common_transition(to=("search", "wait_legal", "play_ball"))
    def ball_known(self, f):
        if f.inputs.ball_field_mm is None:
            return "search"
        return "wait_legal" if f.inputs.opponent_set_play else "play_ball"

    @initial_state(calls=("kick_ball",))
    class play_ball:
        def action(self, f):
            f.call("kick_ball")

    @state(calls=("search_ball",))
    class search:
        def action(self, f):
            f.call("search_ball")

    @state(calls=("walk_to_pose",))
    class wait_legal:
        def action(self, f):
            i = f.inputs
            bx, by = i.ball_field_mm
            gx, gy = i.own_goal_mm
            d = math.hypot(gx - bx, gy - by) or 1.0
            x = bx + (gx - bx) / d * OPPONENT_SET_PLAY_DISTANCE_MM
            y = by + (gy - by) / d * OPPONENT_SET_PLAY_DISTANCE_MM
            f.outputs.soccer_symbol = SoccerSymbol.DEFENDING
            f.call("walk_to_pose", x_mm=x, y_mm=y, theta_rad=math.atan2(by - y, bx - x),
                   avoid_ball=True)


class Goalie(Option[In, Out]):
    """Guard the goal on the line from the ball to the goal centre; clear a ball that comes
    close into the own penalty area."""

    class Params(OptionParams):
        depth_mm: float = 300.0  # in front of the goal line
        clear_distance_mm: float = 1200.0  # a ball this close to the goalie ...
        clear_exit_distance_mm: float = 1800.0  # ... until it is this far

    @common_transition(to=("guard", "clear"))
    def ball_close(self, f):
        i = f.inputs
        if i.ball_field_mm is None or i.opponent_set_play:
            return "guard"
        distance = i.distance_to(i.ball_field_mm)
        if distance < f.params.clear_distance_mm and i.tactics.ball_in_own_penalty_area:
            return "clear"
        if f.state == "clear" and distance < f.params.clear_exit_distance_mm:
            return "clear"
        return "guard"

    @initial_state(calls=("walk_to_pose",))
    class guard:
        def action(self, f):
            i = f.inputs
            gx, gy = i.own_goal_mm
            x, y, facing = gx + i.attack * f.params.depth_mm, 0.0, 0.0 if i.attack > 0 else math.pi
            if i.ball_field_mm is not None:
                bx, by = i.ball_field_mm
                limit = i.field.goal_inner_width_mm / 2.0
                # on the line from the goal centre to the ball, depth_mm out
                along = (bx - gx) * i.attack
                y = max(-limit, min(limit, by * f.params.depth_mm / max(along, f.params.depth_mm)))
                facing = math.atan2(by - y, bx - x)
            f.outputs.soccer_symbol = SoccerSymbol.GUARDING_GOAL
            f.call("walk_to_pose", x_mm=x, y_mm=y, theta_rad=facing, field_player=False)

    @state(calls=("kick_ball",))
    class clear:
        def action(self, f):
            f.call("kick_ball")


class FieldPosition(Option[In, Out]):
    """Supporter and defender: the formation position of the role assignment, facing the
    ball; kept clear of the robot playing the ball by the assignment's positions."""

    @common_transition(to=("positioning", "no_slot"))
    def slot(self, f):
        return "positioning" if f.inputs.roles.target_field_mm is not None else "no_slot"

    @state(calls=("stand",))
    class no_slot:
        def action(self, f):
            f.call("stand")

    @initial_state(calls=("walk_to_pose",))
    class positioning:
        def action(self, f):
            i = f.inputs
            x, y = i.roles.target_field_mm
            look = i.ball_field_mm or (0.0, 0.0)
            f.outputs.soccer_symbol = (SoccerSymbol.DEFENDING if i.roles.role == "defender"
                                       else SoccerSymbol.POSITIONING)
            f.call("walk_to_pose", x_mm=x, y_mm=y,
                   theta_rad=math.atan2(look[1] - y, look[0] - x), avoid_ball=True)


# --------------------------------------------------------------------------- skills
class KickBall(Option[In, Out]):
    """Walk to the kick pose behind the ball (the ball before one foot, facing the goal),
    passing the ball at the side when the robot is in front of it; kick once there."""

    class Params(OptionParams):
        kick_ball_x_mm: float = 155.0  # the ball this far ahead of the robot (robot frame) ...
        kick_ball_y_mm: float = 60.0  # ... and this far to the side, before the kicking foot
        tolerance_x_mm: float = 40.0  # kick when the after-preview pose is this close ...
        tolerance_y_mm: float = 30.0
        tolerance_rad: float = 0.2
        keep_factor: float = 2.0  # ... and abort only beyond this times the tolerances
        around_lateral_mm: float = 350.0  # detour beside the ball when in front of it
        behind_ball_mm: float = 400.0
        kick_speed_mmps: float = 2500.0
        kick_timeout_ms: int = 2000  # the engine did not start the kick: approach again
        duel_distance_mm: float = 700.0  # a robot this near the ball, ahead of it, blocks
        duel_turn_rad: float = 0.8  # ... so the kick goes this far past it

    @staticmethod
    def _kick_heading(f) -> float:
        """Towards the free part of the goal; with the shot blocked by a robot right at the
        ball (a duel: kicking into it only bounces the ball back), past that robot on the
        side it leaves free, ``duel_turn_rad`` off the line to the goal."""
        i, p = f.inputs, f.params
        bx, by = i.ball_field_mm
        if i.tactics.shot_on_goal_possible:
            tx, ty = i.tactics.shot_target_field_mm
            return math.atan2(ty - by, tx - bx)
        gx, gy = i.opponent_goal_mm
        heading = math.atan2(gy - by, gx - bx)
        blocker = None
        for robot in i.robots:
            rx, ry = robot.position_field_mm[0] - bx, robot.position_field_mm[1] - by
            distance = math.hypot(rx, ry)
            ahead = rx * math.cos(heading) + ry * math.sin(heading)
            if distance < p.duel_distance_mm and ahead > 0.0 and (
                    blocker is None or distance < blocker[0]):
                blocker = (distance, -rx * math.sin(heading) + ry * math.cos(heading))
        if blocker is None:
            return heading
        return wrap_angle(heading - math.copysign(p.duel_turn_rad, blocker[1] or 1.0))

    @staticmethod
    def _geometry(f):
        """(kick pose, kick heading, along, lateral, unit kick direction) for this frame."""
        i, p = f.inputs, f.params
        bx, by = i.ball_field_mm
        heading = KickBall._kick_heading(f)
        dx, dy = math.cos(heading), math.sin(heading)
        rx, ry = i.pose.x_mm - bx, i.pose.y_mm - by
        along, lateral = rx * dx + ry * dy, -rx * dy + ry * dx
        foot = 1.0 if lateral <= 0.0 else -1.0
        kick_pose = Pose2D(*to_parent(Pose2D(bx, by, heading), -p.kick_ball_x_mm,
                                      -foot * p.kick_ball_y_mm), heading)
        return kick_pose, heading, along, lateral, (dx, dy)

    @staticmethod
    def _error(f, kick_pose: Pose2D, scale: float) -> bool:
        p = f.params
        error = pose_to_local(kick_pose, f.inputs.after_preview)
        return (abs(error.x_mm) <= p.tolerance_x_mm * scale
                and abs(error.y_mm) <= p.tolerance_y_mm * scale
                and abs(error.theta_rad) <= p.tolerance_rad * scale)

    @initial_state(to=("around", "kick"), calls=("walk_to_pose",))
    class approach:
        def transition(self, f):
            kick_pose, _, along, lateral, _ = KickBall._geometry(f)
            if along > -f.params.kick_ball_x_mm / 2.0 and abs(lateral) < f.params.around_lateral_mm:
                return "around"
            return "kick" if KickBall._error(f, kick_pose, 1.0) else None

        def action(self, f):
            kick_pose = KickBall._geometry(f)[0]
            f.outputs.soccer_symbol = SoccerSymbol.GOING_TO_BALL
            f.call("walk_to_pose", x_mm=kick_pose.x_mm, y_mm=kick_pose.y_mm,
                   theta_rad=kick_pose.theta_rad, precise=True)

    @state(to=("approach",), calls=("walk_to_pose",))
    class around:
        def transition(self, f):
            _, _, along, lateral, _ = KickBall._geometry(f)
            behind = along <= -f.params.kick_ball_x_mm / 2.0
            return "approach" if behind or abs(lateral) >= f.params.around_lateral_mm else None

        def action(self, f):
            p = f.params
            _, heading, _, lateral, (dx, dy) = KickBall._geometry(f)
            bx, by = f.inputs.ball_field_mm
            side = 1.0 if lateral >= 0.0 else -1.0
            x = bx - dy * side * p.around_lateral_mm - dx * p.behind_ball_mm / 2.0
            y = by + dx * side * p.around_lateral_mm - dy * p.behind_ball_mm / 2.0
            f.outputs.soccer_symbol = SoccerSymbol.GOING_TO_BALL
            f.call("walk_to_pose", x_mm=x, y_mm=y, theta_rad=heading, avoid_ball=True)

    @state(to=("kicking", "approach"), calls=("kick",))
    class kick:
        def transition(self, f):
            if f.inputs.engine.motion == "kick":
                return "kicking"
            kick_pose = KickBall._geometry(f)[0]
            if f.state_time_ms > f.params.kick_timeout_ms or \
                    not KickBall._error(f, kick_pose, f.params.keep_factor):
                return "approach"
            return None

        def action(self, f):
            _, heading, _, _, (dx, dy) = KickBall._geometry(f)
            bx, by = f.inputs.ball_field_mm
            f.outputs.soccer_symbol = SoccerSymbol.KICKING
            f.outputs.kick_target_field_mm = (bx + dx * KICK_RANGE_MM, by + dy * KICK_RANGE_MM)
            f.call("kick", direction_robot_rad=wrap_angle(heading - f.inputs.after_preview.theta_rad),
                   speed_mmps=f.params.kick_speed_mmps)

    @state(to=("kicked",), calls=("kick",))
    class kicking:  # keep the request until the engine walks again
        def transition(self, f):
            return "kicked" if f.inputs.engine.motion != "kick" else None

        def action(self, f):
            f.outputs.soccer_symbol = SoccerSymbol.KICKING
            f.call("kick", direction_robot_rad=0.0, speed_mmps=f.params.kick_speed_mmps)

    @target_state(to=("approach",), calls=("stand",))
    class kicked:  # one frame of another request: the engine re-arms the kick
        def transition(self, f):
            return "approach"

        def action(self, f):
            f.call("stand")


class SearchBall(Option[In, Out]):
    """Nobody knows the ball: stand while the head scans, then turn on the spot towards the
    side it was last seen on."""

    class Params(OptionParams):
        look_ms: int = 4000
        turn_radps: float = 0.8

    @initial_state(to=("turn",), calls=("stand",))
    class look:
        def transition(self, f):
            return "turn" if f.state_time_ms >= f.params.look_ms else None

        def action(self, f):
            f.outputs.soccer_symbol = SoccerSymbol.SEARCHING_BALL
            f.call("stand")

    @state(calls=("walk_at_speed",))
    class turn:
        def action(self, f):
            ball = f.inputs.ball
            side = -1.0 if ball.known and ball.position_robot_mm[1] < 0.0 else 1.0
            f.outputs.soccer_symbol = SoccerSymbol.SEARCHING_BALL
            f.call("walk_at_speed", turn_radps=side * f.params.turn_radps)


class WalkToPose(Option[In, Out]):
    """Go to a field pose around the robots (and the ball, when asked): the potential-field
    planner's direction at the after-preview pose gives a waypoint ``waypoint_mm`` ahead
    on the way, which the walk approaches with its own target control (a speed request
    would come 1 s late, and turning on it swings); the target itself once it is that
    close and nothing is in the way. Stand once the after-preview pose is there (target
    state; never for ``precise`` approaches such as the kick pose, which end elsewhere)."""

    class Params(OptionParams):
        x_mm: float
        y_mm: float
        theta_rad: float
        avoid_ball: bool = False
        field_player: bool = True  # the own penalty area repels
        precise: bool = False
        waypoint_mm: float = 500.0
        heading_near_mm: float = 300.0  # closer: the target's heading; farther than
        heading_far_mm: float = 1000.0  # this: the heading of the way (blend between)
        stand_within_mm: float = 80.0
        stand_within_rad: float = 0.15
        walk_on_mm: float = 250.0  # standing: walk again beyond this (hysteresis)

    @staticmethod
    def _off(f) -> tuple[float, float]:
        p, at = f.params, f.inputs.after_preview
        return (math.hypot(p.x_mm - at.x_mm, p.y_mm - at.y_mm),
                abs(wrap_angle(p.theta_rad - at.theta_rad)))

    @initial_state(to=("there",), calls=("walk_to",))
    class going:
        def transition(self, f):
            distance, angle = WalkToPose._off(f)
            there = distance <= f.params.stand_within_mm and angle <= f.params.stand_within_rad
            return "there" if there and not f.params.precise else None

        def action(self, f):
            i, p = f.inputs, f.params
            target = Pose2D(p.x_mm, p.y_mm, p.theta_rad)
            # the own penalty area repels field players, unless the target is in it (the
            # goalie's kick-off spot)
            keep_out = p.field_player and i.field.penalty_area_side(p.x_mm, p.y_mm) != -i.attack
            plan = PLANNER.plan(i.pose, target, i.robots, after_preview_robot=i.engine.after_preview_robot,
                                ball_field_mm=i.ball_field_mm if p.avoid_ball else None,
                                own_penalty_area_side=-i.attack if keep_out else 0)
            free = plan.look_at == "target"
            f.outputs.head_look_at_field_mm = None if free else plan.look_at_field_mm
            at = i.after_preview
            distance = math.hypot(p.x_mm - at.x_mm, p.y_mm - at.y_mm)
            if distance > p.waypoint_mm or not free:
                direction = plan.direction_field_rad
                ahead = min(distance, p.waypoint_mm)
                blend = min(max((distance - p.heading_near_mm)
                                / (p.heading_far_mm - p.heading_near_mm), 0.0), 1.0)
                target = Pose2D(at.x_mm + ahead * math.cos(direction),
                                at.y_mm + ahead * math.sin(direction),
                                wrap_angle(p.theta_rad + blend * wrap_angle(direction - p.theta_rad)))
            local = pose_to_local(i.pose, target)
            f.call("walk_to", x_mm=local.x_mm, y_mm=local.y_mm, theta_rad=local.theta_rad)

    @target_state(to=("going",), calls=("stand",))
    class there:
        def transition(self, f):
            distance, angle = WalkToPose._off(f)
            return "going" if distance > f.params.walk_on_mm or angle > 3 * f.params.stand_within_rad \
                else None

        def action(self, f):
            f.call("stand")


class Stand(Option[In, Out]):
    @initial_state
    class standing:
        def action(self, f):
            f.outputs.motion = MotionRequest(kind="stand")


class WalkAtSpeed(Option[In, Out]):
    class Params(OptionParams):
        x_mmps: float = 0.0
        y_mmps: float = 0.0
        turn_radps: float = 0.0

    @initial_state
    class walking:
        def action(self, f):
            p = f.params
            f.outputs.motion = MotionRequest(kind="walk_speed",
                                             speed_robot=Speed2D(p.x_mmps, p.y_mmps, p.turn_radps))


class WalkTo(Option[In, Out]):
    """The walking engine's own approach to a pose relative to the robot now."""

    class Params(OptionParams):
        x_mm: float
        y_mm: float
        theta_rad: float

    @initial_state
    class walking:
        def action(self, f):
            p = f.params
            f.outputs.motion = MotionRequest(kind="walk_to",
                                             target_robot=Pose2D(p.x_mm, p.y_mm, p.theta_rad))


class Kick(Option[In, Out]):
    class Params(OptionParams):
        direction_robot_rad: float
        speed_mmps: float

    @initial_state
    class kicking:
        def action(self, f):
            p = f.params
            f.outputs.motion = MotionRequest(kind="kick",
                                             kick=KickRequest(p.direction_robot_rad, p.speed_mmps))


SOCCER_GRAPH = OptionGraph(
    [PlaySoccer, ReadyPosition, PlayRole, Striker, Goalie, FieldPosition, KickBall, SearchBall, WalkToPose,
     Stand, WalkAtSpeed, WalkTo, Kick], root="play_soccer")
