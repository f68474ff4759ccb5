"""Where the referee puts the ball and robots (SPL rules), pure geometry in the field frame.

``defend`` is the sign of the goal a team defends (+1: the goal at +x). All positions in mm.

* Ball after leaving the field (rules "Kick-in"): over a touchline, on that touchline at the
  exit point; over a goal line, on the corner on the exit side (corner kick) or on the
  corner of the goal area inside the field on the exit side (goal kick).
* Penalized robots (rules "Standard Removal Penalty") are removed to outside the carpet,
  facing away from the field, in their own half; they come back on the touchline farther
  from the ball, where the penalty mark of their own half projects onto it, facing the
  opposite touchline; when another robot stands there, a free spot along the touchline
  (away from the ball first, never leaving the own half).
* Before a half, robots stand on the touchline in their own half (as ``field.sideline_pose``
  but for the side the team defends now).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from match_runtime.field import FIELD, FieldDimensions
from match_runtime.messages import Pose2D

REMOVED_BEYOND_CARPET_MM = 400.0  # removed robots stand this far beyond the carpet edge
REMOVED_SPACING_MM = 550.0
RETURN_STEP_MM = 500.0
SIDELINE_SPACING_MM = 600.0


def _sign(value: float) -> int:
    return 1 if value >= 0 else -1


def kick_in_spot(exit_mm: tuple[float, float], field: FieldDimensions = FIELD) -> tuple[float, float]:
    x, y = exit_mm
    return (min(max(x, -field.half_length_mm), field.half_length_mm), _sign(y) * field.half_width_mm)


def corner_kick_spot(exit_mm: tuple[float, float], field: FieldDimensions = FIELD) -> tuple[float, float]:
    x, y = exit_mm
    return (_sign(x) * field.half_length_mm, _sign(y) * field.half_width_mm)


def goal_kick_spot(exit_mm: tuple[float, float], field: FieldDimensions = FIELD) -> tuple[float, float]:
    x, y = exit_mm
    return (_sign(x) * (field.half_length_mm - field.goal_area_depth_mm),
            _sign(y) * field.goal_area_width_mm / 2)


def penalty_mark(defend: int, field: FieldDimensions = FIELD) -> tuple[float, float]:
    return field.penalty_mark(defend)


def far_side(ball_y_mm: float) -> int:
    """The touchline (+1 / -1) farther from the ball (-1 when the ball is on the x axis)."""
    return -1 if ball_y_mm >= 0 else 1


def removal_pose(defend: int, player: int, ball_y_mm: float,
                 field: FieldDimensions = FIELD) -> Pose2D:
    side = far_side(ball_y_mm)
    y = side * (field.half_width_mm + field.border_mm + REMOVED_BEYOND_CARPET_MM)
    x = defend * min(300.0 + REMOVED_SPACING_MM * (player - 1), field.half_length_mm)
    return Pose2D(x, y, side * math.pi / 2)


def return_pose(defend: int, ball_mm: tuple[float, float], occupied: Iterable[tuple[float, float]],
                clearance_mm: float, field: FieldDimensions = FIELD) -> Pose2D:
    side = far_side(ball_mm[1])
    y = side * field.half_width_mm
    base_x = defend * (field.half_length_mm - field.penalty_mark_distance_mm)
    away = _sign(base_x - ball_mm[0]) if base_x != ball_mm[0] else defend
    points = list(occupied)
    candidates = [base_x]
    for step in range(1, 8):
        candidates += [base_x + away * step * RETURN_STEP_MM, base_x - away * step * RETURN_STEP_MM]
    low, high = 300.0, field.half_length_mm - 200.0
    for x in candidates:
        if not low <= defend * x <= high:
            continue
        if all(math.hypot(x - px, y - py) >= clearance_mm for px, py in points):
            return Pose2D(x, y, -side * math.pi / 2)
    return Pose2D(base_x, y, -side * math.pi / 2)


def sideline_pose(defend: int, player: int, field: FieldDimensions = FIELD) -> Pose2D:
    x = defend * max(field.half_length_mm - SIDELINE_SPACING_MM * player, 300.0)
    return Pose2D(x, -field.half_width_mm, math.pi / 2)


def inside_carpet(x: float, y: float, field: FieldDimensions = FIELD, margin: float = 200.0) -> bool:
    return (abs(x) <= field.half_length_mm + field.border_mm - margin
            and abs(y) <= field.half_width_mm + field.border_mm - margin)


def move_away(spot: tuple[float, float], pose: Pose2D, distance_mm: float,
              others: Iterable[tuple[float, float]] = (), field: FieldDimensions = FIELD) -> Pose2D:
    """The robot pushed out to ``distance_mm`` from ``spot`` along the line spot -> robot
    (towards the field centre when it stands on the spot), keeping its heading; turned in
    30 degree steps when that point is off the carpet or next to another robot."""
    dx, dy = pose.x_mm - spot[0], pose.y_mm - spot[1]
    if math.hypot(dx, dy) < 1.0:
        dx, dy = -spot[0], -spot[1]
        if math.hypot(dx, dy) < 1.0:
            dx, dy = 0.0, 1.0
    base = math.atan2(dy, dx)
    points = list(others)
    for turn in (0, 1, -1, 2, -2, 3, -3, 4, -4, 5, -5, 6):
        angle = base + turn * math.pi / 6
        x = spot[0] + distance_mm * math.cos(angle)
        y = spot[1] + distance_mm * math.sin(angle)
        if inside_carpet(x, y, field) and all(math.hypot(x - px, y - py) >= 250.0 for px, py in points):
            return Pose2D(x, y, pose.theta_rad)
    return Pose2D(spot[0] + distance_mm * math.cos(base), spot[1] + distance_mm * math.sin(base),
                  pose.theta_rad)
