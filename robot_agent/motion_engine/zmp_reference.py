"""Reference ZMP: cubic Bezier curves over foot-fixed control polygons (report 2.1.3).

Single support on a foot: a Bezier curve over 4 control points that are constant in that
foot's frame: ``zmpLeft``/``zmpRight`` plus the ``polygonLeft``/``polygonRight`` y values,
spread along the step's own speed (so in x the ZMP proceeds with the walking speed and
the CoM moves evenly), clipped into the foot outline less ``zmpFootMargin``.

Double support joins the last point p4 of one single support and the first point p5 of the
next: the control polygon is p4, p1', p2', p5. The report puts p1' = p2' at the middle of
p4 and p5; here p1' and p2' lie on the tangents of the two single-support curves
(p1' = p4 + (p4 - p3) T_ds / T_ss), which makes the ZMP C1 (continuous in position and
speed) at every phase border for any footsteps, and equals the report's midpoint when the
polygons are tuned for it. Starting and stopping join the resting point between the feet
with zero speed the same way.

A Bezier curve stays inside the convex hull of its control points, so control points in
the support polygon (the foot in single support, the hull of both feet in double support)
keep the whole reference ZMP in it; a tangent point that would leave the double-support
hull is pulled back towards its end point (the only case that gives up C1).

Points are (x, y) in m in the walking-engine frame; poses are (x, y, theta).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from robot_agent.motion_engine import nao_model as nao
from robot_agent.motion_engine.parameters import WalkingParams

Point = tuple[float, float]
Pose = tuple[float, float, float]
Polygon = tuple[Point, Point, Point, Point]


# --------------------------------------------------------------------------- Bezier
def bezier(points: Sequence[Point], t: float) -> Point:
    (x0, y0), (x1, y1), (x2, y2), (x3, y3) = points
    s = 1.0 - t
    a, b, c, d = s * s * s, 3.0 * s * s * t, 3.0 * s * t * t, t * t * t
    return (a * x0 + b * x1 + c * x2 + d * x3, a * y0 + b * y1 + c * y2 + d * y3)


def bezier_derivative(points: Sequence[Point], t: float) -> Point:
    """d/dt of the curve for t in [0, 1] (divide by the phase duration for d/dtime)."""
    (x0, y0), (x1, y1), (x2, y2), (x3, y3) = points
    s = 1.0 - t
    a, b, c = 3.0 * s * s, 6.0 * s * t, 3.0 * t * t
    return (a * (x1 - x0) + b * (x2 - x1) + c * (x3 - x2),
            a * (y1 - y0) + b * (y2 - y1) + c * (y3 - y2))


def sample(points: Sequence[Point], ticks: int) -> np.ndarray:
    """The curve at t = 1/ticks, 2/ticks, .., 1 (one row per motion tick)."""
    t = np.arange(1, ticks + 1, dtype=float) / ticks
    s = 1.0 - t
    weights = np.stack([s * s * s, 3.0 * s * s * t, 3.0 * s * t * t, t * t * t], axis=1)
    return weights @ np.asarray(points, dtype=float)


# --------------------------------------------------------------------------- frames
def to_world(pose: Pose, x: float, y: float) -> Point:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return (pose[0] + c * x - s * y, pose[1] + s * x + c * y)


def to_foot(pose: Pose, point: Point) -> Point:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    dx, dy = point[0] - pose[0], point[1] - pose[1]
    return (c * dx + s * dy, -s * dx + c * dy)


def foot_box(side: int, margin: float = 0.0) -> tuple[float, float, float, float]:
    """(x min, x max, y min, y max) of a foot's outline in its own frame, shrunk."""
    if side == nao.LEFT:
        y_min, y_max = -nao.FOOT_INNER, nao.FOOT_OUTER
    else:
        y_min, y_max = -nao.FOOT_OUTER, nao.FOOT_INNER
    return (-nao.FOOT_BACK + margin, nao.FOOT_FRONT - margin, y_min + margin, y_max - margin)


def foot_outline(pose: Pose, side: int, margin: float = 0.0) -> list[Point]:
    """The four corners (counter-clockwise) of a foot on the floor, world frame."""
    x0, x1, y0, y1 = foot_box(side, margin)
    return [to_world(pose, x, y) for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))]


