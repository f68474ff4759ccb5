"""Percept oracle: noisy, relative percepts rendered from the world's scene snapshot.

It stands in for the cameras and the vision pipeline. From the true own pose, the true
head yaw, the ball and the other robots (the snapshot) and the field geometry every robot
knows a priori, it produces what a vision system would report, in the ROBOT frame:
ball, goal posts, line crossings and robots. Per percept type: a minimum and maximum
range, a detection probability falling linearly with distance, Gaussian noise in
distance (growing with distance) and bearing, false positives (Poisson, per frame), all
inside a horizontal field of view about the head yaw. The ball can be occluded by robots.

Only this layer sees ground truth: its outputs are the noisy relative percepts, each with
the covariance of its noise model, nothing else. Deterministic given the generator.
"""

from __future__ import annotations

import math

import numpy as np
from msgspec import Struct, field

from match_runtime.field import FIELD, FieldDimensions
from match_runtime.messages import SceneSnapshot
from robot_agent.representations import (
    BallPercept,
    BallPercepts,
    Cov2,
    GoalPostPercept,
    GoalPostPercepts,
    LineCrossingPercept,
    LineCrossingPercepts,
    RobotPercept,
    RobotPercepts,
)

_KINDS = ("L", "T", "X")


class PerceptModel(Struct, frozen=True, forbid_unknown_fields=True):
    """Detection and noise model of one percept type."""

    min_range_mm: float
    max_range_mm: float
    detection_probability_near: float  # at min_range_mm
    detection_probability_far: float  # at max_range_mm, linear in between
    distance_sigma_mm: float  # distance noise: sigma = distance_sigma_mm + fraction * d
    distance_sigma_fraction: float
    bearing_sigma_rad: float
    false_positives_per_frame: float  # Poisson rate

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_range_mm < self.max_range_mm:
            raise ValueError("need 0 <= min_range_mm < max_range_mm")
        for name in ("detection_probability_near", "detection_probability_far"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be within 0..1")
        for name in ("distance_sigma_mm", "distance_sigma_fraction", "bearing_sigma_rad",
                     "false_positives_per_frame"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0")


def _ball_model() -> PerceptModel:
    return PerceptModel(min_range_mm=0.0, max_range_mm=5000.0, detection_probability_near=0.95,
                        detection_probability_far=0.5, distance_sigma_mm=10.0,
                        distance_sigma_fraction=0.05, bearing_sigma_rad=0.02,
                        false_positives_per_frame=0.01)


def _goal_post_model() -> PerceptModel:
    return PerceptModel(min_range_mm=300.0, max_range_mm=6000.0, detection_probability_near=0.9,
                        detection_probability_far=0.4, distance_sigma_mm=20.0,
                        distance_sigma_fraction=0.06, bearing_sigma_rad=0.02,
                        false_positives_per_frame=0.01)


def _line_crossing_model() -> PerceptModel:
    return PerceptModel(min_range_mm=200.0, max_range_mm=3500.0, detection_probability_near=0.8,
                        detection_probability_far=0.2, distance_sigma_mm=20.0,
                        distance_sigma_fraction=0.05, bearing_sigma_rad=0.02,
                        false_positives_per_frame=0.02)


def _robot_model() -> PerceptModel:
    return PerceptModel(min_range_mm=100.0, max_range_mm=4000.0, detection_probability_near=0.9,
                        detection_probability_far=0.4, distance_sigma_mm=30.0,
                        distance_sigma_fraction=0.08, bearing_sigma_rad=0.03,
                        false_positives_per_frame=0.01)


class PerceptOracleParameters(Struct, frozen=True, forbid_unknown_fields=True):
    # Both Nao cameras together: about 60 deg wide around the head yaw.
    horizontal_fov_rad: float = math.radians(60.0)
    ball: PerceptModel = field(default_factory=_ball_model)
    goal_post: PerceptModel = field(default_factory=_goal_post_model)
    line_crossing: PerceptModel = field(default_factory=_line_crossing_model)
    robot: PerceptModel = field(default_factory=_robot_model)
    ball_occlusion: bool = True  # robots nearer than the ball hide it
    occluder_radius_mm: float = 120.0  # half width of a robot as an occluder

    def __post_init__(self) -> None:
        if not 0.0 < self.horizontal_fov_rad <= 2.0 * math.pi:
            raise ValueError("horizontal_fov_rad must be within (0, 2 pi]")
        if self.occluder_radius_mm < 0.0:
            raise ValueError("occluder_radius_mm must be >= 0")


Percepts = tuple[BallPercepts, GoalPostPercepts, LineCrossingPercepts, RobotPercepts]


class PerceptOracle:
    def __init__(self, params: PerceptOracleParameters, rng: np.random.Generator,
                 field_dimensions: FieldDimensions = FIELD) -> None:
        self.params = params
        self.rng = rng
        posts = [post for side in (1, -1) for post in field_dimensions.goal_post_centres(side)]
        self._posts = np.array(posts, dtype=float)  # (left, right) of +x goal, then of -x goal
        crossings = field_dimensions.line_crossings()
        self._crossings = np.array([(x, y) for x, y, _ in crossings], dtype=float)
        self._crossing_kinds = [kind for _, _, kind in crossings]

    # ----------------------------------------------------------------------- public
    def perceive(self, snapshot: SceneSnapshot) -> Percepts:
        pose = snapshot.own_pose_field
        c, s = math.cos(pose.theta_rad), math.sin(pose.theta_rad)
        rotation = np.array([[c, s], [-s, c]])  # field -> robot
        origin = np.array([pose.x_mm, pose.y_mm])
        head = snapshot.head_yaw_rad

        robots_field = np.array([(r.pose_field.x_mm, r.pose_field.y_mm) for r in snapshot.robots],
                                dtype=float).reshape(-1, 2)
        robots_rel = (robots_field - origin) @ rotation.T
        ball_rel = (np.array([[snapshot.ball_field_mm.x, snapshot.ball_field_mm.y]]) - origin) @ rotation.T

        balls = self._balls(ball_rel, robots_rel, head)
        posts = self._goal_posts((self._posts - origin) @ rotation.T, head)
        crossings = self._line_crossings((self._crossings - origin) @ rotation.T, head)
        robots = self._robots(robots_rel, snapshot, head)
        return (BallPercepts(balls=balls), GoalPostPercepts(posts=posts),
                LineCrossingPercepts(crossings=crossings), RobotPercepts(robots=robots))

    # ----------------------------------------------------------------------- per type
    def _balls(self, ball_rel: np.ndarray, robots_rel: np.ndarray, head: float) -> tuple:
        model = self.params.ball
        visible = self._visible(ball_rel, model, head)
        if visible[0] and self.params.ball_occlusion and len(robots_rel):
            visible[0] = not self._occluded(ball_rel[0], robots_rel)
        out = [BallPercept(position_robot_mm=p, covariance_robot_mm2=cov)
               for p, cov in self._measure(ball_rel[visible], model)]
        out += [BallPercept(position_robot_mm=p, covariance_robot_mm2=cov)
                for p, cov in self._false_positives(model, head)]
        return tuple(out)

    def _goal_posts(self, posts_rel: np.ndarray, head: float) -> tuple:
        model = self.params.goal_post
        visible = self._visible(posts_rel, model, head)
        indices = np.flatnonzero(visible)
        measured = self._measure(posts_rel[visible], model)
        out = []
        for index, (position, cov) in zip(indices, measured):
            partner = index ^ 1  # the other post of the same goal
            if visible[partner]:
                bearing = math.atan2(posts_rel[index, 1], posts_rel[index, 0])
                other = math.atan2(posts_rel[partner, 1], posts_rel[partner, 0])
                side = "left" if _angle_diff(bearing, other) > 0.0 else "right"
            else:
                side = "unknown"
            out.append(GoalPostPercept(position_robot_mm=position, covariance_robot_mm2=cov,
                                       side=side))
        out += [GoalPostPercept(position_robot_mm=p, covariance_robot_mm2=cov)
                for p, cov in self._false_positives(model, head)]
        return tuple(out)

    def _line_crossings(self, crossings_rel: np.ndarray, head: float) -> tuple:
        model = self.params.line_crossing
        visible = self._visible(crossings_rel, model, head)
        indices = np.flatnonzero(visible)
        out = [LineCrossingPercept(position_robot_mm=p, covariance_robot_mm2=cov,
                                   kind=self._crossing_kinds[i])
               for i, (p, cov) in zip(indices, self._measure(crossings_rel[visible], model))]
        false = self._false_positives(model, head)
        if false:
            kinds = self.rng.integers(0, len(_KINDS), size=len(false))
            out += [LineCrossingPercept(position_robot_mm=p, covariance_robot_mm2=cov,
                                        kind=_KINDS[k]) for (p, cov), k in zip(false, kinds)]
        return tuple(out)

    def _robots(self, robots_rel: np.ndarray, snapshot: SceneSnapshot, head: float) -> tuple:
        model = self.params.robot
        visible = self._visible(robots_rel, model, head)
        indices = np.flatnonzero(visible)
        out = [RobotPercept(position_robot_mm=p, covariance_robot_mm2=cov,
                            team=snapshot.robots[i].team, fallen=snapshot.robots[i].fallen)
               for i, (p, cov) in zip(indices, self._measure(robots_rel[visible], model))]
        false = self._false_positives(model, head)
        if false:
            teams = self.rng.integers(1, 3, size=len(false))
            out += [RobotPercept(position_robot_mm=p, covariance_robot_mm2=cov, team=int(t))
                    for (p, cov), t in zip(false, teams)]
        return tuple(out)

    # ----------------------------------------------------------------------- model
    def _visible(self, rel: np.ndarray, model: PerceptModel, head: float) -> np.ndarray:
        """In view, in range, and detected (one uniform draw per candidate)."""
        if not len(rel):
            return np.zeros(0, dtype=bool)
        distance = np.hypot(rel[:, 0], rel[:, 1])
        bearing = np.arctan2(rel[:, 1], rel[:, 0])
        off_axis = np.abs((bearing - head + math.pi) % (2.0 * math.pi) - math.pi)
        in_view = ((off_axis <= self.params.horizontal_fov_rad / 2.0)
                   & (distance >= model.min_range_mm) & (distance <= model.max_range_mm))
        draws = self.rng.random(len(rel))
        return in_view & (draws < self._detection_probability(distance, model))

    @staticmethod
    def _detection_probability(distance: np.ndarray, model: PerceptModel) -> np.ndarray:
        span = model.max_range_mm - model.min_range_mm
        fraction = np.clip((distance - model.min_range_mm) / span, 0.0, 1.0)
        return model.detection_probability_near + fraction * (
            model.detection_probability_far - model.detection_probability_near)

    def _occluded(self, ball: np.ndarray, robots_rel: np.ndarray) -> bool:
        ball_distance = math.hypot(ball[0], ball[1])
        ball_bearing = math.atan2(ball[1], ball[0])
        radius = self.params.occluder_radius_mm
        for x, y in robots_rel:
            distance = math.hypot(x, y)
            if distance >= ball_distance or distance <= radius:
                continue
            if abs(_angle_diff(math.atan2(y, x), ball_bearing)) < math.asin(radius / distance):
                return True
        return False

    def _measure(self, rel: np.ndarray, model: PerceptModel) -> list[tuple[tuple[float, float], Cov2]]:
        """Noisy positions (polar noise) and the covariance of that noise."""
        if not len(rel):
            return []
        distance = np.hypot(rel[:, 0], rel[:, 1])
        bearing = np.arctan2(rel[:, 1], rel[:, 0])
        sigma_d = model.distance_sigma_mm + model.distance_sigma_fraction * distance
        noise = self.rng.standard_normal((len(rel), 2))
        noisy_d = np.maximum(distance + noise[:, 0] * sigma_d, 0.0)
        noisy_b = bearing + noise[:, 1] * model.bearing_sigma_rad
        return [((float(d * math.cos(b)), float(d * math.sin(b))),
                 _polar_covariance(float(d), float(b), float(sd), model.bearing_sigma_rad))
                for d, b, sd in zip(noisy_d, noisy_b, sigma_d)]

    def _false_positives(self, model: PerceptModel, head: float) -> list[tuple[tuple[float, float], Cov2]]:
        if model.false_positives_per_frame <= 0.0:
            return []
        count = int(self.rng.poisson(model.false_positives_per_frame))
        if not count:
            return []
        half = self.params.horizontal_fov_rad / 2.0
        bearings = head + self.rng.uniform(-half, half, size=count)
        distances = self.rng.uniform(max(model.min_range_mm, 1.0), model.max_range_mm, size=count)
        out = []
        for d, b in zip(distances, bearings):
            sigma_d = model.distance_sigma_mm + model.distance_sigma_fraction * d
            out.append(((float(d * math.cos(b)), float(d * math.sin(b))),
                        _polar_covariance(float(d), float(b), float(sigma_d), model.bearing_sigma_rad)))
        return out


def _angle_diff(a: float, b: float) -> float:
    return (a - b + math.pi) % (2.0 * math.pi) - math.pi


def _polar_covariance(distance: float, bearing: float, sigma_d: float, sigma_b: float) -> Cov2:
    """Cartesian covariance of a point with independent distance and bearing noise."""
    c, s = math.cos(bearing), math.sin(bearing)
    radial = sigma_d * sigma_d
    tangential = (max(distance, 1.0) * sigma_b) ** 2
    return (c * c * radial + s * s * tangential, c * s * (radial - tangential),
            s * s * radial + c * c * tangential)
