"""2D rigid-body helpers for poses (x mm, y mm, theta rad) and points, pure and cheap.

Conventions: a pose ``p`` maps robot-frame points into the frame it is expressed in
(``to_parent``); ``compose(a, b)`` is ``b`` applied after ``a`` (``a`` then ``b`` in
``a``'s frame), as odometry accumulates.
"""

from __future__ import annotations

import math

from match_runtime.messages import Pose2D

TWO_PI = 2.0 * math.pi


def wrap_angle(angle_rad: float) -> float:
    """The same angle in [-pi, pi)."""
    return (angle_rad + math.pi) % TWO_PI - math.pi


def compose(a: Pose2D, b: Pose2D) -> Pose2D:
    c, s = math.cos(a.theta_rad), math.sin(a.theta_rad)
    return Pose2D(a.x_mm + c * b.x_mm - s * b.y_mm, a.y_mm + s * b.x_mm + c * b.y_mm,
                  wrap_angle(a.theta_rad + b.theta_rad))


def inverse(a: Pose2D) -> Pose2D:
    c, s = math.cos(a.theta_rad), math.sin(a.theta_rad)
    return Pose2D(-c * a.x_mm - s * a.y_mm, s * a.x_mm - c * a.y_mm, wrap_angle(-a.theta_rad))


def pose_delta(previous: Pose2D, current: Pose2D) -> Pose2D:
    """The motion from ``previous`` to ``current``, in ``previous``'s frame."""
    return compose(inverse(previous), current)


def to_parent(pose: Pose2D, x_mm: float, y_mm: float) -> tuple[float, float]:
    """A point of the pose's own frame in the pose's parent frame (robot -> field)."""
    c, s = math.cos(pose.theta_rad), math.sin(pose.theta_rad)
    return (pose.x_mm + c * x_mm - s * y_mm, pose.y_mm + s * x_mm + c * y_mm)


def to_local(pose: Pose2D, x_mm: float, y_mm: float) -> tuple[float, float]:
    """A point of the parent frame in the pose's own frame (field -> robot)."""
    c, s = math.cos(pose.theta_rad), math.sin(pose.theta_rad)
    dx, dy = x_mm - pose.x_mm, y_mm - pose.y_mm
    return (c * dx + s * dy, -s * dx + c * dy)


def pose_to_local(pose: Pose2D, target: Pose2D) -> Pose2D:
    """A parent-frame pose in the frame of ``pose`` (field target -> robot frame)."""
    return pose_delta(pose, target)
