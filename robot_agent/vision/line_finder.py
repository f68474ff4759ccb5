"""Field lines, the centre circle, line crossings and the penalty mark (report 3.5.3).

1. Line points: white runs on radial scan lines inside the field boundary, with field on
   both sides (a short blurred transition allowed) and a ground extent that a 50 mm line
   crossed at a shallow angle can have. The point is the run's centre: the midpoint of a
   chord through a band lies on the band's centre line, whatever the crossing angle.
   A run of one or two "other" samples right between field samples is a faint point: a
   far line that noise and blur have lifted out of white (its fragment ends stay open).
2. Chains: points linked in scan-line order (left to right, each line near to far) to the
   active chain whose last point is nearest on the ground, within a gap and without a
   sharp turn in the image: one pass, linear in the points.
3. Fragments: a chain (or, recursively split at its worst point, a sub-chain) whose image
   points fit a straight line with bounded mean and maximum error is a line fragment
   (a ground line is straight in the image); one whose ground tangent direction turns
   steadily one way at about the centre circle's curvature is a circle fragment.
   Collinear line fragments are merged when their union still fits.
4. Centre circle: centre votes (a circle fragment's own centre; both centres at the
   rule's radius through a short straight piece's ends, since far arcs look straight),
   the vote cluster with the most pieces wholly on its ring (then the most others
   mostly on it, or along it at one end) gives the points; Levenberg-Marquardt (scipy
   least_squares, method "lm") fits the centre with the radius fixed, after a
   Gauss-Newton pass has set aside the points far off the ring, each residual scaled
   by the point's expected ground error (a generous bound: a real rim fits to a
   fraction of it, noisy far points of straight lines only loosely). Every circle must
   pass a ring test on the grid: the radial scan lines crossing its ring see something
   not field-coloured there (two straight lines that a wrong circle touches leave the
   rest of its ring plain field). When the votes give none that does, each circle
   fragment seeds known-radius fits on all line points near its ring, and so does each
   short straight piece (a far rim under noise is straight pieces and loose points);
   a circle of straight pieces only must also have the centre circle's surroundings:
   the halfway line through its centre, no other line near, plain field inside. The
   halfway line through the centre orients the circle and gives its two X crossings.
5. Crossings: pairs of roughly perpendicular line fragments; where their intersection lies
   on each (near an end, or inside) gives L (end-end), T (end-inside) or X (inside-inside);
   an end at the image border or too far to be sure makes the kind "unknown".
6. Penalty mark: a small cluster of line points apart from every line and the circle.

The loops over points, chains and candidates run compiled (vision.line_kernels).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

import numpy as np
from msgspec import Struct
from scipy.optimize import least_squares

from match_runtime.field import FIELD, FieldDimensions
from robot_agent.hardware.camera.camera_model import CameraModel
from robot_agent.representations import LineCrossingPercept, LineCrossingPercepts
from robot_agent.vision import line_kernels as kernels
from robot_agent.vision.camera_matrix import ground_covariance_robot_mm2
from robot_agent.vision.color_classifier import FIELD as FIELD_CLASS
from robot_agent.vision.color_classifier import OTHER, WHITE
from robot_agent.representations import (
    CenterCirclePercept,
    CenterCirclePercepts,
    FieldLinePercepts,
    FieldLineSegment,
    PenaltyMarkPercept,
    PenaltyMarkPercepts,
)
from robot_agent.vision.scan_grid import RADIAL, ScanGrid
from robot_agent.vision.segments import FieldBoundary, Segments

CrossingKind = Literal["L", "T", "X", "unknown"]


class LineFinderParameters(Struct, frozen=True, forbid_unknown_fields=True):
    """Thresholds of the line finder (image px, ground mm, degrees)."""

    max_point_extent_mm: float = 700.0  # ground length of a white run that is a line point
    max_transition_samples: int = 3  # "other" samples allowed between white and field (blur)
    max_faint_samples: int = 2  # a run this short of "other" right between field samples is a
    # line point too (a far, thin line that blur and noise lift out of white)
    max_link_mm: float = 450.0  # ground gap between consecutive points of a chain
    max_link_angle_deg: float = 20.0  # chains do not reach back further (ground bearing)
    max_turn_deg: float = 35.0  # image turn between consecutive chain steps
    min_chain_points: int = 3
    min_circle_chain_points: int = 2  # shorter chains still vote for the circle centre
    line_mean_error_px: float = 0.8  # line fragment: mean image distance of points to the fit
    line_max_error_px: float = 2.2  # ... and the largest one
    min_line_length_mm: float = 250.0
    circle_radius_tolerance: float = 0.3  # circle fragment: fitted radius within 30 % of the rule's
    circle_max_error_mm: float = 40.0  # ... and its points this close to it
    circle_error_per_mm: float = 0.04  # ... plus this fraction of their distance
    circle_vote_gate_mm: float = 250.0  # centre votes this close (plus the error fraction) agree
    circle_piece_min_fraction: float = 0.6  # a piece that did not vote adds its points on the
    # found circle when this fraction of them are ...
    circle_piece_min_end_run: int = 4  # ... or this many at one of its ends (only those)
    circle_candidates: int = 6  # fragment fallback: centres seeded by the fragments, at most
    circle_wide_gate: float = 2.0  # ... each refined on the points within this, then ...
    circle_gate: float = 0.8  # ... this many expected ground errors of its ring
    circle_min_points: int = 8  # circle fit: at least this many points ...
    circle_min_arc_deg: float = 40.0  # circle fit: the points span at least this arc
    circle_min_fragment_points: int = 4  # a circle fragment with this many points on the ring
    # makes it round, else ...
    circle_min_line_ratio: float = 3.5  # ... its points' RMS error this many times below that
    # of their best straight line
    circle_max_rms: float = 0.4  # circle fit: RMS of the scaled residuals (a real rim: <= 0.3)
    circle_outlier_residual: float = 1.0  # ... refitted without points this far off the first fit
    ring_tolerance_mm: float = 60.0  # ring test on the grid: samples this close to the ring ...
    ring_tolerance_per_mm: float = 0.02  # ... plus this fraction of their distance
    ring_min_crossings: int = 4  # ... where at least this many radial lines cross it
    ring_min_hit_fraction: float = 0.7  # ... this fraction of them with a non-field sample
    ring_max_step_mm: float = 80.0  # a crossing between samples further apart on the ground
    # (a far, thin line that blur and noise easily hide) counts only when it sees the line
    ring_inside_margin: float = 2.0  # a circle of straight pieces only: the inside of its
    # ring, this many ring tolerances off the ring and the halfway line, ...
    ring_inside_min_samples: int = 5  # ... has at least this many samples ...
    ring_inside_min_field: float = 0.9  # ... this fraction of them field
    middle_line_max_offset_mm: float = 200.0  # halfway line passes this close to the centre
    circle_clear_radius_mm: float = 1500.0  # a circle of straight pieces only: no line but
    # the halfway line this close to its centre (the nearest, penalty area lines: 2850 mm)
    group_angle_deg: float = 6.0  # fragments of one field line: directions this close
    group_offset_mm: float = 60.0  # ... ends this close to the longest one's line
    group_offset_per_mm: float = 0.03  # ... plus this fraction of their distance
    crossing_min_angle_deg: float = 60.0  # crossing lines meet at least this steeply
    max_crossing_distance_mm: float = 4500.0  # farther crossings are "unknown"
    min_crossing_line_mm: float = 400.0  # ... and those of a shorter line (a circle piece?)
    end_tolerance_mm: float = 180.0  # an intersection this close to an end is at the end
    end_tolerance_per_mm: float = 0.04  # ... plus this fraction of its distance
    max_extension_mm: float = 400.0  # intersections further beyond an end are no crossing
    open_border_px: float = 6.0  # an end this close to the image border may go on
    max_sure_distance_mm: float = 5000.0  # ends further away may go on (too thin to see)
    mark_max_extent_mm: float = 200.0  # penalty mark: its points within this extent
    mark_min_points: int = 2
    mark_max_candidates: int = 4  # clusters tried, largest first
    mark_max_run_mm: float = 150.0  # white runs through the 100 mm cross (plus 1.5 samples)
    mark_ring_mm: tuple[float, float] = (110.0, 260.0)  # verification ring about the mark ...
    mark_ring_min_samples: int = 6  # ... with at least this many samples
    mark_ring_min_field: float = 0.9  # ... this fraction of them field
    mark_max_distance_mm: float = 3000.0
    mark_min_clearance_mm: float = 250.0  # ... and this far from every line and the circle (the
    # penalty area front line is 350 mm from the mark)
    pixel_sigma_px: float = 0.7  # image error of a line point (covariances)

    def __post_init__(self) -> None:
        for name in self.__struct_fields__:
            value = getattr(self, name)
            if (min(value) if isinstance(value, tuple) else value) < 0:
                raise ValueError(f"{name} must be >= 0")
        if not 0.0 < self.mark_ring_mm[0] < self.mark_ring_mm[1]:
            raise ValueError("mark_ring_mm must be (inner, outer) with 0 < inner < outer")
        if not 0.0 < self.mark_ring_min_field <= 1.0:
            raise ValueError("mark_ring_min_field must be within (0, 1]")
        if self.min_chain_points < 2 or self.min_circle_chain_points < 2 or self.mark_min_points < 1:
            raise ValueError("min_chain_points and min_circle_chain_points must be >= 2, "
                             "mark_min_points >= 1")
        if not self.line_mean_error_px <= self.line_max_error_px:
            raise ValueError("line_mean_error_px must not exceed line_max_error_px")
        if not 0.0 < self.circle_piece_min_fraction <= 1.0:
            raise ValueError("circle_piece_min_fraction must be within (0, 1]")
        if not 0.0 < self.ring_inside_min_field <= 1.0:
            raise ValueError("ring_inside_min_field must be within (0, 1]")
        if not 0.0 < self.ring_min_hit_fraction <= 1.0:
            raise ValueError("ring_min_hit_fraction must be within (0, 1]")
        if not 0.0 < self.circle_gate <= self.circle_wide_gate:
            raise ValueError("need 0 < circle_gate <= circle_wide_gate")
        if not 0.0 < self.circle_radius_tolerance < 1.0:
            raise ValueError("circle_radius_tolerance must be within (0, 1)")
        if not 0.0 < self.crossing_min_angle_deg <= 90.0:
            raise ValueError("crossing_min_angle_deg must be within (0, 90]")
        if self.pixel_sigma_px <= 0.0:
            raise ValueError("pixel_sigma_px must be > 0")


@dataclass(frozen=True)
class LinePoints:
    """Centres of the white runs that may be field lines, in scan-line order."""

    line: np.ndarray  # (P,) scan line index
    pixel_px: np.ndarray  # (P, 2) float
    ground_robot_mm: np.ndarray  # (P, 2)
    run_mm: np.ndarray | None = None  # (P,) ground length of the white run
    step_mm: np.ndarray | None = None  # (P,) ground length of one sample there
    faint: np.ndarray | None = None  # (P,) bool: from an "other" run, not a white one

    def __len__(self) -> int:
        return len(self.line)


@dataclass(frozen=True)
class LineFragment:
    """A straight piece: image fit through its points, ends back-projected on the ground."""

    points: np.ndarray  # indices into LinePoints, in chain order
    start_robot_mm: np.ndarray  # (2,)
    end_robot_mm: np.ndarray
    start_open: bool  # the line may go on beyond this end (image border, far away)
    end_open: bool

    @cached_property
    def direction(self) -> np.ndarray:
        return (self.end_robot_mm - self.start_robot_mm) / max(self.length_mm, 1e-9)

    @cached_property
    def length_mm(self) -> float:
        return math.hypot(*(self.end_robot_mm - self.start_robot_mm).tolist())


@dataclass(frozen=True)
class Crossing:
    position_robot_mm: np.ndarray
    covariance_robot_mm2: tuple[float, float, float]
    kind: CrossingKind


@dataclass(frozen=True)
class CenterCircle:
    centre_robot_mm: np.ndarray
    covariance_robot_mm2: tuple[float, float, float]
    orientation_robot_rad: float | None  # halfway line direction (mod pi) when seen
    points: np.ndarray  # indices into LinePoints used in the fit


@dataclass(frozen=True)
class LineFinderResult:
    points: LinePoints
    chains: list[np.ndarray]
    lines: list[LineFragment]
    circle_fragments: list[np.ndarray]
    crossings: list[Crossing]
    circle: CenterCircle | None
    penalty_mark_robot_mm: np.ndarray | None
    penalty_mark_covariance_robot_mm2: tuple[float, float, float] | None = None
    debug: dict = field(default_factory=dict)  # image-space drawing aids, only when asked

    def line_percepts(self) -> FieldLinePercepts:
        return FieldLinePercepts(lines=tuple(
            FieldLineSegment(start_robot_mm=_vec(f.start_robot_mm), end_robot_mm=_vec(f.end_robot_mm))
            for f in self.lines))

    def crossing_percepts(self) -> LineCrossingPercepts:
        """The crossings of known kind (unknown ones are left out)."""
        return LineCrossingPercepts(crossings=tuple(
            LineCrossingPercept(position_robot_mm=_vec(c.position_robot_mm),
                                covariance_robot_mm2=c.covariance_robot_mm2, kind=c.kind)
            for c in self.crossings if c.kind != "unknown"))

    def circle_percepts(self) -> CenterCirclePercepts:
        if self.circle is None:
            return CenterCirclePercepts()
        return CenterCirclePercepts(circle=CenterCirclePercept(
            position_robot_mm=_vec(self.circle.centre_robot_mm),
            covariance_robot_mm2=self.circle.covariance_robot_mm2,
            orientation_robot_rad=self.circle.orientation_robot_rad))

    def penalty_mark_percepts(self) -> PenaltyMarkPercepts:
        if self.penalty_mark_robot_mm is None:
            return PenaltyMarkPercepts()
        return PenaltyMarkPercepts(mark=PenaltyMarkPercept(
            position_robot_mm=_vec(self.penalty_mark_robot_mm),
            covariance_robot_mm2=self.penalty_mark_covariance_robot_mm2))


def _vec(point) -> tuple[float, float]:
    return (float(point[0]), float(point[1]))


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z of the cross product of 2D vectors (b may be (N, 2))."""
    return a[0] * b[..., 1] - a[1] * b[..., 0]


