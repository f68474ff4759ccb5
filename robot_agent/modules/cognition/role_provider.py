"""RoleProvider: goalie, striker, supporters and defenders from the team's shared picture.

Roles (Nao Devils 2011, 4.1; B-Human's time to the ball with a bonus for the current
striker): with one robot in the team it is a field player; from two, player 1 keeps goal
(while penalized nobody does). Of the field players (this robot unless penalized, and
every teammate heard from within ``teammate_timeout_ms``) the one with the smallest
estimated time to reach the ball and take the kick pose is the striker; the others take
the formation slots below, assigned by minimum total walking distance
(``linear_sum_assignment`` over robots and slots both in a fixed order, so that robots
with the same picture compute the same assignment)::

    field players  striker  supporters  defenders
    1              1        0           0
    2              1        0           1
    3              1        1           1
    4              1        1           2
    5              1        2           2
    6              1        2           3

Supporters stand behind the ball (towards the own goal) and beside it, one towards the
field's middle or two on both sides; defenders on the line from the own goal centre to
the ball, side by side. Slots stay inside the field and out of the own penalty area; in
Initial, Ready and Set the ball is taken at the centre spot and the slots are kept in the
own half outside the centre circle (the kick-off formation). The striker gets no slot.

Time to the ball (ms): walking distance to the kick pose / walking speed, the turn to the
walking direction and then to the kick heading / turning speed, the detour around the
ball when it lies on the straight path, a penalty while fallen, and one growing as the
pose quality falls. A teammate's comes from its last message (pose, quality, fallen) plus
``message_age_penalty`` per ms of message age beyond ``message_grace_ms``: a silent
teammate fades out of the striker role gradually, the same way in every robot, instead
of dropping out at a threshold some robots have passed and others not.

Stability and agreement under message loss: the current striker gets ``striker_bonus_ms``
(this robot when its last decision was striker; a teammate whose message says striker,
the bonus shrinking to 0 as that claim ages to ``claim_timeout_ms``); a new striker is
held for ``min_switch_ms``; ties go to the lower player number. A recent, not fallen,
striker claim of a teammate keeps every higher-numbered robot from being the striker (it
yields at once, and never takes the ball from it; observers see the same striker), and in
a double claim the lower-numbered robot gives the higher one's claim no bonus: a double
striker lasts until the higher-numbered one hears the other's claim, and a
lower-numbered striker hands over by its own comparison only, to a robot faster by more
than the bonus (which takes over once the hand-over message or ``claim_timeout_ms``
ends the claim: a short gap without a striker, never two).
Without any ball known, the striker stays whoever it was, else it is the field player
nearest the centre spot.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from msgspec import Struct
from scipy.optimize import linear_sum_assignment

from match_runtime.field import FieldDimensions, attack_direction
from match_runtime.messages import Pose2D
from robot_agent.framework import Inputs, Module, ModuleContext
from robot_agent.geometry import wrap_angle
from robot_agent.representations import (
    ROLE_CODES,
    BallModel,
    FallDownState,
    FrameInfo,
    GameState,
    RoleAssignment,
    RoleName,
    RobotPose,
    TeamBallModel,
    TeammateData,
    Vec2,
)

GOALIE = 1  # the rules' goalkeeper number
_KICKOFF_STATES = frozenset(("initial", "ready", "set"))
_STRIKER_CODE = ROLE_CODES["striker"]


class RoleParameters(Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    walk_speed_mmps: float = 220.0
    turn_speed_radps: float = 0.8
    kick_distance_mm: float = 200.0  # the kick pose: this far behind the ball, facing the goal
    near_kick_pose_mm: float = 400.0  # closer: only the turn to the kick heading counts
    ball_clearance_mm: float = 150.0  # the straight path passing the ball closer ...
    ball_detour_mm: float = 700.0  # ... costs up to this much more (around the ball)
    fallen_penalty_ms: float = 5000.0  # getting up
    pose_quality_penalty_ms: float = 4000.0  # at quality 0 (linear in 1 - quality)
    message_grace_ms: int = 1000  # a teammate's message this old counts as current
    message_age_penalty: float = 0.5  # ms of time added per ms of message age beyond
    teammate_timeout_ms: int = 10000  # a teammate silent for longer is no candidate
    striker_bonus_ms: float = 1000.0
    claim_timeout_ms: int = 8000  # a teammate's striker claim counts this long after sending
    min_switch_ms: int = 1000  # a new striker is kept at least this long
    team_ball_max_age_ms: int = 4000  # an older team ball counts as unknown
    supporter_depth_mm: float = 1200.0  # behind the ball, towards the own goal
    supporter_lateral_mm: float = 1200.0
    defender_distance_mm: float = 2300.0  # from the own goal centre towards the ball
    defender_spacing_mm: float = 900.0  # between defenders side by side
    field_margin_mm: float = 300.0  # slots this far inside the field lines
    penalty_area_margin_mm: float = 250.0  # slots this far outside the own penalty area
    kickoff_margin_mm: float = 300.0  # kick-off slots: this far inside the own half and
    # outside the centre circle

    def __post_init__(self) -> None:
        for name in self.__struct_fields__:
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0")
        if self.walk_speed_mmps <= 0 or self.turn_speed_radps <= 0:
            raise ValueError("walk_speed_mmps and turn_speed_radps must be > 0")
        if not 0 < self.ball_clearance_mm < self.kick_distance_mm:
            raise ValueError("ball_clearance_mm must be in (0, kick_distance_mm): a robot "
                             "walking to the kick pose from behind makes no detour")


def attack_sign(team: int, game: GameState) -> int:
    """+1 when the team attacks the goal at +x now (the sides switch at half-time)."""
    return attack_direction(team) * (1 if game.first_half else -1)


def known_ball(team_ball: TeamBallModel, ball: BallModel, max_age_ms: int) -> Vec2 | None:
    """The team ball, else the own ball, while fresh enough (field frame); None unknown."""
    if 0 <= team_ball.age_ms <= max_age_ms:
        return team_ball.position_field_mm
    if ball.known and ball.age_ms <= max_age_ms:
        return ball.position_field_mm
    return None


class Candidate(NamedTuple):
    """A robot that may play: its pose as known here, its time to the ball and its claim."""

    player: int
    pose_field: Pose2D
    time_ms: float
    claim_bonus_ms: float  # > 0: currently the striker (own decision or recent claim)
    blocks: bool  # a teammate's recent, not fallen, striker claim


def kick_pose(ball_field: Vec2, goal_field: Vec2, distance_mm: float) -> Pose2D:
    """Behind the ball on the line from the goal through it, facing the goal."""
    gx, gy = goal_field[0] - ball_field[0], goal_field[1] - ball_field[1]
    heading = math.atan2(gy, gx)
    return Pose2D(ball_field[0] - distance_mm * math.cos(heading),
                  ball_field[1] - distance_mm * math.sin(heading), heading)


def segment_distance(px: float, py: float, a: Vec2, b: Vec2) -> float:
    """Distance of the point from the segment a-b (mm)."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0.0 else max(0.0, min(1.0, ((px - a[0]) * dx + (py - a[1]) * dy)
                                                / length2))
    return math.hypot(px - a[0] - t * dx, py - a[1] - t * dy)


