"""Percept oracle: noisy, relative percepts rendered from the world's scene snapshot.

It stands in for the cameras and the vision pipeline. From the true own pose, the true
head yaw, the ball and the other robots (the snapshot) and the field geometry every robot
knows a priori, it produces what the vision reports, in the ROBOT frame: ball, goal posts,
line crossings, robots, penalty mark (points), field line segments and the centre circle.
Per point type: a minimum and maximum range, a detection probability falling linearly
with distance, Gaussian noise in distance (growing with distance) and bearing, false
positives (Poisson, per frame), all inside a horizontal field of view about the head yaw.
A straight field line is seen as its part inside that view wedge and its range band, the
centre circle when enough of its rim is. The ball can be occluded by robots. A snapshot
with ``field_features_visible`` False gives the ball and robots only.

Only this layer sees ground truth: its outputs are the noisy relative percepts, each with
the covariance of its noise model, nothing else. Deterministic given the generator.
"""

from __future__ import annotations

import math

import numpy as np
from msgspec import Struct

from match_runtime.field import FIELD, FieldDimensions
from match_runtime.messages import SceneSnapshot
from robot_agent.geometry import wrap_angle
from robot_agent.representations import (
    BallPercept,
    BallPercepts,
    CenterCirclePercept,
    CenterCirclePercepts,
    Cov2,
    FieldLinePercepts,
    FieldLineSegment,
    GoalPostPercept,
    GoalPostPercepts,
    LineCrossingPercept,
    LineCrossingPercepts,
    PenaltyMarkPercept,
    PenaltyMarkPercepts,
    RobotPercept,
    RobotPercepts,
)

_KINDS = ("L", "T", "X")
_RIM_SAMPLES = 72  # points on the centre circle for its visible fraction (5 deg apart)


def _check_detection(model: PerceptModel | FieldLineModel) -> None:
    """The range band and the detection probabilities both models share."""
    if not 0.0 <= model.min_range_mm < model.max_range_mm:
        raise ValueError("need 0 <= min_range_mm < max_range_mm")
    for name in ("detection_probability_near", "detection_probability_far"):
        if not 0.0 <= getattr(model, name) <= 1.0:
            raise ValueError(f"{name} must be within 0..1")
    if model.false_positives_per_frame < 0.0:
        raise ValueError("false_positives_per_frame must be >= 0")


