"""Goal post percepts: white vertical bars standing on the field, found by their foot.

Why the foot: a post's position on the ground is where its bottom meets the carpet; that
pixel back-projects onto the ground exactly (no assumption about its height or width),
so the error stays a small fraction of the distance. Candidates are white runs on the
horizontal scan lines above the horizon (posts are taller than the camera, so every post
in view crosses them) and white runs on radial lines that start on the field. Each
candidate is followed down the image of the world vertical through it (towards the
nadir's vanishing point, not just down the column) until the field starts: the foot.
Then, at the foot's distance, the bar must be as wide as a post (scans across it just
above the foot) and white from the foot up to the post's height (robots' legs end at
their jersey). Left or right: the crossbar leaves the top of a left post to the right
in the image; two posts of one goal tell it by their order.
"""

from __future__ import annotations

import math

import numpy as np
from msgspec import Struct

from match_runtime.field import FIELD as FIELD_DIMENSIONS
from robot_agent.hardware.camera.camera_model import CameraModel
from robot_agent.representations import GoalPostPercept, GoalPostPercepts, GoalPostSide
from robot_agent.vision.color_classifier import BLACK, FIELD, WHITE, ColorRuleParameters
from robot_agent.vision.object_scans import (
    ImageScan,
    Runs,
    PixelClassifier,
    down_directions_px,
    ground_covariance,
    image_scan,
    mean_focal_px,
    plane_points_mm,
    project_px,
    read_pixels,
)
from robot_agent.vision.scan_grid import HORIZONTAL, ScanGrid