def time_to_ball_ms(pose: Pose2D, quality: float, fallen: bool, ball_field: Vec2,
                    goal_field: Vec2, p: RoleParameters) -> float:
    """Estimated ms to walk to the kick pose behind the ball and face the goal."""
    target = kick_pose(ball_field, goal_field, p.kick_distance_mm)
    dx, dy = target.x_mm - pose.x_mm, target.y_mm - pose.y_mm
    distance = math.hypot(dx, dy)
    bearing = math.atan2(dy, dx) if distance > 0.0 else target.theta_rad
    far = min(1.0, distance / p.near_kick_pose_mm) if p.near_kick_pose_mm > 0 else 1.0
    turn = (far * (abs(wrap_angle(bearing - pose.theta_rad))
                   + abs(wrap_angle(target.theta_rad - bearing)))
            + (1.0 - far) * abs(wrap_angle(target.theta_rad - pose.theta_rad)))
    through = segment_distance(ball_field[0], ball_field[1], (pose.x_mm, pose.y_mm),
                                (target.x_mm, target.y_mm))
    detour_mm = max(0.0, 1.0 - through / p.ball_clearance_mm) * p.ball_detour_mm
    return (1000.0 * (distance + detour_mm) / p.walk_speed_mmps
            + 1000.0 * turn / p.turn_speed_radps
            + (p.fallen_penalty_ms if fallen else 0.0)
            + (1.0 - max(0.0, min(1.0, quality))) * p.pose_quality_penalty_ms)