def _cov(matrix: np.ndarray) -> tuple[float, float, float]:
    return (float(matrix[0, 0]), float(matrix[0, 1]), float(matrix[1, 1]))


# --------------------------------------------------------------------------- 1. line points
def line_points(grid: ScanGrid, segments: Segments, boundary: FieldBoundary,
                params: LineFinderParameters) -> LinePoints:
    """White runs with field on both sides, and faint ones (one compiled pass over the
    segments)."""
    lines, pixel, ground, extent, step, faint = kernels.line_points(
        segments.line, segments.start, segments.end, segments.cls, grid.u_px, grid.v_px,
        grid.ground_robot_mm, grid.line_kind, boundary.last_field_sample,
        params.max_transition_samples, params.max_faint_samples, params.max_point_extent_mm,
        WHITE, OTHER, RADIAL)
    return LinePoints(lines, pixel, ground, extent, step, faint)


# --------------------------------------------------------------------------- 2. chains
def link_chains(points: LinePoints, grid: ScanGrid, params: LineFinderParameters,
                ) -> list[np.ndarray]:
    """Chains of point indices in scan-line order (one pass over the points)."""
    if not len(points):
        return []
    chain_of, count = kernels.link_chains(
        points.line, grid.line_angle_rad[points.line], points.ground_robot_mm[:, 0],
        points.ground_robot_mm[:, 1], points.pixel_px[:, 0], points.pixel_px[:, 1],
        params.max_link_mm, math.radians(params.max_link_angle_deg),
        math.cos(math.radians(params.max_turn_deg)))
    order = np.argsort(chain_of, kind="stable")  # each chain's points stay in scan order
    sizes = np.bincount(chain_of, minlength=count)
    shortest = min(params.min_chain_points, params.min_circle_chain_points)
    return [chain for chain, size in zip(np.split(order, np.cumsum(sizes)[:-1]), sizes.tolist())
            if size >= shortest]


