"""Percepts of the vision that robot_agent.representations does not have yet.

Field lines, the centre circle and the penalty mark, in the robot frame (ground under
the robot, x forward, y left, mm) with covariances (xx, xy, yy, mm^2), as frozen
representations for the blackboard. ``VisionPercepts`` bundles everything one camera
image gave (the pipeline's output) together with the per-stage timing and, only when
asked for, the debug layer.
"""

from __future__ import annotations

from typing import Any

from msgspec import Struct

from robot_agent.representations import (
    BallPercepts,
    Cov2,
    GoalPostPercepts,
    LineCrossingPercepts,
    Representation,
    RobotPercepts,
    Vec2,
)


class FieldLineSegment(Representation):
    """A straight piece of a field line (its centre line), end points in the robot frame."""

    start_robot_mm: Vec2
    end_robot_mm: Vec2


class FieldLinePercepts(Representation):
    lines: tuple[FieldLineSegment, ...] = ()


class CenterCirclePercept(Representation):
    """The centre circle's centre; ``orientation_robot_rad`` is the direction of the
    halfway line through it (modulo pi) when that line was seen, else None."""

    position_robot_mm: Vec2
    covariance_robot_mm2: Cov2
    orientation_robot_rad: float | None = None


class CenterCirclePercepts(Representation):
    circle: CenterCirclePercept | None = None  # None: not seen this frame


class PenaltyMarkPercept(Representation):
    position_robot_mm: Vec2
    covariance_robot_mm2: Cov2


class PenaltyMarkPercepts(Representation):
    mark: PenaltyMarkPercept | None = None  # None: not seen this frame


class VisionPercepts(Struct, frozen=True, kw_only=True):
    """Everything the vision found in one image (robot frame, with covariances).

    ``stage_ms``: CPU time per pipeline stage (timing only, never used for decisions).
    ``debug``: the debug layer (scan lines, classified samples, fits) or None when it was
    not requested.
    """

    balls: BallPercepts = BallPercepts()
    goal_posts: GoalPostPercepts = GoalPostPercepts()
    crossings: LineCrossingPercepts = LineCrossingPercepts()
    robots: RobotPercepts = RobotPercepts()
    lines: FieldLinePercepts = FieldLinePercepts()
    circle: CenterCirclePercepts = CenterCirclePercepts()
    penalty_mark: PenaltyMarkPercepts = PenaltyMarkPercepts()
    unknown_crossings: int = 0  # crossings seen whose kind L/T/X could not be told
    stage_ms: dict[str, float] = {}
    debug: Any = None
