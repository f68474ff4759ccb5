"""FieldModel: the field's features as the self-locator matches them (field frame, mm).

Point landmarks by kind (the crossings "L", "T", "X", goal posts, penalty marks, the centre
circle's centre) and the landmarks a percept of each kind may be (``candidates``): a
crossing seen only in part looks like a simpler one (a far T whose stem is short in the
image is reported as an L, an X cut by the image border as a T), so an L percept may be
any crossing and a T a T or an X. The straight lines as point-to-line constraints (unit normal and offset,
extent along the line) and the halfway line's direction. Built once from FieldDimensions;
every robot knows it a priori.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from match_runtime.field import FieldDimensions

POINT_KINDS = ("L", "T", "X", "post", "penalty_mark", "circle")
HALFWAY_LINE_DIRECTION_RAD = math.pi / 2  # along the field's y axis
CROSSINGS_SEEN_IN_PART = {"L": ("T", "X"), "T": ("X",)}  # a percept kind: what else it may be


@dataclass(frozen=True)
class FieldLines:
    """Straight lines: ``normal`` (n, 2) unit normals, ``offset`` (n,) with n . p = offset on
    the line, ``direction`` (n, 2) unit directions, ``extent`` (n, 2) of the along-line
    coordinate d . p between the end points."""

    normal: np.ndarray
    offset: np.ndarray
    direction: np.ndarray
    extent: np.ndarray
    angle_rad: np.ndarray  # direction angle modulo pi, in [0, pi)


class FieldModel:
    def __init__(self, field: FieldDimensions) -> None:
        self.field = field
        points: dict[str, list[tuple[float, float]]] = {kind: [] for kind in POINT_KINDS}
        for x, y, kind in field.line_crossings():
            points[kind].append((x, y))
        points["post"] = [p for side in (1, -1) for p in field.goal_post_centres(side)]
        points["penalty_mark"] = [field.penalty_mark(1), field.penalty_mark(-1)]
        points["circle"] = [(0.0, 0.0)]
        self.points = {kind: np.array(value, dtype=float).reshape(-1, 2)
                       for kind, value in points.items()}
        self.candidates = dict(self.points)
        for kind, also in CROSSINGS_SEEN_IN_PART.items():
            self.candidates[kind] = np.concatenate([self.points[k] for k in (kind, *also)])
        # Goals as (left, right) seen from the field centre, +x goal first.
        self.goals = np.array([field.goal_post_centres(1), field.goal_post_centres(-1)], dtype=float)
        self.lines = _lines(field.line_segments())

    def inside_field(self, x_mm: np.ndarray, y_mm: np.ndarray, margin_mm: float) -> np.ndarray:
        """True where the point lies within the field lines grown by ``margin_mm``."""
        return ((np.abs(x_mm) <= self.field.half_length_mm + margin_mm)
                & (np.abs(y_mm) <= self.field.half_width_mm + margin_mm))


def _lines(segments) -> FieldLines:
    start = np.array([s for s, _ in segments], dtype=float)
    end = np.array([e for _, e in segments], dtype=float)
    direction = end - start
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    normal = np.stack([-direction[:, 1], direction[:, 0]], axis=1)
    offset = np.einsum("ij,ij->i", normal, start)
    along = np.stack([np.einsum("ij,ij->i", direction, start),
                      np.einsum("ij,ij->i", direction, end)], axis=1)
    angle = np.mod(np.arctan2(direction[:, 1], direction[:, 0]), math.pi)
    return FieldLines(normal=normal, offset=offset, direction=direction,
                      extent=np.sort(along, axis=1), angle_rad=angle)