def convex_hull(points: Sequence[Point]) -> list[Point]:
    """Counter-clockwise convex hull (monotone chain)."""
    pts = sorted(set(points))
    if len(pts) <= 2:
        return list(pts)

    def cross(o: Point, a: Point, b: Point) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[Point] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    upper: list[Point] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def inside(polygon: Sequence[Point], point: Point, tolerance: float = 1e-9) -> bool:
    """Whether ``point`` lies in the counter-clockwise convex ``polygon``."""
    n = len(polygon)
    for i in range(n):
        (ax, ay), (bx, by) = polygon[i], polygon[(i + 1) % n]
        if (bx - ax) * (point[1] - ay) - (by - ay) * (point[0] - ax) < -tolerance:
            return False
    return True


def support_polygon(left: Pose | None, right: Pose | None, margin: float = 0.0) -> list[Point]:
    """The support polygon of the feet on the floor (None: that foot is lifted)."""
    corners: list[Point] = []
    if left is not None:
        corners += foot_outline(left, nao.LEFT, margin)
    if right is not None:
        corners += foot_outline(right, nao.RIGHT, margin)
    return convex_hull(corners)


# --------------------------------------------------------------------------- control polygons
def single_support_points(params: WalkingParams, side: int, foot: Pose,
                          spread: Point) -> Polygon:
    """The 4 control points of single support on ``foot`` (world frame).

    ``spread``: how far the ZMP moves over the phase in the foot frame (the step's speed
    times the single support duration)."""
    zx, zy = params.zmp_left if side == nao.LEFT else params.zmp_right
    ys = params.polygon_left if side == nao.LEFT else params.polygon_right
    x0, x1, y0, y1 = foot_box(side, params.zmp_foot_margin)
    points = []
    for i in range(4):
        f = i / 3.0 - 0.5
        x = min(max(zx + spread[0] * f, x0), x1)
        y = min(max(zy + ys[i] + spread[1] * f, y0), y1)
        points.append(to_world(foot, x, y))
    return tuple(points)  # type: ignore[return-value]


def rest_point(params: WalkingParams, left: Pose, right: Pose) -> Point:
    """Where the ZMP rests with both feet on the floor: between their ZMP points."""
    a = to_world(left, *params.zmp_left)
    b = to_world(right, *params.zmp_right)
    return ((a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0)


def _pull_inside(hull: Sequence[Point], anchor: Point, point: Point) -> tuple[Point, bool]:
    if not hull or inside(hull, point):
        return point, True
    lo, hi = 0.0, 1.0  # fraction of the way from anchor to point
    for _ in range(20):
        mid = (lo + hi) / 2.0
        candidate = (anchor[0] + (point[0] - anchor[0]) * mid,
                     anchor[1] + (point[1] - anchor[1]) * mid)
        if inside(hull, candidate):
            lo = mid
        else:
            hi = mid
    return (anchor[0] + (point[0] - anchor[0]) * lo,
            anchor[1] + (point[1] - anchor[1]) * lo), False


def double_support_points(before: Polygon | Point, after: Polygon | Point, ds_ticks: int,
                          ss_before_ticks: int, ss_after_ticks: int,
                          hull: Sequence[Point] = ()) -> tuple[Polygon, bool]:
    """Control points p4, p1', p2', p5 of a double support from the end of ``before`` to
    the start of ``after`` (a single support polygon, or a resting point for starting and
    stopping). Returns the points and whether the phase borders are C1 (False only if a
    tangent point had to be pulled into ``hull``)."""
    if isinstance(before[0], tuple):
        p3, p4 = before[2], before[3]  # type: ignore[misc]
        k = ds_ticks / ss_before_ticks
        q1 = (p4[0] + (p4[0] - p3[0]) * k, p4[1] + (p4[1] - p3[1]) * k)
    else:
        p4 = q1 = before  # type: ignore[assignment]
    if isinstance(after[0], tuple):
        p5, p6 = after[0], after[1]  # type: ignore[misc]
        k = ds_ticks / ss_after_ticks
        q2 = (p5[0] - (p6[0] - p5[0]) * k, p5[1] - (p6[1] - p5[1]) * k)
    else:
        p5 = q2 = after  # type: ignore[assignment]
    q1, ok1 = _pull_inside(hull, p4, q1)  # type: ignore[arg-type]
    q2, ok2 = _pull_inside(hull, p5, q2)  # type: ignore[arg-type]
    return (p4, q1, q2, p5), ok1 and ok2  # type: ignore[return-value]
