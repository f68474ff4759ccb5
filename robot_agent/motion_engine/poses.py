"""Planar poses (x m, y m, theta rad) as float tuples: the motion engine's 2D algebra.

``compose(a, b)`` is ``b`` applied after ``a`` (``b`` given in ``a``'s frame); headings
are kept unwrapped inside the engine (so they interpolate through +-pi) and wrapped only
where a pose leaves it (:func:`wrapped`).
"""

from __future__ import annotations

import math

Pose = tuple[float, float, float]
ZERO: Pose = (0.0, 0.0, 0.0)


def wrap(angle: float) -> float:
    """The same angle in [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def compose(a: Pose, b: Pose) -> Pose:
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


def inverse(a: Pose) -> Pose:
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], -a[2])


def relative(a: Pose, b: Pose) -> Pose:
    """``b`` in the frame of ``a`` (the motion from a to b), heading difference wrapped."""
    c, s = math.cos(a[2]), math.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    return (c * dx + s * dy, -s * dx + c * dy, wrap(b[2] - a[2]))


def mean(a: Pose, b: Pose) -> Pose:
    """The pose half way between a and b (heading along the shorter arc)."""
    return ((a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0, a[2] + wrap(b[2] - a[2]) / 2.0)


def wrapped(a: Pose) -> Pose:
    return (a[0], a[1], wrap(a[2]))


def arc(speed: tuple[float, float, float], duration: float) -> Pose:
    """The displacement after walking ``duration`` at a constant robot-frame speed."""
    vx, vy, w = speed
    angle = w * duration
    if abs(angle) < 1e-6:
        return (vx * duration - 0.5 * vy * w * duration * duration,
                vy * duration + 0.5 * vx * w * duration * duration, angle)
    s, c = math.sin(angle), math.cos(angle)
    return ((vx * s - vy * (1.0 - c)) / w, (vx * (1.0 - c) + vy * s) / w, angle)