# --------------------------------------------------------------------------- 3. fragments
def _image_line_fit(pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Total least squares: (centroid, unit direction, |distances| of the points); the
    principal axis of the 2x2 scatter in closed form."""
    centroid = pixels.mean(axis=0)
    centred = pixels - centroid
    (sxx, sxy), (_, syy) = (centred.T @ centred).tolist()
    angle = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
    direction = np.array([math.cos(angle), math.sin(angle)])
    return centroid, direction, np.abs(centred @ np.array([-direction[1], direction[0]]))


def _fits_line_members(pixels: np.ndarray, members: np.ndarray,
                       params: LineFinderParameters) -> bool:
    mean_error, max_error = kernels.fit_line(pixels[:, 0], pixels[:, 1], members)[4:6]
    return mean_error <= params.line_mean_error_px and max_error <= params.line_max_error_px


def fits_line(pixels: np.ndarray, params: LineFinderParameters) -> bool:
    """Bounded mean and maximum image distance of the points to their fitted line."""
    if len(pixels) < 2:
        return False
    return _fits_line_members(np.asarray(pixels, float), np.arange(len(pixels)), params)


def _algebraic_circle(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Kasa fit: centre and radius minimising the algebraic circle error."""
    cx, cy, radius = kernels.kasa_circle(points[:, 0], points[:, 1], np.arange(len(points)))
    return np.array([cx, cy]), radius


def is_circle_fragment(ground: np.ndarray, params: LineFinderParameters,
                       radius_mm: float) -> bool:
    """Tangent directions turning steadily one way, at about the circle's curvature."""
    ground = np.asarray(ground, float)
    return kernels.is_circle_fragment(ground[:, 0], ground[:, 1], np.arange(len(ground)),
                                      radius_mm, params.circle_radius_tolerance,
                                      params.circle_max_error_mm, params.circle_error_per_mm)


def points_on_circle(ground: np.ndarray, centre: np.ndarray, radius_mm: float,
                     params: LineFinderParameters) -> bool:
    """Every point within the (distance-dependent) tolerance of the circle."""
    error = np.abs(np.hypot(*(ground - centre).T) - radius_mm)
    tolerance = params.circle_max_error_mm + params.circle_error_per_mm * np.hypot(*ground.T)
    return bool(np.all(error <= tolerance))


def split_chains(chains: list[np.ndarray], points: LinePoints, params: LineFinderParameters,
                 radius_mm: float) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """(line sub-chains, circle sub-chains) of all chains: a chain that is neither is split
    at its point farthest from the chord of its ends, recursively (one compiled pass)."""
    if not chains:
        return [], []
    order = np.concatenate(chains)
    chain_start = np.cumsum([0] + [len(c) for c in chains])
    starts, ends, kinds = kernels.split_chains(
        order, chain_start, points.pixel_px[:, 0], points.pixel_px[:, 1],
        points.ground_robot_mm[:, 0], points.ground_robot_mm[:, 1], params.min_chain_points,
        params.line_mean_error_px, params.line_max_error_px, radius_mm,
        params.circle_radius_tolerance, params.circle_max_error_mm, params.circle_error_per_mm)
    lines: list[np.ndarray] = []
    circles: list[np.ndarray] = []
    for start, end, kind in zip(starts.tolist(), ends.tolist(), kinds.tolist()):
        (circles if kind else lines).append(order[start:end])
    return lines, circles


def split_fragments(chain: np.ndarray, points: LinePoints, params: LineFinderParameters,
                    radius_mm: float) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """``split_chains`` of one chain."""
    return split_chains([chain], points, params, radius_mm)


def _part_fits(parts: list[np.ndarray], pixels: np.ndarray,
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Image line fits of the parts: (P, 6) centroid, direction, mean and max error,
    and (P, 2) the point indices of each part's extreme points along its fit and the
    parts' points concatenated."""
    members = np.concatenate(parts)
    part_start = np.cumsum([0] + [len(p) for p in parts])
    fits, extremes = kernels.line_fits(pixels[:, 0], pixels[:, 1], members, part_start)
    return fits, members[extremes + part_start[:-1, None]], members


def make_fragments(parts: list[np.ndarray], points: LinePoints, camera: CameraModel,
                   params: LineFinderParameters) -> list[LineFragment]:
    """Ends = the extreme points projected on the image fit, back-projected to the ground
    (all fragments in one back-projection); too short ones are dropped. An end at a faint
    point is open: the line is at the edge of what the classifier sees there and may go
    on unseen."""
    if not parts:
        return []
    fits, extremes, _ = _part_fits(parts, points.pixel_px)
    ends = extremes.reshape(-1)  # per part its lowest, then its highest point
    centroid, direction = np.repeat(fits[:, :2], 2, axis=0), np.repeat(fits[:, 2:4], 2, axis=0)
    along = np.einsum("ij,ij->i", points.pixel_px[ends] - centroid, direction)
    ends_px = centroid + along[:, None] * direction
    faint_end = points.faint[ends] if points.faint is not None else np.zeros(len(ends), bool)
    ground, valid = camera.back_project_pixel_to_ground(ends_px)
    k = camera.intrinsics
    margin = params.open_border_px
    open_end = ((ends_px[:, 0] < margin) | (ends_px[:, 1] < margin)
                | (ends_px[:, 0] > k.width_px - 1 - margin) | (ends_px[:, 1] > k.height_px - 1 - margin)
                | (np.hypot(ground[:, 0], ground[:, 1]) > params.max_sure_distance_mm)
                | faint_end).tolist()
    length = np.hypot(*(ground[1::2, :2] - ground[0::2, :2]).T)
    keep = (valid[0::2] & valid[1::2] & (length >= params.min_line_length_mm)).tolist()
    return [LineFragment(part, ground[2 * i, :2], ground[2 * i + 1, :2], open_end[2 * i],
                         open_end[2 * i + 1])
            for i, part in enumerate(parts) if keep[i]]


def merge_fragments(parts: list[np.ndarray], points: LinePoints,
                    params: LineFinderParameters) -> list[np.ndarray]:
    """Greedily unite line sub-chains whose union still fits one image line (tried only
    when one's centroid lies near the other's line)."""
    if not parts:
        return []
    parts = sorted(parts, key=len, reverse=True)
    pixels = points.pixel_px
    part_fits = _part_fits(parts, pixels)[0].tolist()
    merged: list[np.ndarray] = []
    fits: list[list[float]] = []  # centroid u, v, direction u, v of each merged part
    for part, (cu, cv, du_part, dv_part, _, _) in zip(parts, part_fits):
        for index, existing in enumerate(merged):
            ou, ov, du, dv = fits[index]
            if abs((cu - ou) * dv - (cv - ov) * du) > 2.0 * params.line_max_error_px:
                continue
            union = np.concatenate([existing, part])
            fit = kernels.fit_line(pixels[:, 0], pixels[:, 1], union)
            if fit[4] <= params.line_mean_error_px and fit[5] <= params.line_max_error_px:
                merged[index] = union
                fits[index] = list(fit[:4])
                break
        else:
            merged.append(part)
            fits.append([cu, cv, du_part, dv_part])
    return merged


def group_fragments(fragments: list[LineFragment], params: LineFinderParameters,
                    ) -> list[LineFragment]:
    """Fragments on one ground line (a field line broken by a crossing, an occluder or
    missing thin pieces) as one fragment spanning all of them; its ends are open when
    the extreme member's end is."""
    groups: list[list[LineFragment]] = []
    max_angle = math.radians(params.group_angle_deg)
    for fragment in sorted(fragments, key=lambda f: f.length_mm, reverse=True):
        for group in groups:
            reference = group[0]
            if abs(float(_cross(reference.direction, fragment.direction))) > math.sin(max_angle):
                continue
            ends = np.array([fragment.start_robot_mm, fragment.end_robot_mm])
            offset = np.abs(_cross(reference.direction, ends - reference.start_robot_mm))
            tolerance = params.group_offset_mm + params.group_offset_per_mm * np.hypot(*ends.T)
            if np.all(offset <= tolerance):
                group.append(fragment)
                break
        else:
            groups.append([fragment])
    merged = []
    for group in groups:
        reference = group[0]
        if len(group) == 1:
            merged.append(reference)
            continue
        ends = [(_position_on(reference, f.start_robot_mm), f.start_open) for f in group]
        ends += [(_position_on(reference, f.end_robot_mm), f.end_open) for f in group]
        low, high = min(ends), max(ends)
        merged.append(LineFragment(np.concatenate([f.points for f in group]),
                                   reference.start_robot_mm + low[0] * reference.direction,
                                   reference.start_robot_mm + high[0] * reference.direction,
                                   low[1], high[1]))
    return merged


# --------------------------------------------------------------------------- 4. circle
def _point_sigma_mm(ground: np.ndarray) -> np.ndarray:
    """Expected ground error of a line point (grows with distance)."""
    return 15.0 + 0.03 * np.hypot(*ground.T)


def fit_center_circle(ground: np.ndarray, radius_mm: float, params: LineFinderParameters,
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(centre, 2x2 covariance, mask of the points kept) by Levenberg-Marquardt with the
    radius fixed, without the points that lie far off a first fit (a point of a crossing
    line, a noisy far one), or None when the points span too short an arc or do not
    fit."""
    if len(ground) < params.circle_min_points:
        return None
    centre0, radius0 = _algebraic_circle(ground)
    wrong_radius = not math.isfinite(radius0) or \
        abs(radius0 - radius_mm) > params.circle_radius_tolerance * radius_mm
    if wrong_radius and _angular_span(np.arctan2(*(ground - centre0).T[::-1])) > math.pi / 3.0:
        return None  # an arc this wide measures its radius: not the centre circle
    if wrong_radius:
        # Start on the concave side of the points at the rule's radius.
        chord = ground[-1] - ground[0]
        normal = np.array([-chord[1], chord[0]]) / max(float(np.hypot(*chord)), 1e-9)
        middle = ground[len(ground) // 2]
        side = np.sign((centre0 - middle) @ normal) if math.isfinite(radius0) else 1.0
        centre0 = middle + (side or 1.0) * radius_mm * normal
    min_arc = math.radians(params.circle_min_arc_deg)
    if _angular_span(np.arctan2(*(ground - centre0).T[::-1])) < 0.8 * min_arc:
        return None  # too short an arc about the start: not worth the fit
    sigma = _point_sigma_mm(ground)
    # Gauss-Newton on all points (in the kernel) finds the far-off ones first, so that
    # the Levenberg-Marquardt fit runs once, on the others.
    gx, gy = ground[:, 0], ground[:, 1]  # strided, as in the fallback: one compiled variant
    start_x, start_y, _, _ = kernels.ring_fit(gx, gy, sigma, float(centre0[0]), float(centre0[1]),
                                              radius_mm, math.inf, 20)
    kept = np.abs(np.hypot(gx - start_x, gy - start_y) - radius_mm) / sigma \
        <= params.circle_outlier_residual
    if kept.sum() < params.circle_min_points:
        return None
    points, scale = ground[kept], sigma[kept]

    def residuals(centre: np.ndarray) -> np.ndarray:
        return (np.hypot(*(points - centre).T) - radius_mm) / scale

    def jacobian(centre: np.ndarray) -> np.ndarray:
        offset = points - centre
        distance = np.maximum(np.hypot(*offset.T), 1e-9)
        return -offset / (distance * scale)[:, None]

    result = least_squares(residuals, np.array([start_x, start_y]), jac=jacobian, method="lm")
    centre = result.x
    rms = float(np.sqrt(np.mean(result.fun ** 2)))
    bearing = np.arctan2(*(ground[kept] - centre).T[::-1])
    arc = _angular_span(bearing)
    if rms > params.circle_max_rms or arc < min_arc:
        return None
    (a, b), (_, d) = (result.jac.T @ result.jac).tolist()
    determinant = a * d - b * b
    if determinant <= 0.0:
        return None
    covariance = np.array([[d, -b], [-b, a]]) * (max(rms ** 2, 1.0) / determinant)
    return centre, covariance, kept


def bends(ground: np.ndarray, centre: np.ndarray, radius_mm: float,
          params: LineFinderParameters) -> bool:
    """The points lie much closer to the circle than to their best straight line (noisy
    far points of one straight field line fit both about equally)."""
    _, _, line_error = _image_line_fit(ground)  # total least squares, here on the ground
    circle_error = np.hypot(*(ground - centre).T) - radius_mm
    return bool(np.sqrt(np.mean(line_error ** 2))
                >= params.circle_min_line_ratio * np.sqrt(np.mean(circle_error ** 2)))


def _chord_centres(ground: np.ndarray, parts: list[np.ndarray], radius_mm: float,
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(indices of the parts whose end-to-end chord fits in the circle, (2 K, 2) the two
    centres at the rule's radius through each such chord's ends, one per side)."""
    return kernels.chord_centres(
        ground[:, 0], ground[:, 1], np.fromiter((part[0] for part in parts), np.int64, len(parts)),
        np.fromiter((part[-1] for part in parts), np.int64, len(parts)), radius_mm)


def _angular_span(bearing_rad: np.ndarray) -> float:
    """Smallest arc containing all the bearings."""
    ordered = np.sort(np.mod(bearing_rad, 2.0 * math.pi))
    gaps = np.diff(np.append(ordered, ordered[0] + 2.0 * math.pi))
    return float(2.0 * math.pi - gaps.max())


# --------------------------------------------------------------------------- 5. crossings
def _position_on(fragment: LineFragment, point: np.ndarray) -> float:
    return float((point - fragment.start_robot_mm) @ fragment.direction)


def classify_crossing(first: LineFragment, second: LineFragment,
                      params: LineFinderParameters) -> tuple[np.ndarray, CrossingKind] | None:
    """Intersection and kind of two fragments, None when they do not cross."""
    (d1x, d1y), (d2x, d2y) = first.direction.tolist(), second.direction.tolist()
    cross = d1x * d2y - d1y * d2x
    if abs(cross) < math.sin(math.radians(params.crossing_min_angle_deg)):
        return None
    # first.start + s d1 = second.start + t d2 (Cramer's rule)
    (ax, ay), (bx, by) = first.start_robot_mm.tolist(), second.start_robot_mm.tolist()
    s = ((bx - ax) * d2y - (by - ay) * d2x) / cross
    point = np.array([ax + s * d1x, ay + s * d1y])
    tolerance = params.end_tolerance_mm + params.end_tolerance_per_mm * float(np.hypot(*point))
    kinds = []
    for fragment in (first, second):
        along = _position_on(fragment, point)
        if along < -params.max_extension_mm or along > fragment.length_mm + params.max_extension_mm:
            return None
        at_start, at_end = along <= tolerance, along >= fragment.length_mm - tolerance
        if at_start and at_end:
            return None  # too short to tell
        if at_start or at_end:
            kinds.append("open" if (fragment.start_open if at_start else fragment.end_open)
                         else "end")
        else:
            kinds.append("inside")
    if ("open" in kinds or float(np.hypot(*point)) > params.max_crossing_distance_mm
            or min(first.length_mm, second.length_mm) < params.min_crossing_line_mm):
        return point, "unknown"
    ends = kinds.count("end")
    return point, ("L" if ends == 2 else "T" if ends == 1 else "X")


# --------------------------------------------------------------------------- the finder
class LineFinder:
    """Everything above for one image; no state between images."""

    def __init__(self, params: LineFinderParameters | None = None,
                 field_dimensions: FieldDimensions = FIELD) -> None:
        self.params = params or LineFinderParameters()
        self.field = field_dimensions
        self.radius_mm = field_dimensions.centre_circle_diameter_mm / 2.0

    def find(self, camera: CameraModel, grid: ScanGrid, classes: np.ndarray,
             segments: Segments, boundary: FieldBoundary, debug: bool = False,
             ) -> LineFinderResult:
        params = self.params
        points = line_points(grid, segments, boundary, params)
        chains = link_chains(points, grid, params) if len(points) else []
        # Chains too short for a line are still chords of a far arc.
        short_parts = [c for c in chains if len(c) < params.min_chain_points]
        line_parts, circle_parts = split_chains(
            [c for c in chains if len(c) >= params.min_chain_points], points, params,
            self.radius_mm)
        line_parts = merge_fragments(line_parts, points, params)
        on_ring = self._ring_test(grid, classes, boundary)
        fragments = make_fragments(line_parts, points, camera, params)
        circle = self._voted_circle(points, circle_parts, line_parts + short_parts)
        if circle is None or not on_ring(circle.centre_robot_mm):
            circle = self._fragment_circle(
                points, circle_parts, on_ring, line_parts + short_parts,
                self._surroundings_test(fragments, points, grid, classes, boundary))
        if circle is not None:
            fragments = [f for f in fragments if not self._on_circle(f, points, circle)]
        fragments = group_fragments(fragments, params)
        middle = self._middle_line(fragments, circle)
        if circle is not None and middle is not None:
            circle = CenterCircle(circle.centre_robot_mm, circle.covariance_robot_mm2,
                                  float(math.atan2(middle.direction[1], middle.direction[0])),
                                  circle.points)
        crossings = self._crossings(fragments, circle, middle, camera)
        mark, mark_cov = self._penalty_mark(points, circle_parts, fragments, circle, camera, grid,
                                            classes)
        return LineFinderResult(points, chains, fragments, circle_parts, crossings, circle,
                                mark, mark_cov,
                                self._debug(points, chains, circle_parts) if debug else {})

    @staticmethod
    def _debug(points: LinePoints, chains: list[np.ndarray],
               circle_parts: list[np.ndarray]) -> dict:
        """Pixel polylines of the chains and circle fragments (the fits are in the result)."""
        return {"chains_px": [points.pixel_px[c] for c in chains],
                "circle_fragments_px": [points.pixel_px[c] for c in circle_parts]}

    # ----------------------------------------------------------------- circle
    def _voted_circle(self, points: LinePoints, circle_parts: list[np.ndarray],
                      line_parts: list[np.ndarray]) -> CenterCircle | None:
        """Centre votes: a circle fragment's own (algebraic) centre, and for a short
        straight piece (a chord, far arcs look straight) the two points at the chord's
        sagitta distance on both sides. The centre with the most supporting pieces whose
        points lie on its circle (then the most other pieces mostly on it) is refined by
        the LM fit on all their points; without a circle fragment among them the points
        must also be clearly rounder than straight."""
        ground = points.ground_robot_mm
        params = self.params
        votes, sources = [], []
        for index, part in enumerate(circle_parts):
            centre, radius = _algebraic_circle(ground[part])
            if math.isfinite(radius):
                votes.append(centre)
                sources.append(index)
        # A longer straight piece casts no vote but may still add its points on the circle.
        pieces = list(circle_parts) + list(line_parts)
        if line_parts:
            chords, centres = _chord_centres(ground, line_parts, self.radius_mm)
            votes += list(centres)
            sources += np.repeat(len(circle_parts) + chords, 2).tolist()
        if not votes:
            return None
        members = np.concatenate(pieces)
        piece_start = np.cumsum([0] + [len(p) for p in pieces])
        member_ground = ground[members]
        _, _, role, on_point = kernels.best_vote(
            np.array(votes), np.array(sources), params.circle_vote_gate_mm,
            params.circle_error_per_mm, member_ground[:, 0].copy(), member_ground[:, 1].copy(),
            piece_start, self.radius_mm,
            params.circle_max_error_mm + params.circle_error_per_mm * np.hypot(*member_ground.T),
            2.0 * params.circle_max_rms * _point_sigma_mm(member_ground),
            params.circle_piece_min_fraction, params.circle_piece_min_end_run)
        support, extra = np.flatnonzero(role == 1).tolist(), np.flatnonzero(role == 2).tolist()
        if not support:
            return None
        starts = piece_start[:-1].tolist()
        if len(support) + len(extra) == 1 and support[0] >= len(circle_parts):
            return None  # a single straight piece is no circle
        used = np.concatenate([pieces[k] for k in support] + [
            pieces[k][on_point[starts[k]:starts[k] + len(pieces[k])]] for k in extra])
        fit = fit_center_circle(ground[used], self.radius_mm, params)
        if fit is None:
            return None
        centre, covariance, kept = fit
        used = used[kept]
        round_pieces = [k for k in (*support, *extra) if k < len(circle_parts)]
        if not round_pieces and not bends(ground[used], centre, self.radius_mm, params):
            return None  # straight pieces only, and as straight as they are round
        return CenterCircle(centre, _cov(covariance), None, used)

    def _fragment_circle(self, points: LinePoints, circle_parts: list[np.ndarray],
                         on_ring: Callable[[np.ndarray], bool],
                         straight_parts: list[np.ndarray] = (),
                         surroundings: Callable[[np.ndarray], bool] = lambda centre: False,
                         ) -> CenterCircle | None:
        """When the votes found no circle: each circle fragment seeds centres (its
        algebraic centre, and the two at the rule's radius through its ends: an arc of
        a noisy far rim measures its radius poorly), and so does each straight piece
        short enough to be a chord (a far rim under noise breaks into short straight
        pieces and loose points that no chain joins); each is refined on all line points
        near its ring with the known radius as the constraint (Gauss-Newton in the
        kernel; a fragment chained on into a line or another piece of the rim adds what
        lies on the ring). A candidate needs enough points over a wide enough arc and
        the ring test (``on_ring``); one seeded by a fragment needs that fragment's
        points among them, one seeded by a straight piece needs all of that piece's,
        points clearly rounder than straight (``bends``) and the centre circle's
        surroundings (``surroundings``). The one with the most points is fitted by
        Levenberg-Marquardt."""
        if not circle_parts and not len(straight_parts):
            return None
        ground = points.ground_robot_mm
        params = self.params
        radius = self.radius_mm
        seeds = []
        if circle_parts:
            chords, centres = _chord_centres(ground, circle_parts, radius)
            chord_of = dict(zip(chords.tolist(), range(len(chords))))
            for index, part in enumerate(circle_parts):
                centre, fitted = _algebraic_circle(ground[part])
                if abs(fitted - radius) <= params.circle_radius_tolerance * radius:
                    seeds.append(centre)
                if index in chord_of:
                    seeds += [centres[2 * chord_of[index]], centres[2 * chord_of[index] + 1]]
        seeds = seeds[:params.circle_candidates]
        round_seeds = len(seeds)
        seed_parts: list[np.ndarray] = [np.zeros(0, np.int64)] * round_seeds
        if len(straight_parts):
            chords, centres = _chord_centres(ground, list(straight_parts), radius)
            seeds += list(centres)
            seed_parts += [straight_parts[k] for k in np.repeat(chords, 2).tolist()]
        if not seeds:
            return None
        in_fragment = np.zeros(len(points), bool)
        if circle_parts:
            in_fragment[np.concatenate(circle_parts)] = True
        centres, inliers, counts, fragment_counts, held = kernels.seeded_rings(
            ground[:, 0], ground[:, 1], _point_sigma_mm(ground), np.array(seeds), radius,
            params.circle_wide_gate, params.circle_gate, 10, in_fragment,
            np.cumsum([0] + [len(p) for p in seed_parts]), np.concatenate(seed_parts))
        best, best_count, best_round = None, params.circle_min_points - 1, False
        for k, (count, fragment_count, seed_held) in enumerate(zip(
                counts.tolist(), fragment_counts.tolist(), held.tolist())):
            is_round = k < round_seeds
            if count <= best_count or not seed_held or (
                    is_round and fragment_count < params.circle_min_fragment_points):
                continue  # too few points, or a straight piece off the ring it seeded
            used, centre = ground[inliers[k]], centres[k]
            if not is_round and not (surroundings(centre) and bends(used, centre, radius, params)):
                continue
            if _angular_span(np.arctan2(used[:, 1] - centre[1], used[:, 0] - centre[0])) \
                    < math.radians(params.circle_min_arc_deg) or not on_ring(centre):
                continue
            best, best_count, best_round = np.flatnonzero(inliers[k]), count, is_round
        if best is None:
            return None
        fit = fit_center_circle(ground[best], radius, params)
        if fit is None:
            return None
        kept = best[fit[2]]
        if not best_round and not bends(ground[kept], fit[0], radius, params):
            return None
        return CenterCircle(fit[0], _cov(fit[1]), None, kept)

    def _surroundings_test(self, fragments: list[LineFragment], points: LinePoints,
                           grid: ScanGrid, classes: np.ndarray, boundary: FieldBoundary,
                           ) -> Callable[[np.ndarray], bool]:
        """Whether what lies about a candidate centre looks like the centre circle's
        surroundings: a line fragment passes through the centre (the halfway line cuts
        the circle); no other one comes near (the nearest other field lines are metres
        away; a ring wrongly laid through the lines about a goal area has them close
        by) but pieces of the ring, and no two of those cross like two field lines at a
        corner; and the inside of the ring, off the halfway line, is seen on the grid
        and is plain field."""
        params = self.params
        directions = np.array([f.direction for f in fragments]).reshape(-1, 2)
        starts = np.array([f.start_robot_mm for f in fragments]).reshape(-1, 2)

        def plausible(centre: np.ndarray) -> bool:
            relative = centre - starts
            offsets = np.abs(directions[:, 0] * relative[:, 1] - directions[:, 1] * relative[:, 0])
            if not np.any(offsets < params.middle_line_max_offset_mm):
                return False  # no halfway line
            halfway = fragments[int(np.argmin(offsets))]
            rim: list[LineFragment] = []
            for fragment, offset in zip(fragments, offsets.tolist()):
                if offset < params.middle_line_max_offset_mm:
                    if fragment.length_mm > halfway.length_mm:
                        halfway = fragment  # the longest one through the centre
                elif self._points_on_circle(points.ground_robot_mm[fragment.points], centre):
                    rim.append(fragment)
                else:
                    along = np.clip(_position_on(fragment, centre), 0.0, fragment.length_mm)
                    nearest = fragment.start_robot_mm + along * fragment.direction
                    if np.hypot(*(nearest - centre)) < params.circle_clear_radius_mm:
                        return False
            if any(classify_crossing(first, second, params) is not None
                   for i, first in enumerate(rim) for second in rim[i + 1:]):
                return False
            samples, field = kernels.ring_inside(
                grid.ground_robot_mm[:, 0], grid.ground_robot_mm[:, 1], grid.line_start,
                grid.line_kind, boundary.last_field_sample, classes, float(centre[0]),
                float(centre[1]), self.radius_mm,
                params.ring_inside_margin * params.ring_tolerance_mm,
                params.ring_inside_margin * params.ring_tolerance_per_mm,
                float(halfway.start_robot_mm[0]), float(halfway.start_robot_mm[1]),
                float(halfway.direction[0]), float(halfway.direction[1]))
            return samples >= params.ring_inside_min_samples and \
                field >= params.ring_inside_min_field * samples
        return plausible

    def _ring_test(self, grid: ScanGrid, classes: np.ndarray, boundary: FieldBoundary,
                   ) -> Callable[[np.ndarray], bool]:
        """Verification of a circle candidate on the grid: radial lines that cross its
        ring inside the field boundary mostly see something not field-coloured there
        (the line, or what stands on it); two straight lines that a wrong circle
        touches leave the rest of its ring plain field."""
        params = self.params

        def on_ring(centre: np.ndarray) -> bool:
            crossings, hits = kernels.ring_support(
                grid.ground_robot_mm[:, 0], grid.ground_robot_mm[:, 1], grid.line_start,
                grid.line_kind, boundary.last_field_sample, classes, float(centre[0]),
                float(centre[1]), self.radius_mm, params.ring_tolerance_mm,
                params.ring_tolerance_per_mm, params.ring_max_step_mm)
            return crossings >= params.ring_min_crossings and \
                hits >= params.ring_min_hit_fraction * crossings
        return on_ring

    def _points_on_circle(self, ground: np.ndarray, centre: np.ndarray) -> bool:
        return points_on_circle(ground, centre, self.radius_mm, self.params)

    def _on_circle(self, fragment: LineFragment, points: LinePoints, circle: CenterCircle) -> bool:
        return self._points_on_circle(points.ground_robot_mm[fragment.points], circle.centre_robot_mm)

    def _middle_line(self, fragments: list[LineFragment], circle: CenterCircle | None,
                     ) -> LineFragment | None:
        if circle is None:
            return None
        best, best_offset = None, self.params.middle_line_max_offset_mm
        for fragment in fragments:
            d = fragment.direction
            offset = abs(float(_cross(d, circle.centre_robot_mm - fragment.start_robot_mm)))
            if offset < best_offset:
                best, best_offset = fragment, offset
        return best

    # ----------------------------------------------------------------- crossings
    def _crossings(self, fragments: list[LineFragment], circle: CenterCircle | None,
                   middle: LineFragment | None, camera: CameraModel) -> list[Crossing]:
        found: list[tuple[np.ndarray, CrossingKind]] = []
        for i, first in enumerate(fragments):
            for second in fragments[i + 1:]:
                crossing = classify_crossing(first, second, self.params)
                if crossing is not None and not (circle is not None and self._points_on_circle(
                        crossing[0][None], circle.centre_robot_mm)):
                    found.append(crossing)  # on the rim: a piece of the circle, not a corner
        if circle is not None and middle is not None:
            k = camera.intrinsics
            for sign in (-1.0, 1.0):
                point = circle.centre_robot_mm + sign * self.radius_mm * middle.direction
                pixel, in_front = camera.project_field_to_pixel(np.array([*point, 0.0]))
                if in_front and k.in_image(pixel):
                    found.append((point, "X"))
        if not found:
            return []
        positions = np.array([p for p, _ in found])
        covariances = ground_covariance_robot_mm2(camera, positions, self.params.pixel_sigma_px)
        return [Crossing(p, tuple(float(c) for c in cov), kind)
                for (p, kind), cov in zip(found, covariances)]

    # ----------------------------------------------------------------- penalty mark
    def _penalty_mark(self, points: LinePoints, circle_parts: list[np.ndarray],
                      fragments: list[LineFragment],
                      circle: CenterCircle | None, camera: CameraModel, grid: ScanGrid,
                      classes: np.ndarray,
                      ) -> tuple[np.ndarray | None, tuple[float, float, float] | None]:
        params = self.params
        if not len(points):
            return None, None
        taken = np.zeros(len(points), bool)
        rim = (circle.points,) if circle is not None else ()
        for part in (*(f.points for f in fragments), *circle_parts, *rim):
            taken[part] = True  # short chains (the mark's own) stay free
        faint = points.faint if points.faint is not None else np.zeros(len(points), bool)
        free = np.flatnonzero(~taken & ~faint)  # a faint blob is noise more often than a mark
        ground = points.ground_robot_mm
        if len(free) < params.mark_min_points:
            return None, None
        candidates = ground[free]
        near = np.hypot(*(candidates[:, None] - candidates[None]).transpose(2, 0, 1)) \
            <= params.mark_max_extent_mm
        counts = near.sum(axis=1)
        tried = np.zeros(len(free), bool)
        attempts = 0
        for seed in np.argsort(-counts, kind="stable"):
            if counts[seed] < params.mark_min_points or attempts >= params.mark_max_candidates:
                break
            if tried[seed]:
                continue  # in a cluster tried already
            tried |= near[seed]
            attempts += 1
            centre = self._mark_candidate(points, free[near[seed]], taken, fragments, circle)
            if centre is not None and self._field_around(centre, camera, grid, classes):
                covariance = ground_covariance_robot_mm2(camera, centre[None],
                                                         params.pixel_sigma_px)[0]
                return centre, tuple(float(c) for c in covariance)
        return None, None

    def _field_around(self, centre: np.ndarray, camera: CameraModel, grid: ScanGrid,
                      classes: np.ndarray) -> bool:
        """Verification on the grid: the ring around a mark candidate lies in the image
        and its samples are field all around (a line piece or a robot's foot continues
        into the ring)."""
        params = self.params
        angles = np.linspace(0.0, 2.0 * math.pi, 8, endpoint=False)
        outline = centre + params.mark_ring_mm[1] * np.column_stack([np.cos(angles), np.sin(angles)])
        pixels, in_front = camera.project_field_to_pixel(
            np.column_stack([outline, np.zeros(len(outline))]))
        if not (in_front.all() and camera.intrinsics.in_image(pixels).all()):
            return False
        offset = grid.ground_robot_mm - centre
        distance = np.hypot(offset[:, 0], offset[:, 1])
        ring = (distance >= params.mark_ring_mm[0]) & (distance <= params.mark_ring_mm[1])
        if ring.sum() < params.mark_ring_min_samples:
            return False
        # Quadrants about the direction from the robot: near, far, left and right side.
        radial = centre / max(float(np.hypot(*centre)), 1e-9)
        along = offset[ring] @ radial
        across = offset[ring] @ np.array([-radial[1], radial[0]])
        quadrant = np.where(np.abs(along) >= np.abs(across), np.sign(along) + 1, np.sign(across) + 2)
        if len(np.unique(quadrant)) < 3:
            return False
        return bool(np.mean(classes[ring] == FIELD_CLASS) >= params.mark_ring_min_field)

    def _mark_candidate(self, points: LinePoints, cluster: np.ndarray, taken: np.ndarray,
                        fragments: list[LineFragment], circle: CenterCircle | None,
                        ) -> np.ndarray | None:
        """The cluster's centre when it is small, near enough and clear of every line."""
        params = self.params
        ground = points.ground_robot_mm
        centre = ground[cluster].mean(axis=0)
        if points.run_mm is not None and np.any(
                points.run_mm[cluster] > params.mark_max_run_mm + 1.5 * points.step_mm[cluster]):
            return None  # a run longer than the flat mark allows: a robot's foot stands up
        if np.hypot(*centre) > params.mark_max_distance_mm or np.any(
                np.hypot(*(ground[cluster] - centre).T) > params.mark_max_extent_mm / 2.0):
            return None
        clearance = params.mark_min_clearance_mm
        for fragment in fragments:
            along = np.clip(_position_on(fragment, centre), 0.0, fragment.length_mm)
            if np.hypot(*(fragment.start_robot_mm + along * fragment.direction - centre)) < clearance:
                return None
        if circle is not None and abs(np.hypot(*(centre - circle.centre_robot_mm)) - self.radius_mm) \
                < clearance:
            return None
        others = ground[taken]
        if len(others) and np.hypot(*(others - centre).T).min() < clearance:
            return None
        return centre