def role_counts(others: int) -> tuple[int, int]:
    """(supporters, defenders) for the field players besides the striker (module table)."""
    supporters = others // 2
    return supporters, others - supporters


def formation_slots(others: int, ball_field: Vec2, attack: int, kickoff: bool,
                    field: FieldDimensions, p: RoleParameters) -> list[tuple[RoleName, Vec2]]:
    """The non-striker slots (role, field position mm), supporters first, in fixed order."""
    supporters, defenders = role_counts(others)
    bx, by = ball_field
    slots: list[tuple[RoleName, Vec2]] = []
    sides = (-1.0 if by > 0.0 else 1.0,) if supporters == 1 else (1.0, -1.0)
    for side in sides[:supporters]:
        slots.append(("supporter", (bx - attack * p.supporter_depth_mm,
                                    by + side * p.supporter_lateral_mm)))
    gx = -attack * field.half_length_mm
    ux, uy = bx - gx, by
    norm = math.hypot(ux, uy) or 1.0
    ux, uy = ux / norm, uy / norm
    depth = min(p.defender_distance_mm, norm)
    for i in range(defenders):
        offset = (i - (defenders - 1) / 2.0) * p.defender_spacing_mm
        slots.append(("defender", (gx + depth * ux - offset * uy, depth * uy + offset * ux)))
    return [(role, _legal(point, attack, kickoff, field, p)) for role, point in slots]


def _legal(point: Vec2, attack: int, kickoff: bool, field: FieldDimensions,
           p: RoleParameters) -> Vec2:
    """The slot moved inside the field, out of the own penalty area, and at a kick-off
    into the own half outside the centre circle."""
    x, y = point
    if kickoff:
        x = attack * min(x * attack, -max(p.kickoff_margin_mm, 1.0))
        radius = field.centre_circle_diameter_mm / 2.0 + p.kickoff_margin_mm
        scale = max(1.0, radius / math.hypot(x, y))  # pushed out along the ray from the spot
        x, y = x * scale, y * scale
    hx = field.half_length_mm - p.field_margin_mm
    hy = field.half_width_mm - p.field_margin_mm
    x, y = max(-hx, min(hx, x)), max(-hy, min(hy, y))
    front = field.half_length_mm - field.penalty_area_depth_mm - p.penalty_area_margin_mm
    if -x * attack > front and abs(y) < field.penalty_area_width_mm / 2.0 + p.penalty_area_margin_mm:
        x = -attack * front
    return (x, y)