class GoalPostDetectorParameters(Struct, frozen=True, forbid_unknown_fields=True):
    post_diameter_mm: float = FIELD_DIMENSIONS.goal_post_diameter_mm
    post_height_mm: float = FIELD_DIMENSIONS.goal_height_mm
    goal_width_mm: float = FIELD_DIMENSIONS.goal_inner_width_mm + FIELD_DIMENSIONS.goal_post_diameter_mm
    min_run_px: int = 2  # white runs on horizontal lines at least this long
    max_candidates: int = 16
    merge_px: float = 4.0  # candidates closer than this (along u) are one
    min_white_to_foot: float = 0.8  # white fraction from the candidate down to the foot
    width_ratio_range: tuple[float, float] = (0.55, 1.8)  # measured over expected width
    min_width_px: float = 1.5  # posts thinner in the image are not reported
    max_width_change: float = 0.25  # between the two width probes, of the mean (plus 1.5 px)
    jersey_saturation: float = 0.5  # of the field's: a colour this saturated beside is a jersey
    min_white_up: float = 0.85  # white fraction of the post's vertical above the foot
    max_distance_mm: float = 12000.0
    pair_tolerance_mm: float = 500.0  # two posts this close to a goal's width are a goal
    foot_sigma_px: tuple[float, float] = (1.0, 1.5)  # across, along the post
    covariance_floor_mm: float = 30.0
    # Posts are whiter than the nets behind them (which noise may push over the usual
    # white threshold and join to the post).
    colour_rule: ColorRuleParameters = ColorRuleParameters(white_min_brightness_ratio=2.3)

    def __post_init__(self) -> None:
        for name in ("post_diameter_mm", "post_height_mm", "goal_width_mm"):
            if not 10.0 <= getattr(self, name) <= 10000.0:
                raise ValueError(f"{name} must be within 10..10000")
        if not 1 <= self.min_run_px <= 100 or not 1 <= self.max_candidates <= 100:
            raise ValueError("min_run_px must be within 1..100 and max_candidates within 1..100")
        if not 0.5 <= self.merge_px <= 100.0:
            raise ValueError("merge_px must be within 0.5..100")
        low, high = self.width_ratio_range
        if not 0.0 < low < 1.0 < high <= 10.0:
            raise ValueError("width_ratio_range must satisfy 0 < low < 1 < high <= 10")
        for name in ("min_white_to_foot", "min_white_up"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be within 0..1")
        if not 0.0 < self.jersey_saturation <= 5.0:
            raise ValueError("jersey_saturation must be within (0, 5]")
        if not 0.0 <= self.max_width_change <= 5.0:
            raise ValueError("max_width_change must be within 0..5")
        if not 0.5 <= self.min_width_px <= 100.0:
            raise ValueError("min_width_px must be within 0.5..100")
        if not 500.0 <= self.max_distance_mm <= 100000.0:
            raise ValueError("max_distance_mm must be within 500..100000")
        if not 0.0 < self.pair_tolerance_mm <= 5000.0:
            raise ValueError("pair_tolerance_mm must be within (0, 5000]")
        if any(not 0.05 <= s <= 50.0 for s in self.foot_sigma_px):
            raise ValueError("foot_sigma_px must be within 0.05..50")
        if not 0.0 <= self.covariance_floor_mm <= 1000.0:
            raise ValueError("covariance_floor_mm must be within 0..1000")


_WIDTH_PROBE_SAMPLES = 31  # pixels read across the bar per width probe
_VERTICAL_SAMPLES = 24  # pixels read along the post above the foot
_BOTTOM_PROBES = 8  # width probes looking for the bar's bottom above the scanned foot
_BOTTOM_FRACTIONS = np.linspace(0.0, 1.0, _BOTTOM_PROBES)
_VERTICAL_FRACTIONS = np.linspace(0.0, 1.0, _VERTICAL_SAMPLES)
_WIDTH_OFFSETS = np.linspace(-1.0, 1.0, _WIDTH_PROBE_SAMPLES)  # of the probe's half length


class GoalPostDetector:
    """Finds goal posts in one image; stateless apart from its parameters."""

    def __init__(self, params: GoalPostDetectorParameters | None = None) -> None:
        self.params = params or GoalPostDetectorParameters()

    def detect(self, image_bgr: np.ndarray, camera: CameraModel, grid: ScanGrid,
               classes: np.ndarray, scan: ImageScan | None = None) -> GoalPostPercepts:
        """Goal post percepts (robot frame when ``camera`` is) of one image."""
        scan = scan or image_scan(image_bgr, grid, classes, self.params.colour_rule)
        if scan.pixels is None:
            return GoalPostPercepts()
        pixels = PixelClassifier(scan.pixels.field_bgr, self.params.colour_rule)
        candidates = self.candidates(camera, grid, classes, scan.runs)
        if len(candidates) == 0:
            return GoalPostPercepts()
        feet, seen_px, ok = self._feet(image_bgr, pixels, camera, candidates)
        feet, seen_px = feet[ok], seen_px[ok]
        if len(feet) == 0:
            return GoalPostPercepts()
        feet, widths, ok = self._check_bars(image_bgr, pixels, camera, feet, seen_px)
        feet, widths = feet[ok], widths[ok]
        if len(feet) == 0:
            return GoalPostPercepts()
        order = np.argsort(feet[:, 0], kind="stable")
        kept: list[int] = []
        for index in order.tolist():  # one post per place (candidates of one post agree)
            if not kept or abs(feet[index, 0] - feet[kept[-1], 0]) > max(widths[kept[-1]], 2.0):
                kept.append(index)
        return self._percepts(image_bgr, pixels, camera, feet[kept], widths[kept])

    # ----------------------------------------------------------------- candidates
    def candidates(self, camera: CameraModel, grid: ScanGrid, classes: np.ndarray,
                   runs: Runs) -> np.ndarray:
        """Pixels (K, 2) on possible posts, one per column neighbourhood: the middle and
        both ends of white runs on horizontal lines first, then the second sample of white-starting
        runs on radial lines that rise from the field at least a third of a post's height
        (or out of the image)."""
        p = self.params
        white = classes == WHITE
        chosen_samples = []  # sample indices, in the order of preference
        for line in np.flatnonzero(grid.line_kind == HORIZONTAL).tolist():
            a, b = grid.line_start[line], grid.line_start[line + 1]
            w = np.concatenate([[False], white[a:b], [False]]).astype(np.int8)
            edges = np.flatnonzero(np.diff(w))
            starts, ends = edges[0::2] + a, edges[1::2] + a - 1
            long = ends - starts + 1 >= p.min_run_px
            starts, ends = starts[long], ends[long]
            inset = np.minimum(2, (ends - starts) // 2)
            # The middle, and both ends: a net may join both posts' runs into one.
            chosen_samples += [(starts + ends) // 2, starts + inset, ends - inset]
        rising = runs.field_before & white[runs.first] & (runs.last > runs.first)
        first, last = runs.first[rising], runs.last[rising]
        distance = np.hypot(*(grid.ground_robot_mm[first]
                              - camera.position_field_mm[:2]).T)
        tall = mean_focal_px(camera) * p.post_height_mm / np.maximum(distance, 1.0)
        length = np.hypot(grid.u_px[last] - grid.u_px[first], grid.v_px[last] - grid.v_px[first])
        at_border = last == grid.line_start[runs.line[rising] + 1] - 1  # cut by the image
        chosen_samples.append(first[(length >= tall / 3.0) | at_border] + 1)
        samples = np.concatenate(chosen_samples)
        points = np.column_stack([grid.u_px[samples], grid.v_px[samples]]).astype(float)
        chosen: list[int] = []
        kept_u: list[float] = []
        for index, u in enumerate(points[:, 0].tolist()):  # plain floats: a Python loop
            if all(abs(u - other) > p.merge_px for other in kept_u):
                chosen.append(index)
                kept_u.append(u)
                if len(chosen) == p.max_candidates:
                    break
        return points[chosen]

    # ----------------------------------------------------------------- foot
    def _feet(self, image_bgr: np.ndarray, pixels: PixelClassifier, camera: CameraModel,
              candidates: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Follow the vertical down from each candidate to the field: the foot pixels (K, 2),
        how far up the candidate was (px: bar seen in the image at least that high) and
        whether the way down was white and the foot is in the image."""
        p = self.params
        k = camera.intrinsics
        down = down_directions_px(camera, candidates)
        # As many steps as the longest way out of the image (the diagonal at most).
        with np.errstate(divide="ignore", invalid="ignore"):
            limits = np.where(down > 1e-9, (np.array([k.width_px, k.height_px]) - candidates)
                              / down, np.where(down < -1e-9, (candidates + 1.0) / -down, np.inf))
        longest = float(np.max(np.min(limits, axis=1), initial=1.0))
        steps = np.arange(int(min(longest, math.hypot(k.width_px, k.height_px))) + 2, dtype=float)
        points = candidates[:, None, :] + steps[None, :, None] * down[:, None, :]  # (K, T, 2)
        colours, inside = read_pixels(image_bgr, points)
        classes = pixels.classify(colours)
        is_field = (classes == FIELD) & inside
        found = is_field.any(axis=1)
        first = is_field.argmax(axis=1)
        leaves = (~inside).argmax(axis=1)
        found &= (first > 0) & ((inside.all(axis=1)) | (first < leaves))
        index = np.arange(len(steps))
        before = index[None, :] < first[:, None]
        white = ((classes == WHITE) & before).sum(axis=1) / np.maximum(first, 1)
        ok = found & (white >= p.min_white_to_foot)
        feet = candidates + ((first - 0.5) * (first > 0))[:, None] * down
        return feet, first - 0.5, ok

    # ----------------------------------------------------------------- bar
    def _check_bars(self, image_bgr: np.ndarray, pixels: PixelClassifier, camera: CameraModel,
                    feet: np.ndarray, seen_px: np.ndarray,
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The bar's bottom, its width, straightness and whiteness up to the post's height.

        The scan down may have run on along the goal line under the post, so the bottom
        is the lowest of a few width probes above the scanned foot where the white is as
        wide as a post (the line is much wider). Returns the feet (bottom middle of the
        bar), the measured widths (px) and whether each is a post."""
        p = self.params
        expected, height, down, valid = self._expected(camera, feet)
        across = np.column_stack([-down[:, 1], down[:, 0]])
        room = np.maximum(seen_px, 2.0)
        reach = np.maximum(np.minimum(0.12 * height, room), 1.0)
        search = 0.5 + (reach - 0.5)[:, None] * _BOTTOM_FRACTIONS  # (K, L)
        widths, shifts, clean, _ = self._widths(image_bgr, pixels, feet, down, across, search,
                                                expected)
        low, high = p.width_ratio_range
        fits = clean & (widths >= low * expected[:, None]) & (widths <= high * expected[:, None])
        # The bar's own width: the median of the fitting probes; the lowest probe that
        # agrees with it is the bottom (below it the line under the post widens the white).
        rows = np.arange(len(feet))
        ordered = np.sort(np.where(fits, widths, np.inf), axis=1)
        count = fits.sum(axis=1)
        reference = np.where(count > 0, ordered[rows, np.maximum(count - 1, 0) // 2], 0.0)
        fits &= np.abs(widths - reference[:, None]) <= p.max_width_change * reference[:, None] + 1.0
        bottom = fits.argmax(axis=1)
        # The bottom lies between the first probe that fits and the one below it (the
        # lowest two probes may straddle the blurred bottom edge: no correction then).
        below = search[rows, np.maximum(bottom - 1, 0)]
        lift = np.where(bottom > 1, 0.5 * (below + search[rows, bottom]), 0.0)
        feet = feet - lift[:, None] * down + shifts[rows, bottom][:, None] * across
        ok = valid & fits.any(axis=1)
        expected, height, down, valid = self._expected(camera, feet)
        upper_lift = np.minimum(np.maximum(0.25 * height, 4.0),
                                np.maximum(room - lift, 1.0))
        upper_widths, _, upper_clean, upper_jersey = self._widths(
            image_bgr, pixels, feet, down, across, upper_lift[:, None], expected)
        width = widths[rows, bottom]
        # Straight: as wide higher up where that can be measured (a white net behind the
        # post may join it there).
        ok &= (valid & ~upper_jersey & (width >= p.min_width_px)
               & (~upper_clean[:, 0]
                  | (np.abs(upper_widths[:, 0] - width) <= p.max_width_change * width + 1.5)))
        # Whiteness of the vertical from 2 px above the foot to 90 % of the post's height
        # (as far as the image shows it).
        lift = 2.0 + np.maximum(0.9 * height - 2.0, 0.0)[:, None] * _VERTICAL_FRACTIONS  # (K, V)
        upper = feet[:, None, :] - lift[..., None] * down[:, None, :]
        colours, inside = read_pixels(image_bgr, upper)
        white_up = ((pixels.classify(colours) == WHITE) & inside).sum(axis=1)
        ok &= white_up >= p.min_white_up * np.maximum(inside.sum(axis=1), 1)
        ok &= inside.sum(axis=1) >= 2
        return feet, width, ok

    def _expected(self, camera: CameraModel, feet: np.ndarray,
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """A post standing at each foot pixel: its image width and height (px), the image
        direction down along it, and whether the foot is on the ground within range."""
        p = self.params
        x, y, on_ground = plane_points_mm(camera, feet[:, 0], feet[:, 1], 0.0)
        ox, oy, oz = camera.camera_to_field[:3, 3].tolist()
        distance = np.sqrt((x - ox) ** 2 + (y - oy) ** 2 + oz * oz)
        valid = on_ground & (np.hypot(x, y) <= p.max_distance_mm)
        expected = mean_focal_px(camera) * p.post_diameter_mm / np.where(valid, distance, 1e9)
        # Off the ground the post stands at the origin (x, y are NaN exactly there).
        top_u, top_v, in_front = project_px(camera, np.where(on_ground, x, 0.0),
                                            np.where(on_ground, y, 0.0), p.post_height_mm)
        height = np.hypot(np.where(in_front, top_u, 0.0) - feet[:, 0],
                          np.where(in_front, top_v, 0.0) - feet[:, 1])
        return expected, height, down_directions_px(camera, feet), valid

    def _widths(self, image_bgr: np.ndarray, pixels: PixelClassifier, feet: np.ndarray,
                down: np.ndarray, across: np.ndarray, lifts: np.ndarray, expected: np.ndarray,
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Scans across the bar ``lifts`` (K, L) px above the feet: white run widths (K, L),
        shifts of the run's middle along ``across`` (K, L), whether the run was measured
        cleanly (white in the middle, not reaching the probe's ends) and whether a jersey
        colour lies beside the bar (K,): a robot's arm or leg, not a post."""
        half = 1.6 * expected + 3.0
        centres = feet[:, None, :] - lifts[..., None] * down[:, None, :]  # (K, L, 2)
        probes = (centres[:, :, None, :] + (half[:, None, None] * _WIDTH_OFFSETS)[..., None]
                  * across[:, None, None, :])  # (K, L, W, 2)
        colours, inside = read_pixels(image_bgr, probes)
        classes, _, saturation = pixels.classify_features(colours)
        white = (classes == WHITE) & inside
        middle = _WIDTH_PROBE_SAMPLES // 2
        left, right = _run_around(white, middle)
        spacing = (2.0 * half / (_WIDTH_PROBE_SAMPLES - 1))[:, None]
        clean = (left > 0) & (right < _WIDTH_PROBE_SAMPLES - 1) & white[..., middle]
        saturated = pixels.saturation_ratio(saturation) >= self.params.jersey_saturation
        jersey = inside & (classes != FIELD) & ((classes == BLACK) | saturated)
        return ((right - left + 1) * spacing, (0.5 * (left + right) - middle) * spacing, clean,
                jersey.any(axis=(1, 2)))

    # ----------------------------------------------------------------- output
    def _percepts(self, image_bgr: np.ndarray, pixels: PixelClassifier, camera: CameraModel,
                  feet: np.ndarray, widths: np.ndarray) -> GoalPostPercepts:
        p = self.params
        x, y, _ = plane_points_mm(camera, feet[:, 0], feet[:, 1], 0.0)
        ground = np.column_stack([x, y])
        away = ground - camera.position_field_mm[:2]
        away /= np.maximum(np.sqrt(away[:, 0] ** 2 + away[:, 1] ** 2), 1e-9)[:, None]
        centres = ground + 0.5 * p.post_diameter_mm * away  # the foot is the front
        sides = self._sides(image_bgr, pixels, camera, feet, widths, centres)
        covariances = ground_covariance(camera, feet, 0.0, p.foot_sigma_px, p.covariance_floor_mm)
        return GoalPostPercepts(posts=tuple(
            GoalPostPercept(position_robot_mm=(float(c[0]), float(c[1])),
                            covariance_robot_mm2=covariance, side=side)
            for c, covariance, side in zip(centres, covariances, sides)))

    def _sides(self, image_bgr: np.ndarray, pixels: PixelClassifier, camera: CameraModel,
               feet: np.ndarray, widths: np.ndarray, centres: np.ndarray) -> list[GoalPostSide]:
        """By the pair when two posts are a goal's width apart (left has the larger y),
        else by the crossbar at the top of the post."""
        p = self.params
        if len(centres) == 2 and abs(float(np.hypot(*(centres[0] - centres[1])))
                                     - p.goal_width_mm) <= p.pair_tolerance_mm:
            return ["left", "right"] if centres[0, 1] > centres[1, 1] else ["right", "left"]
        top, _ = camera.project_field_to_pixel(
            np.column_stack([centres, np.full(len(centres), p.post_height_mm - 0.5
                                              * p.post_diameter_mm)]))
        down = down_directions_px(camera, top)
        across = np.column_stack([down[:, 1], -down[:, 0]])  # to the right in the image
        reach = np.array([2.0, 3.0, 4.0])[None, :, None] * np.maximum(widths, 1.0)[:, None, None]
        sides: list[GoalPostSide] = []
        for sign_points in (top[:, None, :] + reach * across[:, None, :],
                            top[:, None, :] - reach * across[:, None, :]):
            colours, inside = read_pixels(image_bgr, sign_points)
            sides.append(((pixels.classify(colours) == WHITE) & inside).all(axis=1))
        bar_right, bar_left = sides
        return ["left" if r and not lft else "right" if lft and not r else "unknown"
                for r, lft in zip(bar_right.tolist(), bar_left.tolist())]


def _run_around(white: np.ndarray, middle: int) -> tuple[np.ndarray, np.ndarray]:
    """First and last index of the run of True containing ``middle`` along the last axis
    (both ``middle`` where it is False)."""
    width = white.shape[-1]
    # Padded with False at both ends, the nearest gap on each side is always found by an
    # argmax (much cheaper than a masked max / min over the samples).
    padded = np.zeros(white.shape[:-1] + (width + 2,), bool)
    padded[..., 1:-1] = white
    gap_left = middle - np.argmax(~padded[..., middle + 1::-1], axis=-1)
    gap_right = middle + np.argmax(~padded[..., middle + 1:], axis=-1)
    left = np.where(white[..., middle], gap_left + 1, middle)
    right = np.where(white[..., middle], gap_right - 1, middle)
    return left, right
