"""TacticSymbolsProvider: the complex conditions the behaviour's options read by name
(Nao Devils 2011, 4.1: "I am nearest to the ball", "a shot on goal is possible").

Field frame, mm, rad. The ball is the team ball, else the own ball, while fresh (the
RoleProvider's choice). Robots of the team robot map are discs of ``robot_radius_mm``
widened by ``obstacle_sigmas`` standard deviations of their position (and by the ball's
radius, so the ball passes them fully):

- shot: the goal mouth seen from the ball, between the posts' inner edges less the
  ball's radius, minus the angular shadows of the robots between the ball and the goal
  line; the widest free opening and the point of the goal line at its middle. Angles are
  relative to the direction from the ball to the goal centre (wrapped), so a goal at
  +-pi is no special case. A shot is possible when the opening is at least
  ``min_shot_opening_rad``;
- pass: teammates (their own messages, fresh and not fallen) at least
  ``pass_min_advance_mm`` nearer the opponent goal line than the ball and within the pass
  range, with no opponent within ``pass_open_radius_mm`` of them and no robot in the
  corridor from the ball; the most advanced one;
- opponents near the ball: robots with the opponent's jersey, or with none seen and not a
  teammate's report, within ``opponent_near_ball_mm``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from msgspec import Struct

from robot_agent.framework import Inputs, Module
from robot_agent.geometry import wrap_angle
from robot_agent.modules.cognition.role_provider import attack_sign, known_ball, segment_distance
from robot_agent.representations import (
    BallModel,
    FrameInfo,
    GameState,
    RoleAssignment,
    RobotPose,
    TacticSymbols,
    TeamBallModel,
    TeammateData,
    TeamRobotMap,
    TrackedRobot,
    Vec2,
)


class TacticSymbolsParameters(Struct, frozen=True, forbid_unknown_fields=True, kw_only=True):
    ball_max_age_ms: int = 4000  # an older team ball counts as unknown
    robot_radius_mm: float = 150.0
    fallen_robot_radius_mm: float = 300.0
    obstacle_sigmas: float = 1.0  # a robot's disc widened by this many position stds
    obstacle_max_age_ms: int = 3000  # older robot map entries are ignored
    min_shot_opening_rad: float = 0.08  # about 0.4 m of free goal at 5 m
    pass_min_advance_mm: float = 500.0  # towards the opponent goal line, beyond the ball
    pass_min_distance_mm: float = 1000.0
    pass_max_distance_mm: float = 4000.0
    pass_open_radius_mm: float = 700.0  # no opponent this close to the receiver
    pass_max_age_ms: int = 3000  # the receiver's message at most this old
    opponent_near_ball_mm: float = 1000.0

    def __post_init__(self) -> None:
        for name in self.__struct_fields__:
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0")


class Disc(Struct, frozen=True):
    """An obstacle: centre (field mm), radius (mm), whose own report it is (0 none) and
    whether it counts as an opponent."""

    x_mm: float
    y_mm: float
    radius_mm: float
    teammate_player: int = 0
    opponent: bool = False


def free_openings(ball: Vec2, ends: tuple[Vec2, Vec2], discs: Sequence[Disc]
                  ) -> tuple[float, float, float]:
    """(opening rad, centre angle rad, reference angle rad) of the widest free part of the
    segment ``ends`` seen from ``ball``; angles are relative to the reference (the
    direction to the segment's middle), opening 0 when nothing is free."""
    mx, my = (ends[0][0] + ends[1][0]) / 2.0, (ends[0][1] + ends[1][1]) / 2.0
    reference = math.atan2(my - ball[1], mx - ball[0])
    a, b = (wrap_angle(math.atan2(y - ball[1], x - ball[0]) - reference) for x, y in ends)
    lo, hi = min(a, b), max(a, b)
    reach = max(math.hypot(x - ball[0], y - ball[1]) for x, y in ends)
    shadows = []
    for disc in discs:
        dx, dy = disc.x_mm - ball[0], disc.y_mm - ball[1]
        distance = math.hypot(dx, dy)
        if distance <= disc.radius_mm:
            return 0.0, 0.0, reference  # at the ball: nothing gets past
        if distance - disc.radius_mm > reach:
            continue
        centre = wrap_angle(math.atan2(dy, dx) - reference)
        half = math.asin(disc.radius_mm / distance)
        shadows.append((centre - half, centre + half))
    best = (0.0, 0.0)
    start = lo
    for s_lo, s_hi in sorted(shadows):
        if s_lo > start:
            end = min(s_lo, hi)
            if end - start > best[0]:
                best = (end - start, (start + end) / 2.0)
        start = max(start, s_hi)
        if start >= hi:
            break
    if hi - start > best[0]:
        best = (hi - start, (start + hi) / 2.0)
    return best[0], best[1], reference


class TacticSymbolsProvider(Module):
    REQUIRES = (RobotPose, TeamBallModel, BallModel, TeamRobotMap, TeammateData, RoleAssignment,
                FrameInfo, GameState)
    PROVIDES = (TacticSymbols,)
    Parameters = TacticSymbolsParameters

    def provide(self, inputs: Inputs) -> TacticSymbols:
        p = self.params
        field = self.context.field
        ball = known_ball(inputs[TeamBallModel], inputs[BallModel], p.ball_max_age_ms)
        if ball is None:
            return TacticSymbols(nearest_to_ball=self._nearest(inputs[RoleAssignment]))
        attack = attack_sign(self.context.team, inputs[GameState])
        pose = inputs[RobotPose].pose_field
        discs = self._discs(inputs[TeamRobotMap].robots)
        opening, target = self._shot(ball, attack, discs)
        pass_to, pass_target = self._pass(ball, attack, discs, inputs[TeammateData],
                                          inputs[FrameInfo].time_ms)
        return TacticSymbols(
            ball_known=True, ball_field_mm=ball,
            ball_distance_mm=math.hypot(ball[0] - pose.x_mm, ball[1] - pose.y_mm),
            nearest_to_ball=self._nearest(inputs[RoleAssignment]),
            ball_in_own_half=ball[0] * attack < 0.0,
            ball_in_own_penalty_area=field.penalty_area_side(*ball) == -attack,
            shot_on_goal_possible=opening >= p.min_shot_opening_rad and opening > 0.0,
            shot_target_field_mm=target, shot_opening_rad=opening,
            pass_to=pass_to, pass_target_field_mm=pass_target,
            opponents_near_ball=sum(
                1 for d in discs if d.opponent
                and math.hypot(d.x_mm - ball[0], d.y_mm - ball[1]) <= p.opponent_near_ball_mm))

    def _nearest(self, roles: RoleAssignment) -> bool:
        """This robot has the smallest estimated time to the ball (ties: lower number)."""
        if not roles.times_ms:
            return False
        return min(roles.times_ms, key=lambda pt: (pt[1], pt[0]))[0] == self.context.player

    def _discs(self, robots: Sequence[TrackedRobot]) -> list[Disc]:
        p = self.params
        ball_radius = self.context.field.ball_radius_mm
        discs = []
        for r in robots:
            if r.age_ms > p.obstacle_max_age_ms:
                continue
            std = math.sqrt(max(0.0, (r.covariance_field_mm2[0] + r.covariance_field_mm2[2]) / 2.0))
            body = p.fallen_robot_radius_mm if r.fallen else p.robot_radius_mm
            opponent = r.team == 3 - self.context.team or (r.team == 0 and r.teammate_player == 0)
            discs.append(Disc(r.position_field_mm[0], r.position_field_mm[1],
                              body + p.obstacle_sigmas * std + ball_radius, r.teammate_player,
                              opponent))
        return discs

    def _shot(self, ball: Vec2, attack: int, discs: Sequence[Disc]) -> tuple[float, Vec2]:
        """The widest free opening of the opponent goal (rad) and its centre on the goal line."""
        field = self.context.field
        goal_x = attack * field.half_length_mm
        if (goal_x - ball[0]) * attack <= 0.0:
            return 0.0, (goal_x, 0.0)  # on or behind the goal line
        inner = field.goal_inner_width_mm / 2.0 - field.ball_radius_mm
        opening, centre, reference = free_openings(ball, ((goal_x, inner), (goal_x, -inner)),
                                                   discs)
        heading = reference + centre
        t = (goal_x - ball[0]) / math.cos(heading)
        return opening, (goal_x, ball[1] + t * math.sin(heading))

    def _pass(self, ball: Vec2, attack: int, discs: Sequence[Disc], team: TeammateData,
              now: int) -> tuple[int, Vec2]:
        """The most advanced open teammate with a free corridor from the ball, (0, ball)."""
        p = self.params
        best, best_advance = (0, ball), -math.inf
        for mate in team.teammates:
            if mate.fallen or now - mate.sent_ms > p.pass_max_age_ms:
                continue
            x, y = mate.pose_field.x_mm, mate.pose_field.y_mm
            advance = (x - ball[0]) * attack
            distance = math.hypot(x - ball[0], y - ball[1])
            if (advance < p.pass_min_advance_mm or advance <= best_advance
                    or not p.pass_min_distance_mm <= distance <= p.pass_max_distance_mm):
                continue
            others = [d for d in discs if d.teammate_player != mate.player
                      and math.hypot(d.x_mm - x, d.y_mm - y) > p.robot_radius_mm]
            marked = any(d.opponent and math.hypot(d.x_mm - x, d.y_mm - y) <= p.pass_open_radius_mm
                         for d in others)
            blocked = any(segment_distance(d.x_mm, d.y_mm, ball, (x, y)) < d.radius_mm
                          for d in others)
            if not marked and not blocked:
                best, best_advance = (mate.player, (x, y)), advance
        return best