class RoleProvider(Module):
    REQUIRES = (RobotPose, TeamBallModel, BallModel, TeammateData, GameState, FrameInfo,
                FallDownState)
    PROVIDES = (RoleAssignment,)
    Parameters = RoleParameters

    def __init__(self, params: RoleParameters, context: ModuleContext) -> None:
        super().__init__(params, context)
        self.team_size = context.config.players[context.team - 1]
        self.striker = 0  # the striker of the last decision (player), 0 none
        self._switched_ms = -math.inf  # when it last changed

    def provide(self, inputs: Inputs) -> RoleAssignment:
        p = self.params
        game = inputs[GameState]
        now = inputs[FrameInfo].time_ms
        me = self.context.player
        attack = attack_sign(self.context.team, game)
        goal = (attack * self.context.field.half_length_mm, 0.0)
        kickoff = game.state in _KICKOFF_STATES
        ball = (0.0, 0.0) if kickoff else known_ball(inputs[TeamBallModel], inputs[BallModel],
                                                     p.team_ball_max_age_ms)
        candidates = self._candidates(inputs, now, ball or (0.0, 0.0), goal)
        times = tuple((c.player, round(c.time_ms)) for c in candidates)
        goalie = GOALIE if self.team_size >= 2 else 0
        field_players = [c for c in candidates if c.player != goalie]
        striker = self._decide_striker(field_players, ball is not None, now)
        if game.penalized:
            return RoleAssignment(striker_player=striker, times_ms=times)
        if me == goalie:
            return RoleAssignment(role="goalie", striker_player=striker, times_ms=times)
        if striker == me:
            return RoleAssignment(role="striker", striker_player=striker, times_ms=times)
        others = [c for c in field_players if c.player != striker]
        slots = formation_slots(len(others), ball or (0.0, 0.0), attack, kickoff,
                                self.context.field, p)
        role, target = slots[self._assign(others, slots)[me]]
        return RoleAssignment(role=role, target_field_mm=target, striker_player=striker,
                              times_ms=times)

    def _candidates(self, inputs: Inputs, now: int, ball: Vec2, goal: Vec2) -> list[Candidate]:
        """This robot (unless penalized) and the teammates heard from, by player number."""
        p = self.params
        candidates = []
        if not inputs[GameState].penalized:
            pose = inputs[RobotPose]
            time = time_to_ball_ms(pose.pose_field, pose.quality, inputs[FallDownState].fallen,
                                   ball, goal, p)
            mine = p.striker_bonus_ms if self.striker == self.context.player else 0.0
            candidates.append(Candidate(self.context.player, pose.pose_field, time, mine, False))
        for mate in inputs[TeammateData].teammates:
            age = now - mate.sent_ms
            if now - mate.received_ms > p.teammate_timeout_ms:
                continue
            time = (time_to_ball_ms(mate.pose_field, mate.pose_quality, mate.fallen, ball, goal, p)
                    + p.message_age_penalty * max(0, age - p.message_grace_ms))
            claims = mate.role == _STRIKER_CODE and not mate.fallen and age <= p.claim_timeout_ms
            fade = max(0, age - p.message_grace_ms) / max(p.claim_timeout_ms - p.message_grace_ms, 1)
            bonus = p.striker_bonus_ms * max(0.0, 1.0 - fade) if claims else 0.0
            candidates.append(Candidate(mate.player, mate.pose_field, time, bonus, claims))
        return sorted(candidates, key=lambda c: c.player)

    def _decide_striker(self, field_players: Sequence[Candidate], ball_known: bool,
                        now: int) -> int:
        """The striker player number (0 without field players); updates the own state."""
        me = self.context.player
        players = {c.player: c for c in field_players}
        previous = players.get(self.striker)
        if not field_players:
            choice = 0
        elif not ball_known and previous is not None:
            choice = previous.player
        else:
            claiming = self.striker == me

            def score(c: Candidate) -> tuple[float, int]:
                # In a double claim, the higher-numbered one's claim counts for nothing.
                bonus = 0.0 if claiming and c.blocks and c.player > me else c.claim_bonus_ms
                return (c.time_ms - bonus, c.player)

            choice = min(field_players, key=score).player
            if (previous is not None and choice != previous.player
                    and now - self._switched_ms < self.params.min_switch_ms):
                choice = previous.player
        # A teammate's recent claim keeps everyone with a higher number from taking over
        # (a double striker ends when the higher-numbered one hears the claim).
        blockers = [c.player for c in field_players if c.blocks and c.player < choice]
        if blockers:
            choice = blockers[0]
        if choice != self.striker:
            self.striker, self._switched_ms = choice, now
        return choice

    @staticmethod
    def _assign(others: Sequence[Candidate], slots: Sequence[tuple[RoleName, Vec2]]
                ) -> dict[int, int]:
        """Player -> slot index with the least total distance (robots and slots in a fixed
        order, so the same picture gives the same answer)."""
        cost = np.array([[math.hypot(c.pose_field.x_mm - x, c.pose_field.y_mm - y)
                          for _, (x, y) in slots] for c in others])
        rows, columns = linear_sum_assignment(cost)
        return {others[r].player: int(s) for r, s in zip(rows, columns)}
