"""PoseTemplateGenerator: field poses consistent with recent percepts only (no prior).

The Nao Devils' UKFSampleTemplateGenerator in spirit: from the percepts of the last moments
(odometry-compensated into the robot frame now) it computes the poses at which they would
be seen, and ranks them by how many of all recent percepts they explain:

* two point features (crossings by kind, goal posts, penalty marks, the centre circle, and
  dynamic landmarks such as the teammates' ball) whose distance matches a pair of field
  points of the same kinds: one pose per matching pair;
* the centre circle with the direction of the halfway line: two poses;
* a point feature and a field line seen together: the line fixes theta up to the field's
  four axis directions, the point the position; kept when the line then lies on a field line.

Every pose comes with its point-mirrored twin (the field is symmetric), with the same
support; the self-locator resolves the symmetry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from msgspec import Struct

from robot_agent.modules.cognition.field_model import HALFWAY_LINE_DIRECTION_RAD, FieldModel
from robot_agent.modules.cognition.pose_ukf import wrap


class PoseTemplateParameters(Struct, frozen=True, forbid_unknown_fields=True):
    pair_min_distance_mm: float = 400.0  # two points closer than this fix theta poorly
    pair_tolerance_mm: float = 150.0  # |seen distance - field distance| allowed ...
    pair_tolerance_fraction: float = 0.08  # ... plus this fraction of the seen distance
    support_gate_mm: float = 200.0  # a percept is explained within this ...
    support_gate_fraction: float = 0.1  # ... plus this fraction of its distance
    line_angle_gate_rad: float = 0.2
    line_min_length_mm: float = 400.0
    line_overlap_margin_mm: float = 300.0  # a seen line may reach this far past a field line
    outside_field_margin_mm: float = 700.0  # poses further off the field lines are dropped
    duplicate_mm: float = 250.0  # candidates closer than this (and duplicate_rad) are one
    duplicate_rad: float = 0.25
    cluster_mm: float = 300.0  # repeated sightings of one feature closer than this are one
    max_points: int = 8  # nearest point features used for pairs
    line_cluster_rad: float = 0.1  # sightings of one line: this close in direction ...
    line_cluster_mm: float = 150.0  # ... and in distance from the robot
    max_lines: int = 4  # longest distinct lines used
    max_candidates: int = 6

    def __post_init__(self) -> None:
        for name in self.__struct_fields__:
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0")


@dataclass(frozen=True)
class PointFeature:
    kind: str  # a FieldModel point kind, or a key of the generator's dynamic landmarks
    position_robot_mm: tuple[float, float]


@dataclass(frozen=True)
class LineFeature:
    start_robot_mm: tuple[float, float]
    end_robot_mm: tuple[float, float]


@dataclass(frozen=True)
class CircleFeature:
    position_robot_mm: tuple[float, float]
    orientation_robot_rad: float  # the halfway line's direction, modulo pi


@dataclass(frozen=True)
class PoseCandidate:
    pose: tuple[float, float, float]  # x mm, y mm, theta rad (field)
    support: float  # recent percepts it explains, minus half the ones it contradicts


def _rotate(theta: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Robot-frame point(s) ``p`` (2,) rotated by each theta (n,) -> (n, 2)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([c * p[0] - s * p[1], s * p[0] + c * p[1]], axis=-1)


class PoseTemplateGenerator:
    def __init__(self, params: PoseTemplateParameters, model: FieldModel) -> None:
        self.params = params
        self.model = model

    def candidates(self, points: list[PointFeature], lines: list[LineFeature],
                   circles: list[CircleFeature],
                   dynamic_landmarks: dict[str, np.ndarray] | None = None) -> list[PoseCandidate]:
        """The best distinct poses for these percepts, best first (twins included)."""
        landmarks = dict(self.model.points)
        landmarks.update(dynamic_landmarks or {})
        points = sorted(_clustered([p for p in points if p.kind in landmarks],
                                   self.params.cluster_mm),
                        key=lambda p: math.hypot(*p.position_robot_mm))[: self.params.max_points]
        long_lines = _distinct_lines([line for line in lines
                                      if _length(line) >= self.params.line_min_length_mm],
                                     self.params)
        poses = [self._from_pairs(points, landmarks), self._from_circles(circles),
                 self._from_point_and_line(points, long_lines, landmarks)]
        poses = np.concatenate([p for p in poses if len(p)]) if any(len(p) for p in poses) \
            else np.zeros((0, 3))
        if not len(poses):
            return []
        inside = self.model.inside_field(poses[:, 0], poses[:, 1],
                                         self.params.outside_field_margin_mm)
        poses = poses[inside]
        support = self._support(poses, points, long_lines, landmarks)
        return self._distinct(poses, support)

    # ----------------------------------------------------------------------- templates
    def _from_pairs(self, points: list[PointFeature], landmarks: dict[str, np.ndarray]) -> np.ndarray:
        p = self.params
        out = []
        for i, a in enumerate(points):
            for b in points[i + 1:]:
                pa, pb = np.array(a.position_robot_mm), np.array(b.position_robot_mm)
                seen = float(np.linalg.norm(pb - pa))
                if seen < p.pair_min_distance_mm:
                    continue
                la, lb = landmarks[a.kind], landmarks[b.kind]
                field_distance = np.linalg.norm(lb[None, :, :] - la[:, None, :], axis=2)
                ia, ib = np.nonzero(np.abs(field_distance - seen)
                                    <= p.pair_tolerance_mm + p.pair_tolerance_fraction * seen)
                if not len(ia):
                    continue
                A, B = la[ia], lb[ib]
                theta = (np.arctan2(B[:, 1] - A[:, 1], B[:, 0] - A[:, 0])
                         - math.atan2(pb[1] - pa[1], pb[0] - pa[0]))
                # Robot position: the middle of the pair's two answers (errors average out).
                centre_field = (A + B) / 2.0
                centre_robot = (pa + pb) / 2.0
                position = centre_field - _rotate(theta, centre_robot)
                out.append(np.column_stack([position, wrap(theta)]))
        return np.concatenate(out) if out else np.zeros((0, 3))

    @staticmethod
    def _from_circles(circles: list[CircleFeature]) -> np.ndarray:
        out = []
        for circle in circles:
            centre = np.array(circle.position_robot_mm)
            for turn in (0.0, math.pi):
                theta = np.array([wrap(HALFWAY_LINE_DIRECTION_RAD - circle.orientation_robot_rad
                                       + turn)])
                position = -_rotate(theta, centre)
                out.append(np.column_stack([position, theta]))
        return np.concatenate(out) if out else np.zeros((0, 3))

    def _from_point_and_line(self, points: list[PointFeature], lines: list[LineFeature],
                             landmarks: dict[str, np.ndarray]) -> np.ndarray:
        out = []
        for line in lines:
            start, end = np.array(line.start_robot_mm), np.array(line.end_robot_mm)
            seen_angle = math.atan2(end[1] - start[1], end[0] - start[0])
            theta = wrap(np.array([0.0, 0.5, 1.0, 1.5]) * math.pi - seen_angle)
            for point in points:
                field_points = landmarks[point.kind]
                q = np.array(point.position_robot_mm)
                # poses (4 thetas x landmarks)
                th = np.repeat(theta, len(field_points))
                position = np.tile(field_points, (len(theta), 1)) - _rotate(th, q)
                poses = np.column_stack([position, th])
                keep = self._line_fits(poses, start, end)
                if keep.any():
                    out.append(poses[keep])
        return np.concatenate(out) if out else np.zeros((0, 3))

    # ----------------------------------------------------------------------- support
    def _line_fits(self, poses: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """For each pose: the seen segment lies on some field line."""
        p = self.params
        lines = self.model.lines
        ends = [poses[:, None, :2] + _rotate(poses[:, 2], q)[:, None, :] for q in (start, end)]
        distance = max(math.hypot(*start), math.hypot(*end))
        gate = p.support_gate_mm + p.support_gate_fraction * distance
        fit = np.ones((len(poses), len(lines.offset)), dtype=bool)
        along = []
        for e in ends:
            fit &= np.abs(np.einsum("hij,ij->hi", np.broadcast_to(e, (len(poses), len(lines.offset), 2)),
                                    lines.normal) - lines.offset) <= gate
            along.append(np.einsum("hij,ij->hi", np.broadcast_to(e, (len(poses), len(lines.offset), 2)),
                                   lines.direction))
        low = np.minimum(along[0], along[1])
        high = np.maximum(along[0], along[1])
        margin = p.line_overlap_margin_mm
        fit &= (low >= lines.extent[:, 0] - margin) & (high <= lines.extent[:, 1] + margin)
        return fit.any(axis=1)

    def _support(self, poses: np.ndarray, points: list[PointFeature], lines: list[LineFeature],
                 landmarks: dict[str, np.ndarray]) -> np.ndarray:
        p = self.params
        support = np.zeros(len(poses))
        for point in points:
            q = np.array(point.position_robot_mm)
            field = poses[:, :2] + _rotate(poses[:, 2], q)
            candidates = landmarks[point.kind]
            nearest = np.min(np.linalg.norm(field[:, None, :] - candidates[None, :, :], axis=2), axis=1)
            gate = p.support_gate_mm + p.support_gate_fraction * float(np.linalg.norm(q))
            support += np.where(nearest <= gate, 1.0, -0.5)
        for line in lines:
            fits = self._line_fits(poses, np.array(line.start_robot_mm), np.array(line.end_robot_mm))
            support += np.where(fits, 1.0, -0.5)
        return support

    def _distinct(self, poses: np.ndarray, support: np.ndarray) -> list[PoseCandidate]:
        p = self.params
        order = np.argsort(-support, kind="stable")
        chosen: list[PoseCandidate] = []
        for index in order:
            pose = poses[index]
            if any(math.hypot(pose[0] - c.pose[0], pose[1] - c.pose[1]) < p.duplicate_mm
                   and abs(wrap(pose[2] - c.pose[2])) < p.duplicate_rad for c in chosen):
                continue
            chosen.append(PoseCandidate((float(pose[0]), float(pose[1]), float(pose[2])),
                                        float(support[index])))
            if len(chosen) >= p.max_candidates:
                break
        return chosen


def _clustered(points: list[PointFeature], radius_mm: float) -> list[PointFeature]:
    """Sightings of the same kind within ``radius_mm`` of a cluster's first one, averaged."""
    clusters: list[tuple[str, list[tuple[float, float]]]] = []
    for point in points:
        x, y = point.position_robot_mm
        for kind, members in clusters:
            if kind == point.kind and math.hypot(x - members[0][0], y - members[0][1]) <= radius_mm:
                members.append((x, y))
                break
        else:
            clusters.append((point.kind, [(x, y)]))
    return [PointFeature(kind, (sum(m[0] for m in members) / len(members),
                                sum(m[1] for m in members) / len(members)))
            for kind, members in clusters]


def _distinct_lines(lines: list[LineFeature], params: PoseTemplateParameters) -> list[LineFeature]:
    """The longest sighting of each line (one direction, one distance from the robot)."""
    chosen: list[tuple[float, float, LineFeature]] = []
    for line in sorted(lines, key=_length, reverse=True):
        (x0, y0), (x1, y1) = line.start_robot_mm, line.end_robot_mm
        angle = math.atan2(y1 - y0, x1 - x0) % math.pi
        offset = (x0 * -math.sin(angle) + y0 * math.cos(angle))  # signed, normal of ``angle``
        if any(abs(wrap(np.array(angle - a), math.pi)) <= params.line_cluster_rad
               and abs(offset - o) <= params.line_cluster_mm for a, o, _ in chosen):
            continue
        chosen.append((angle, offset, line))
        if len(chosen) >= params.max_lines:
            break
    return [line for _, _, line in chosen]


def _length(line: LineFeature) -> float:
    return math.hypot(line.end_robot_mm[0] - line.start_robot_mm[0],
                      line.end_robot_mm[1] - line.start_robot_mm[1])
