"""VisionPercepts: everything one camera image gave (the vision pipeline's output).

The percepts themselves are representations (robot_agent.representations), in the robot
frame with covariances; this bundle adds the per-stage timing and, only when asked for,
the debug layer.
"""

from __future__ import annotations

from typing import Any

from msgspec import Struct

from robot_agent.representations import (
    BallPercepts,
    CenterCirclePercepts,
    FieldLinePercepts,
    GoalPostPercepts,
    LineCrossingPercepts,
    PenaltyMarkPercepts,
    RobotPercepts,
)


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
