"""SPL field geometry (rules, field_2020), in the field frame, mm.

Shared knowledge: the world builds its collision geometry from it and robots know it a
priori, as real robots do. Nothing here is state of a match.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from match_runtime.messages import Pose2D


@dataclass(frozen=True)
class FieldDimensions:
    length_mm: float = 9000.0  # between goal-line centres
    width_mm: float = 6000.0  # between touchline centres
    border_mm: float = 700.0
    line_width_mm: float = 50.0
    centre_circle_diameter_mm: float = 1500.0
    penalty_area_depth_mm: float = 1650.0
    penalty_area_width_mm: float = 4000.0
    goal_area_depth_mm: float = 600.0
    goal_area_width_mm: float = 2200.0
    penalty_mark_distance_mm: float = 1300.0  # from the goal line
    penalty_mark_size_mm: float = 100.0
    goal_inner_width_mm: float = 1500.0
    goal_post_diameter_mm: float = 100.0
    goal_height_mm: float = 800.0
    goal_depth_mm: float = 500.0
    ball_diameter_mm: float = 100.0
    ball_mass_kg: float = 0.044

    @property
    def half_length_mm(self) -> float:
        return self.length_mm / 2

    @property
    def half_width_mm(self) -> float:
        return self.width_mm / 2

    @property
    def ball_radius_mm(self) -> float:
        return self.ball_diameter_mm / 2

    def goal_post_centres(self, side: int) -> tuple[tuple[float, float], tuple[float, float]]:
        """Post centres of the goal at x = side * half length (side +1 or -1).

        The posts stand on the goal line, their inner edges 1500 mm apart. Returned as
        (left, right) seen from the field centre looking at that goal.
        """
        x = side * self.half_length_mm
        y = self.goal_inner_width_mm / 2 + self.goal_post_diameter_mm / 2
        return ((x, side * y), (x, -side * y))

    def penalty_mark(self, side: int) -> tuple[float, float]:
        return (side * (self.half_length_mm - self.penalty_mark_distance_mm), 0.0)

    def line_segments(self) -> list[tuple[tuple[float, float], tuple[float, float]]]:
        """Centre lines of every straight field line (not the centre circle)."""
        hl, hw = self.half_length_mm, self.half_width_mm
        segments = [
            ((-hl, -hw), (hl, -hw)), ((-hl, hw), (hl, hw)),  # touchlines
            ((-hl, -hw), (-hl, hw)), ((hl, -hw), (hl, hw)),  # goal lines
            ((0.0, -hw), (0.0, hw)),  # halfway line
        ]
        for side in (-1, 1):
            x_goal = side * hl
            for depth, width in ((self.penalty_area_depth_mm, self.penalty_area_width_mm),
                                 (self.goal_area_depth_mm, self.goal_area_width_mm)):
                x_front = side * (hl - depth)
                segments.append(((x_front, -width / 2), (x_front, width / 2)))
                segments.append(((x_goal, -width / 2), (x_front, -width / 2)))
                segments.append(((x_goal, width / 2), (x_front, width / 2)))
        return segments

    def line_crossings(self) -> list[tuple[float, float, str]]:
        """Line intersections with their type: "L", "T" or "X" (x_mm, y_mm, kind)."""
        hl, hw = self.half_length_mm, self.half_width_mm
        r = self.centre_circle_diameter_mm / 2
        crossings: list[tuple[float, float, str]] = [
            (-hl, -hw, "L"), (-hl, hw, "L"), (hl, -hw, "L"), (hl, hw, "L"),
            (0.0, -hw, "T"), (0.0, hw, "T"), (0.0, -r, "X"), (0.0, r, "X"),
        ]
        for side in (-1, 1):
            for depth, width in ((self.penalty_area_depth_mm, self.penalty_area_width_mm),
                                 (self.goal_area_depth_mm, self.goal_area_width_mm)):
                x_front = side * (hl - depth)
                crossings += [(side * hl, -width / 2, "T"), (side * hl, width / 2, "T"),
                              (x_front, -width / 2, "L"), (x_front, width / 2, "L")]
        return crossings

    def penalty_area_side(self, x_mm: float, y_mm: float) -> int:
        """+1 / -1 when the point is inside the penalty area at +x / -x, else 0."""
        if abs(y_mm) > self.penalty_area_width_mm / 2 or abs(x_mm) > self.half_length_mm:
            return 0
        front_x = self.half_length_mm - self.penalty_area_depth_mm
        return 1 if x_mm >= front_x else -1 if x_mm <= -front_x else 0

    def is_inside_field(self, x_mm: float, y_mm: float) -> bool:
        """True while the point is over the field or on its lines (outer line edge counts)."""
        margin = self.line_width_mm / 2
        return abs(x_mm) <= self.half_length_mm + margin and abs(y_mm) <= self.half_width_mm + margin


FIELD = FieldDimensions()
SIDELINE_SPACING_MM = 550.0  # between robots waiting on the touchline (7 fit in one half)


def attack_direction(team: int) -> int:
    """+1 when the team attacks the goal at +x (team 1 in the first half)."""
    return 1 if team == 1 else -1


def sideline_pose(team: int, player: int, field: FieldDimensions = FIELD) -> Pose2D:
    """Where a robot waits before Ready: on the touchline of its own half, facing in."""
    side = -attack_direction(team)
    x = side * (field.half_length_mm - SIDELINE_SPACING_MM * player)
    return Pose2D(x, -field.half_width_mm, math.pi / 2)


def kickoff_pose(team: int, player: int, kicking_team: int, field: FieldDimensions = FIELD) -> Pose2D:
    """Legal kick-off positions in the own half; player 1 is the goalkeeper."""
    side = -attack_direction(team)
    facing = 0.0 if side < 0 else math.pi
    attacking = team == kicking_team
    layout = {
        1: (field.half_length_mm - 300.0, 0.0),
        2: (2500.0, 1100.0),
        3: (2500.0, -1100.0),
        4: (1200.0 if not attacking else 500.0, 0.0 if attacking else 900.0),
        5: (1100.0, -1300.0 if not attacking else -1000.0),
        6: (3300.0, 1800.0),
        7: (3300.0, -1800.0),
    }
    depth, lateral = layout[player]
    if attacking and player == 4:
        depth = field.centre_circle_diameter_mm / 2 - 400.0
    return Pose2D(side * depth, -side * lateral, facing)