class PerceptModel(Struct, frozen=True, forbid_unknown_fields=True):
    """Detection and noise model of one point percept type."""

    min_range_mm: float
    max_range_mm: float
    detection_probability_near: float  # at min_range_mm
    detection_probability_far: float  # at max_range_mm, linear in between
    distance_sigma_mm: float  # distance noise: sigma = distance_sigma_mm + fraction * d
    distance_sigma_fraction: float
    bearing_sigma_rad: float
    false_positives_per_frame: float  # Poisson rate

    def __post_init__(self) -> None:
        _check_detection(self)
        for name in ("distance_sigma_mm", "distance_sigma_fraction", "bearing_sigma_rad"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0")


class FieldLineModel(Struct, frozen=True, forbid_unknown_fields=True):
    """Detection and noise model of the straight field lines (see PerceptOracleParameters)."""

    min_range_mm: float = 300.0  # the range band a seen piece is clipped to
    max_range_mm: float = 5000.0
    min_visible_length_mm: float = 300.0  # shorter visible pieces are not seen
    detection_probability_near: float = 0.85  # by the distance of the piece's nearest point
    detection_probability_far: float = 0.55
    perpendicular_sigma_mm: float = 10.0  # end noise across the line: mm + fraction * d
    perpendicular_sigma_fraction: float = 0.015
    along_sigma_mm: float = 40.0  # end noise along the line: mm + fraction * d
    along_sigma_fraction: float = 0.03
    false_positives_per_frame: float = 0.05  # Poisson rate of made-up pieces ...
    false_positive_max_length_mm: float = 1000.0  # ... min_visible_length_mm up to this long

    def __post_init__(self) -> None:
        _check_detection(self)
        for name in ("min_visible_length_mm", "perpendicular_sigma_mm",
                     "perpendicular_sigma_fraction", "along_sigma_mm", "along_sigma_fraction"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0")
        if self.false_positive_max_length_mm < self.min_visible_length_mm:
            raise ValueError("false_positive_max_length_mm must be >= min_visible_length_mm")

    def perpendicular_sigma(self, distance_mm: np.ndarray) -> np.ndarray:
        return self.perpendicular_sigma_mm + self.perpendicular_sigma_fraction * distance_mm

    def along_sigma(self, distance_mm: np.ndarray) -> np.ndarray:
        return self.along_sigma_mm + self.along_sigma_fraction * distance_mm


class PerceptOracleParameters(Struct, frozen=True, forbid_unknown_fields=True):
    """Field of view and one model per percept type.

    Field lines: each straight line's part inside the view wedge and the range band of
    ``field_line``; a part at least ``min_visible_length_mm`` long is a candidate,
    detected with the probability at the distance of its nearest point. Each end ``e`` of
    a reported segment, at distance ``d`` from the robot, is displaced independently along
    the segment by N(0, (40 mm + 0.03 d)^2) and across it by N(0, (10 mm + 0.015 d)^2)
    (defaults: ``along_sigma_*``, ``perpendicular_sigma_*``); the ends of a seen piece
    are where it leaves the view or the range band, not the line's own end points. The
    self-locator can use that model with the reported segment's direction.

    Centre circle: seen when at least ``center_circle_min_visible_fraction`` of its rim
    lies in view and in the range band of ``center_circle``, detected with the
    probability at the centre's distance; the centre gets the polar noise of that model.
    ``orientation_robot_rad`` (halfway line direction in [-pi/2, pi/2)) is reported, with
    N(0, ``center_circle_orientation_sigma_rad``^2) noise, when the halfway line's
    diameter of the circle is seen as a field line piece would be (wedge, line range
    band, visible length), else None. At most one circle and one penalty mark per frame
    (the nearest candidate).
    """

    # Both Nao cameras together: about 60 deg wide around the head yaw.
    horizontal_fov_rad: float = math.radians(60.0)
    # Point types, PerceptModel's fields in order: range band (mm), detection probability
    # near and far, distance sigma (mm, fraction of d), bearing sigma, false positives.
    ball: PerceptModel = PerceptModel(0.0, 5000.0, 0.95, 0.5, 10.0, 0.05, 0.02, 0.01)
    goal_post: PerceptModel = PerceptModel(300.0, 6000.0, 0.9, 0.4, 20.0, 0.06, 0.02, 0.01)
    line_crossing: PerceptModel = PerceptModel(200.0, 3500.0, 0.8, 0.2, 20.0, 0.05, 0.02, 0.02)
    robot: PerceptModel = PerceptModel(100.0, 4000.0, 0.9, 0.4, 30.0, 0.08, 0.03, 0.01)
    field_line: FieldLineModel = FieldLineModel()
    # The centre circle's range band is that of the rim points counted as visible.
    center_circle: PerceptModel = PerceptModel(0.0, 5000.0, 0.95, 0.6, 15.0, 0.03, 0.015, 0.005)
    center_circle_min_visible_fraction: float = 0.3
    center_circle_orientation_sigma_rad: float = 0.02
    penalty_mark: PerceptModel = PerceptModel(300.0, 3000.0, 0.8, 0.6, 20.0, 0.05, 0.02, 0.01)
    ball_occlusion: bool = True  # robots nearer than the ball hide it
    occluder_radius_mm: float = 120.0  # half width of a robot as an occluder

    def __post_init__(self) -> None:
        if not 0.0 < self.horizontal_fov_rad <= 2.0 * math.pi:
            raise ValueError("horizontal_fov_rad must be within (0, 2 pi]")
        if self.occluder_radius_mm < 0.0:
            raise ValueError("occluder_radius_mm must be >= 0")
        if not 0.0 < self.center_circle_min_visible_fraction <= 1.0:
            raise ValueError("center_circle_min_visible_fraction must be within (0, 1]")
        if self.center_circle_orientation_sigma_rad < 0.0:
            raise ValueError("center_circle_orientation_sigma_rad must be >= 0")


Percepts = tuple[BallPercepts, GoalPostPercepts, LineCrossingPercepts, RobotPercepts,
                 FieldLinePercepts, CenterCirclePercepts, PenaltyMarkPercepts]


class PerceptOracle:
    # What perceive() returns, in this order (the hardware layer provides them).
    PROVIDES: tuple[type, ...] = (BallPercepts, GoalPostPercepts, LineCrossingPercepts,
                                  RobotPercepts, FieldLinePercepts, CenterCirclePercepts,
                                  PenaltyMarkPercepts)

    def __init__(self, params: PerceptOracleParameters, rng: np.random.Generator,
                 field_dimensions: FieldDimensions = FIELD) -> None:
        self.params = params
        self.rng = rng
        posts = [post for side in (1, -1) for post in field_dimensions.goal_post_centres(side)]
        self._posts = np.array(posts, dtype=float)  # (left, right) of +x goal, then of -x goal
        crossings = field_dimensions.line_crossings()
        self._crossings = np.array([(x, y) for x, y, _ in crossings], dtype=float)
        self._crossing_kinds = [kind for _, _, kind in crossings]
        self._lines = np.array(field_dimensions.line_segments(), dtype=float)  # (S, 2, 2)
        radius = field_dimensions.centre_circle_diameter_mm / 2.0
        angles = 2.0 * math.pi * np.arange(_RIM_SAMPLES) / _RIM_SAMPLES
        self._rim = radius * np.column_stack([np.cos(angles), np.sin(angles)])
        self._halfway_diameter = np.array([[0.0, -radius], [0.0, radius]])
        self._penalty_marks = np.array([field_dimensions.penalty_mark(side) for side in (1, -1)])

    # ----------------------------------------------------------------------- public
    def perceive(self, snapshot: SceneSnapshot) -> Percepts:
        """The percepts of one cognition frame, in the order of PROVIDES."""
        pose = snapshot.own_pose_field
        c, s = math.cos(pose.theta_rad), math.sin(pose.theta_rad)
        rotation = np.array([[c, s], [-s, c]])  # field -> robot
        origin = np.array([pose.x_mm, pose.y_mm])
        head = snapshot.head_yaw_rad

        def to_robot(points_field: np.ndarray) -> np.ndarray:
            return (points_field - origin) @ rotation.T

        robots_field = np.array([(r.pose_field.x_mm, r.pose_field.y_mm) for r in snapshot.robots],
                                dtype=float).reshape(-1, 2)
        robots_rel = to_robot(robots_field)
        ball_rel = to_robot(np.array([[snapshot.ball_field_mm.x, snapshot.ball_field_mm.y]]))

        features = snapshot.field_features_visible  # False: only the ball and robots
        balls = self._balls(ball_rel, robots_rel, head)
        posts = self._goal_posts(to_robot(self._posts), head) if features else ()
        crossings = self._line_crossings(to_robot(self._crossings), head) if features else ()
        robots = self._robots(robots_rel, snapshot, head)
        lines = self._field_lines(to_robot(self._lines), head) if features else ()
        circle = self._center_circle(to_robot(np.zeros((1, 2))), to_robot(self._rim),
                                     to_robot(self._halfway_diameter), head) if features else None
        mark = self._penalty_mark(to_robot(self._penalty_marks), head) if features else None
        return (BallPercepts(balls=balls), GoalPostPercepts(posts=posts),
                LineCrossingPercepts(crossings=crossings), RobotPercepts(robots=robots),
                FieldLinePercepts(lines=lines), CenterCirclePercepts(circle=circle),
                PenaltyMarkPercepts(mark=mark))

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
                side = "left" if wrap_angle(bearing - other) > 0.0 else "right"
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

    def _field_lines(self, lines_rel: np.ndarray, head: float) -> tuple:
        model = self.params.field_line
        pieces = self._seen_pieces(lines_rel, model, head)
        detected = self._detected(np.ones(len(pieces), dtype=bool),
                                  _nearest_distance(pieces), model)
        ends = self._noisy_ends(pieces[detected], model)
        count = self._false_positive_count(model)
        if count:
            distance, bearing = self._random_in_view(model, head, count)
            middle = np.column_stack([distance * np.cos(bearing), distance * np.sin(bearing)])
            direction = self.rng.uniform(-math.pi / 2.0, math.pi / 2.0, size=count)
            length = self.rng.uniform(model.min_visible_length_mm,
                                      model.false_positive_max_length_mm, size=count)
            half = 0.5 * length[:, None] * np.column_stack([np.cos(direction), np.sin(direction)])
            ends = np.concatenate([ends, np.stack([middle - half, middle + half], axis=1)])
        return tuple(FieldLineSegment(start_robot_mm=(float(a[0]), float(a[1])),
                                      end_robot_mm=(float(b[0]), float(b[1]))) for a, b in ends)

    def _center_circle(self, centre_rel: np.ndarray, rim_rel: np.ndarray,
                       diameter_rel: np.ndarray, head: float) -> CenterCirclePercept | None:
        params = self.params
        model = params.center_circle
        fraction = float(self._in_view(rim_rel, model, head).mean())
        seen = self._detected(np.array([fraction >= params.center_circle_min_visible_fraction]),
                              np.hypot(centre_rel[:, 0], centre_rel[:, 1]), model)
        candidates = [CenterCirclePercept(position_robot_mm=p, covariance_robot_mm2=cov,
                                          orientation_robot_rad=self._orientation(diameter_rel,
                                                                                  head))
                      for p, cov in self._measure(centre_rel[seen], model)]
        candidates += [CenterCirclePercept(position_robot_mm=p, covariance_robot_mm2=cov)
                       for p, cov in self._false_positives(model, head)]
        return _nearest(candidates)

    def _orientation(self, diameter_rel: np.ndarray, head: float) -> float | None:
        """The halfway line's direction (mod pi, noisy) when its diameter of the circle is seen."""
        if not len(self._seen_pieces(diameter_rel[None], self.params.field_line, head)):
            return None
        start, end = diameter_rel
        direction = math.atan2(end[1] - start[1], end[0] - start[0])
        noisy = direction + self.rng.normal(0.0, self.params.center_circle_orientation_sigma_rad)
        return wrap_angle(2.0 * noisy) / 2.0  # modulo pi, in [-pi/2, pi/2)

    def _penalty_mark(self, marks_rel: np.ndarray, head: float) -> PenaltyMarkPercept | None:
        model = self.params.penalty_mark
        visible = self._visible(marks_rel, model, head)
        candidates = [PenaltyMarkPercept(position_robot_mm=p, covariance_robot_mm2=cov)
                      for p, cov in (*self._measure(marks_rel[visible], model),
                                     *self._false_positives(model, head))]
        return _nearest(candidates)

    # ----------------------------------------------------------------------- model
    def _in_view(self, rel: np.ndarray, model: PerceptModel | FieldLineModel,
                 head: float) -> np.ndarray:
        """Inside the view wedge about the head yaw and the model's range band."""
        distance = np.hypot(rel[:, 0], rel[:, 1])
        bearing = np.arctan2(rel[:, 1], rel[:, 0])
        off_axis = np.abs((bearing - head + math.pi) % (2.0 * math.pi) - math.pi)
        return ((off_axis <= self.params.horizontal_fov_rad / 2.0)
                & (distance >= model.min_range_mm) & (distance <= model.max_range_mm))

    def _visible(self, rel: np.ndarray, model: PerceptModel, head: float) -> np.ndarray:
        """In view, in range, and detected (one uniform draw per candidate)."""
        return self._detected(self._in_view(rel, model, head), np.hypot(rel[:, 0], rel[:, 1]),
                              model)

    def _detected(self, candidates: np.ndarray, distance: np.ndarray,
                  model: PerceptModel | FieldLineModel) -> np.ndarray:
        """The candidates that pass a detection draw at their distance (one per candidate)."""
        draws = self.rng.random(len(candidates))
        return candidates & (draws < self._detection_probability(distance, model))

    @staticmethod
    def _detection_probability(distance: np.ndarray,
                               model: PerceptModel | FieldLineModel) -> np.ndarray:
        span = model.max_range_mm - model.min_range_mm
        fraction = np.clip((distance - model.min_range_mm) / span, 0.0, 1.0)
        return model.detection_probability_near + fraction * (
            model.detection_probability_far - model.detection_probability_near)

    def _seen_pieces(self, segments: np.ndarray, model: FieldLineModel,
                     head: float) -> np.ndarray:
        """(K, 2, 2) start and end of the parts of the (S, 2, 2) segments inside the view
        wedge and the range band, each at least the model's visible length: each segment
        is cut where it crosses a range circle or a wedge edge (parameter t in 0..1), and
        consecutive pieces between cuts whose middle is in view are merged."""
        start, delta = segments[:, 0], segments[:, 1] - segments[:, 0]
        a = np.einsum("sk,sk->s", delta, delta)
        b = 2.0 * np.einsum("sk,sk->s", start, delta)
        c = np.einsum("sk,sk->s", start, start)
        cuts = [np.zeros(len(segments)), np.ones(len(segments))]
        for radius in (model.min_range_mm, model.max_range_mm):
            root = np.sqrt(np.maximum(b * b - 4.0 * a * (c - radius * radius), 0.0))
            cuts += [(-b - root) / (2.0 * a), (-b + root) / (2.0 * a)]  # no crossing: extra cuts
        half = self.params.horizontal_fov_rad / 2.0
        for edge in (head - half, head + half):
            u = (math.cos(edge), math.sin(edge))
            with np.errstate(divide="ignore", invalid="ignore"):
                cuts.append((u[1] * start[:, 0] - u[0] * start[:, 1])
                            / (u[0] * delta[:, 1] - u[1] * delta[:, 0]))
        t = np.sort(np.clip(np.nan_to_num(np.column_stack(cuts), posinf=0.0, neginf=0.0),
                            0.0, 1.0), axis=1)  # (S, C)
        middles = start[:, None] + 0.5 * (t[:, :-1] + t[:, 1:])[..., None] * delta[:, None]
        inside = self._in_view(middles.reshape(-1, 2), model, head).reshape(len(segments), -1)
        pieces = []
        for s in np.flatnonzero(inside.any(axis=1)):
            runs, first, ts = [], None, t[s].tolist()
            for i, seen in enumerate(inside[s].tolist()):
                if ts[i + 1] == ts[i]:
                    continue  # an empty piece neither starts nor ends a run
                if seen:
                    first = ts[i] if first is None else first
                    last = ts[i + 1]
                elif first is not None:
                    runs.append((first, last))
                    first = None
            if first is not None:
                runs.append((first, last))
            pieces += [(start[s] + t0 * delta[s], start[s] + t1 * delta[s]) for t0, t1 in runs
                       if (t1 - t0) * math.sqrt(a[s]) >= model.min_visible_length_mm]
        return np.array(pieces, dtype=float).reshape(-1, 2, 2)

    def _noisy_ends(self, pieces: np.ndarray, model: FieldLineModel) -> np.ndarray:
        """(N, 2, 2) ends moved along and across their piece by the model's noise."""
        along = pieces[:, 1] - pieces[:, 0]
        along /= np.hypot(along[:, 0], along[:, 1])[:, None]
        across = np.column_stack([-along[:, 1], along[:, 0]])
        distance = np.hypot(pieces[..., 0], pieces[..., 1])  # (N, 2)
        noise = self.rng.standard_normal((len(pieces), 2, 2))
        return (pieces + (noise[..., 0] * model.along_sigma(distance))[..., None] * along[:, None]
                + (noise[..., 1] * model.perpendicular_sigma(distance))[..., None] * across[:, None])

    def _occluded(self, ball: np.ndarray, robots_rel: np.ndarray) -> bool:
        ball_distance = math.hypot(ball[0], ball[1])
        ball_bearing = math.atan2(ball[1], ball[0])
        radius = self.params.occluder_radius_mm
        for x, y in robots_rel:
            distance = math.hypot(x, y)
            if distance >= ball_distance or distance <= radius:
                continue
            if abs(wrap_angle(math.atan2(y, x) - ball_bearing)) < math.asin(radius / distance):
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

    def _false_positive_count(self, model: PerceptModel | FieldLineModel) -> int:
        if model.false_positives_per_frame <= 0.0:
            return 0
        return int(self.rng.poisson(model.false_positives_per_frame))

    def _random_in_view(self, model: PerceptModel | FieldLineModel, head: float,
                        count: int) -> tuple[np.ndarray, np.ndarray]:
        """Distances and bearings of ``count`` points uniform in the view and range band."""
        half = self.params.horizontal_fov_rad / 2.0
        bearings = head + self.rng.uniform(-half, half, size=count)
        distances = self.rng.uniform(max(model.min_range_mm, 1.0), model.max_range_mm, size=count)
        return distances, bearings

    def _false_positives(self, model: PerceptModel, head: float) -> list[tuple[tuple[float, float], Cov2]]:
        count = self._false_positive_count(model)
        if not count:
            return []
        out = []
        for d, b in zip(*self._random_in_view(model, head, count)):
            sigma_d = model.distance_sigma_mm + model.distance_sigma_fraction * d
            out.append(((float(d * math.cos(b)), float(d * math.sin(b))),
                        _polar_covariance(float(d), float(b), float(sigma_d), model.bearing_sigma_rad)))
        return out


def _nearest_distance(pieces: np.ndarray) -> np.ndarray:
    """(N,) distance from the robot to the nearest point of each (N, 2, 2) segment."""
    delta = pieces[:, 1] - pieces[:, 0]
    length2 = np.maximum(np.einsum("nk,nk->n", delta, delta), 1e-12)
    t = np.clip(-np.einsum("nk,nk->n", pieces[:, 0], delta) / length2, 0.0, 1.0)
    nearest = pieces[:, 0] + t[:, None] * delta
    return np.hypot(nearest[:, 0], nearest[:, 1])


def _nearest(candidates: list):
    """The candidate percept nearest to the robot (None when there is none)."""
    return min(candidates, key=lambda c: math.hypot(*c.position_robot_mm), default=None)


def _polar_covariance(distance: float, bearing: float, sigma_d: float, sigma_b: float) -> Cov2:
    """Cartesian covariance of a point with independent distance and bearing noise."""
    c, s = math.cos(bearing), math.sin(bearing)
    radial = sigma_d * sigma_d
    tangential = (max(distance, 1.0) * sigma_b) ** 2
    return (c * c * radial + s * s * tangential, c * s * (radial - tangential),
            s * s * radial + c * c * tangential)
