"""Robot percepts: white legs standing on the field with a jersey above them.

Why from the feet: a robot's position is where it touches the carpet, and on a radial scan
line that is where the field ends and a long non-field run begins (the robot rises far
above the ground in the image, unlike lines or the ball). Candidate feet close to each
other on the ground are one robot. Each robot is verified on the world vertical above the
middle of its feet (a few pixels projected from the camera model): white legs low down
and the jersey at torso height make a standing robot; a jersey close to the ground with
nothing above it a fallen one. The jersey's colour, compared with the two teams' field
player and goalkeeper colours by chromaticity (brightness-free, so darker light does not
matter) or as black, tells the team.
"""

from __future__ import annotations

import numpy as np
from msgspec import Struct

from robot_agent.hardware.camera.camera_model import CameraModel
from robot_agent.hardware.camera.scene import DEFAULT_TEAM_COLOURS, JERSEY_BGR
from robot_agent.representations import RobotPercept, RobotPercepts
from robot_agent.vision.color_classifier import BLACK, FIELD, WHITE, ColorRuleParameters
from robot_agent.vision.object_scans import (
    PixelClassifier,
    ground_covariance,
    mean_focal_px,
    nonfield_runs,
    read_pixels,
)
from robot_agent.vision.scan_grid import ScanGrid

BGR = tuple[int, int, int]
_DEFAULT_JERSEYS = tuple((team, tuple(JERSEY_BGR[c] for c in colours))
                         for team, colours in sorted(DEFAULT_TEAM_COLOURS.items()))


class RobotDetectorParameters(Struct, frozen=True, forbid_unknown_fields=True):
    robot_height_mm: float = 575.0  # head top of a standing Nao
    min_run_fraction: float = 0.2  # non-field run over the robot's expected image height
    cluster_mm: float = 300.0  # feet closer than this on the ground are one robot
    centre_offset_mm: float = 70.0  # the robot's ground point lies behind its nearest foot
    leg_heights_mm: tuple[float, float] = (60.0, 200.0)
    torso_heights_mm: tuple[float, float] = (250.0, 420.0)
    lying_height_mm: float = 130.0  # a fallen robot's body is below this
    min_leg_white: float = 0.5  # white fraction of the leg samples of a standing robot
    min_jersey_samples: int = 2
    jersey_saturation: float = 0.5  # of the field's: jerseys are about as saturated
    max_distance_mm: float = 9000.0
    team_jerseys_bgr: tuple[tuple[int, tuple[BGR, ...]], ...] = _DEFAULT_JERSEYS
    foot_sigma_px: tuple[float, float] = (2.0, 1.5)
    covariance_floor_mm: float = 60.0
    colour_rule: ColorRuleParameters = ColorRuleParameters()

    def __post_init__(self) -> None:
        if not 100.0 <= self.robot_height_mm <= 2000.0:
            raise ValueError("robot_height_mm must be within 100..2000")
        if not 0.0 < self.min_run_fraction <= 1.0:
            raise ValueError("min_run_fraction must be within (0, 1]")
        if not 10.0 <= self.cluster_mm <= 2000.0 or not 0.0 <= self.centre_offset_mm <= 500.0:
            raise ValueError("cluster_mm must be within 10..2000, centre_offset_mm 0..500")
        for name in ("leg_heights_mm", "torso_heights_mm"):
            low, high = getattr(self, name)
            if not 0.0 <= low < high <= self.robot_height_mm:
                raise ValueError(f"{name} must be increasing within 0..robot_height_mm")
        if not 10.0 <= self.lying_height_mm <= self.torso_heights_mm[0]:
            raise ValueError("lying_height_mm must be within 10..torso_heights_mm[0]")
        if not 0.0 <= self.min_leg_white <= 1.0 or not 1 <= self.min_jersey_samples <= 16:
            raise ValueError("min_leg_white must be within 0..1, min_jersey_samples 1..16")
        if not 0.0 < self.jersey_saturation <= 5.0:
            raise ValueError("jersey_saturation must be within (0, 5]")
        if not 500.0 <= self.max_distance_mm <= 100000.0:
            raise ValueError("max_distance_mm must be within 500..100000")
        if not self.team_jerseys_bgr or any(not colours for _, colours in self.team_jerseys_bgr):
            raise ValueError("team_jerseys_bgr needs at least one colour per team")
        if any(not 0.05 <= s <= 50.0 for s in self.foot_sigma_px):
            raise ValueError("foot_sigma_px must be within 0.05..50")
        if not 0.0 <= self.covariance_floor_mm <= 1000.0:
            raise ValueError("covariance_floor_mm must be within 0..1000")


_HEIGHT_SAMPLES = 20  # pixels read up the vertical above a robot's feet


