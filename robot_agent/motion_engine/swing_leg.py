"""Swinging leg: a clamped cubic B-spline over 9 control points (report 2.1.4).

The pattern generator places footsteps like prints in snow; this fills in the swing foot
between its last contact and the next. The 9 control points lie on the segment from the
start to the end pose: ``swingProgressPolygon`` gives each point's share of the way (x, y
and yaw), ``heightPolygon`` (5 values, mirrored to 9: lifted and lowered alike) times
``stepHeight`` its z. The progress polygon reaches 1 at the 6th point, so the foot is over
its x/y target for the last sixth of the single support and only comes down vertically:
a foot that touches the floor early does so where it should. The toes are raised by
``footPitch`` * sin(pi s), largest in the middle of the swing.

The single support has a fixed number of ticks, so the basis functions are evaluated once
per tick index at construction; a tick then costs two dot products.
"""

from __future__ import annotations

import math

import numpy as np

from robot_agent.motion_engine.parameters import WalkingParams

DEGREE = 3
POINTS = 9


def knots(count: int = POINTS, degree: int = DEGREE) -> np.ndarray:
    """Clamped uniform knot vector on [0, 1]."""
    inner = count - degree - 1
    return np.concatenate([np.zeros(degree + 1), np.arange(1, inner + 1) / (inner + 1),
                           np.ones(degree + 1)])


def basis(u: float, count: int = POINTS, degree: int = DEGREE) -> np.ndarray:
    """The ``count`` B-spline basis functions at u in [0, 1] (Cox-de Boor)."""
    t = knots(count, degree)
    u = min(max(u, 0.0), 1.0)
    # Degree 0: the span containing u (the last span for u = 1).
    n = np.zeros(len(t) - 1)
    span = int(np.searchsorted(t, u, side="right")) - 1
    span = min(span, count - 1)
    n[span] = 1.0
    for d in range(1, degree + 1):
        nn = np.zeros(len(t) - 1 - d)
        for i in range(len(nn)):
            left = t[i + d] - t[i]
            right = t[i + d + 1] - t[i + 1]
            a = (u - t[i]) / left * n[i] if left > 0.0 else 0.0
            b = (t[i + d + 1] - u) / right * n[i + 1] if right > 0.0 else 0.0
            nn[i] = a + b
        n = nn
    return n[:count]


def height_points(params: WalkingParams) -> np.ndarray:
    h = params.height_polygon
    return np.array([h[0], h[1], h[2], h[3], h[4], h[3], h[2], h[1], h[0]]) * params.step_height


class SwingTrajectory:
    """The swing foot over a single support of ``ticks`` ticks (tick i: s = i / ticks)."""

    def __init__(self, params: WalkingParams, ticks: int) -> None:
        self.ticks = ticks
        progress = np.array(params.swing_progress_polygon)
        heights = height_points(params)
        weights = np.array([basis(i / ticks) for i in range(ticks + 1)])
        self.progress = (weights @ progress).tolist()
        self.height = (weights @ heights).tolist()
        self.pitch = [params.foot_pitch * math.sin(math.pi * i / ticks) for i in range(ticks + 1)]

    def at(self, tick: int, start: tuple[float, float, float],
           end: tuple[float, float, float]) -> tuple[float, float, float, float, float]:
        """(x, y, z, yaw, toes-up pitch) of the swing foot (sole) at tick ``tick`` of the
        single support (0 .. ticks), world frame."""
        i = min(max(tick, 0), self.ticks)
        f = self.progress[i]
        dyaw = math.remainder(end[2] - start[2], 2.0 * math.pi)
        return (start[0] + (end[0] - start[0]) * f, start[1] + (end[1] - start[1]) * f,
                self.height[i], start[2] + dyaw * f, self.pitch[i])
