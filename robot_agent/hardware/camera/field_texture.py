"""The field carpet seen from above: an analytic line classifier and a texture built from it.

``line_mask`` answers "is this ground point on a white field line?" exactly (lines of
``line_width_mm`` centred on the rule dimensions, the centre circle, the centre mark and
both penalty marks as 100 mm crosses). ``FieldTexture`` samples it once at texel centres
into a BGR image covering the whole carpet (field plus border strip) which the renderer
warps into the camera image with the ground-to-image homography.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from match_runtime.field import FieldDimensions


def line_mask(x_mm: np.ndarray, y_mm: np.ndarray, field: FieldDimensions) -> np.ndarray:
    """True where the ground point (field frame) lies on a white line or mark."""
    ax, ay = np.abs(x_mm), np.abs(y_mm)  # the markings are symmetric in x and y
    half = field.line_width_mm / 2.0
    hl, hw = field.half_length_mm, field.half_width_mm

    def band(coord, centre):
        return np.abs(coord - centre) <= half

    def span(coord, low, high):
        return (coord >= low) & (coord <= high)

    white = band(ay, hw) & (ax <= hl + half)  # touchlines
    white |= band(ax, hl) & (ay <= hw + half)  # goal lines
    white |= (ax <= half) & (ay <= hw + half)  # halfway line
    for depth, width in ((field.penalty_area_depth_mm, field.penalty_area_width_mm),
                         (field.goal_area_depth_mm, field.goal_area_width_mm)):
        front = hl - depth
        white |= band(ax, front) & (ay <= width / 2.0 + half)  # front line of the area
        white |= band(ay, width / 2.0) & span(ax, front - half, hl)  # its side lines
    radius = field.centre_circle_diameter_mm / 2.0
    white |= np.abs(np.hypot(x_mm, y_mm) - radius) <= half  # centre circle
    mark = field.penalty_mark_size_mm / 2.0
    white |= (ax <= mark) & (ay <= half)  # centre mark across the halfway line
    mark_x = hl - field.penalty_mark_distance_mm
    white |= ((np.abs(ax - mark_x) <= mark) & (ay <= half)) | (
        (np.abs(ax - mark_x) <= half) & (ay <= mark))  # penalty marks (crosses)
    return white


def carpet_half_extent_mm(field: FieldDimensions) -> tuple[float, float]:
    return field.half_length_mm + field.border_mm, field.half_width_mm + field.border_mm


@dataclass(frozen=True)
class FieldTexture:
    """BGR texture of the carpet; texel (row j, column i) has its centre at
    x = -X + (i + 0.5) s, y = Y - (j + 0.5) s (s = mm_per_texel, X, Y carpet half extents)."""

    image_bgr: np.ndarray
    mm_per_texel: float
    half_x_mm: float
    half_y_mm: float

    def texel_to_field(self) -> np.ndarray:
        """3x3 affine map from texel coordinates (i, j, 1) to field (x, y, 1)."""
        s = self.mm_per_texel
        return np.array([[s, 0.0, -self.half_x_mm + 0.5 * s],
                         [0.0, -s, self.half_y_mm - 0.5 * s],
                         [0.0, 0.0, 1.0]])


@lru_cache(maxsize=4)
def field_texture(field: FieldDimensions, mm_per_texel: float,
                  carpet_bgr: tuple[int, int, int], line_bgr: tuple[int, int, int]) -> FieldTexture:
    """Built once per process and parameter set (about 0.1 s at 5 mm per texel)."""
    half_x, half_y = carpet_half_extent_mm(field)
    columns = int(round(2.0 * half_x / mm_per_texel))
    rows = int(round(2.0 * half_y / mm_per_texel))
    xs = (-half_x + (np.arange(columns) + 0.5) * mm_per_texel).astype(np.float32)
    ys = (half_y - (np.arange(rows) + 0.5) * mm_per_texel).astype(np.float32)
    white = line_mask(xs[None, :], ys[:, None], field)
    image = np.empty((rows, columns, 3), dtype=np.uint8)
    image[...] = carpet_bgr
    image[white] = line_bgr
    image.setflags(write=False)
    return FieldTexture(image, mm_per_texel, columns * mm_per_texel / 2.0,
                        rows * mm_per_texel / 2.0)