class RobotDetector:
    """Finds other robots in one image; stateless apart from its parameters."""

    def __init__(self, params: RobotDetectorParameters | None = None) -> None:
        self.params = params or RobotDetectorParameters()
        p = self.params
        self._heights_mm = np.linspace(20.0, p.robot_height_mm - 20.0, _HEIGHT_SAMPLES)
        teams, references = [], []
        for team, colours in p.team_jerseys_bgr:
            for colour in colours:
                teams.append(team)
                references.append(colour)
        self._teams = np.array(teams)
        references = np.array(references, np.float32)
        self._reference_dark = references.max(axis=1) - references.min(axis=1) < 40.0
        self._reference_chroma = references / np.maximum(references.sum(axis=1, keepdims=True), 1.0)

    def detect(self, image_bgr: np.ndarray, camera: CameraModel, grid: ScanGrid,
               classes: np.ndarray) -> RobotPercepts:
        """Robot percepts (robot frame when ``camera`` is) of one image."""
        pixels = PixelClassifier.for_image(image_bgr, grid, classes, self.params.colour_rule)
        if pixels is None:
            return RobotPercepts()
        feet = self.feet(camera, grid, classes)
        if len(feet) == 0:
            return RobotPercepts()
        percepts = []
        for foot in feet:
            percept = self._verify(image_bgr, pixels, camera, foot)
            if percept is not None:
                percepts.append(percept)
        return RobotPercepts(robots=tuple(percepts))

    # ----------------------------------------------------------------- candidates
    def feet(self, camera: CameraModel, grid: ScanGrid, classes: np.ndarray) -> np.ndarray:
        """Ground points (R, 2) where tall non-field runs rise from the field, one per
        robot-sized cluster (its nearest point)."""
        p = self.params
        runs = nonfield_runs(grid, classes)
        first, last, line = runs.first[runs.field_before], runs.last[runs.field_before], \
            runs.line[runs.field_before]
        ground = 0.5 * (grid.ground_robot_mm[first] + grid.ground_robot_mm[first - 1])
        camera_xy = camera.position_field_mm[:2]
        distance = np.hypot(*(ground - camera_xy).T)
        tall = mean_focal_px(camera) * p.robot_height_mm / np.maximum(distance, 1.0)
        length = np.hypot(grid.u_px[last] - grid.u_px[first], grid.v_px[last] - grid.v_px[first])
        at_border = last == grid.line_start[line + 1] - 1
        keep = (np.isfinite(distance) & (distance <= p.max_distance_mm)
                & ((length >= p.min_run_fraction * tall) | at_border))
        ground, distance = ground[keep], distance[keep]
        order = np.argsort(distance, kind="stable")
        chosen: list[int] = []
        for index in order.tolist():  # nearest first: the foot nearest the camera
            if all(np.hypot(*(ground[index] - ground[j])) > p.cluster_mm for j in chosen):
                chosen.append(index)
        return ground[chosen]

    # ----------------------------------------------------------------- verification
    def _verify(self, image_bgr: np.ndarray, pixels: PixelClassifier, camera: CameraModel,
                foot_mm: np.ndarray) -> RobotPercept | None:
        p = self.params
        away = foot_mm - camera.position_field_mm[:2]
        away /= max(float(np.hypot(*away)), 1e-9)
        centre = foot_mm + p.centre_offset_mm * away
        points = np.column_stack([np.repeat(centre[None], _HEIGHT_SAMPLES, 0), self._heights_mm])
        image_points, in_front = camera.project_field_to_pixel(points)
        colours, inside = read_pixels(image_bgr, image_points)
        inside &= in_front
        classes = pixels.classify(colours)
        jersey = inside & (classes != FIELD) & (
            (classes == BLACK) | (pixels.saturation_ratio(colours) >= p.jersey_saturation))
        white = inside & (classes == WHITE)
        body = inside & (classes != FIELD)
        z = self._heights_mm
        legs = (z >= p.leg_heights_mm[0]) & (z <= p.leg_heights_mm[1]) & inside
        torso = (z >= p.torso_heights_mm[0]) & (z <= p.torso_heights_mm[1])
        low = z <= p.lying_height_mm
        high = z > p.torso_heights_mm[0]
        standing = (legs.sum() >= 2 and white[legs].mean() >= p.min_leg_white
                    and jersey[torso].sum() >= p.min_jersey_samples)
        fallen = (not standing and jersey[low].sum() >= p.min_jersey_samples
                  and body[low & inside].mean() >= 0.7
                  and (not (high & inside).any() or body[high & inside].mean() <= 0.3))
        if not (standing or fallen):
            return None
        chosen = jersey & (torso if standing else low)
        team = self._team(colours[chosen], classes[chosen])
        foot_pixel, _ = camera.project_field_to_pixel(np.array([*foot_mm, 0.0]))
        covariance = ground_covariance(camera, foot_pixel[None], 0.0, p.foot_sigma_px,
                                       p.covariance_floor_mm)[0]
        return RobotPercept(position_robot_mm=(float(centre[0]), float(centre[1])),
                            covariance_robot_mm2=covariance, team=team, fallen=fallen)

    def _team(self, colours_bgr: np.ndarray, classes: np.ndarray) -> int:
        """The team whose jersey colour is nearest: black ones among the dark references,
        else by chromaticity among the coloured ones."""
        dark = (classes == BLACK).mean() > 0.5
        candidates = np.flatnonzero(self._reference_dark == dark)
        if len(candidates) == 0:
            candidates = np.arange(len(self._teams))
        mean = colours_bgr.astype(np.float32).mean(axis=0)
        chroma = mean / max(float(mean.sum()), 1.0)
        distance = np.linalg.norm(self._reference_chroma[candidates] - chroma, axis=1)
        return int(self._teams[candidates[int(np.argmin(distance))]])
