"""RobotMapProvider: the other robots this robot sees, tracked by small Kalman filters.

Each track is a constant-velocity filter over (x, y, vx, vy) with white-acceleration
noise; once a track goes unseen its velocity decays (robots stop and turn: an unseen one
should not coast on; decaying a seen one's too would bias its estimate low). The
tracks live in the ODOMETRY frame, not the field frame: percepts enter it through the
odometry, which is smooth, and leave it for the field through the pose only on output.
A jump of the self-locator's pose (a relocalization, a symmetry flip) thus moves the
whole map at once, rigidly, and never smears tracks or breaks their association, as
field-frame tracks would (old tracks where the old pose put them, new percepts where the
new one does); it is cheaper too, one transform per percept instead of an odometry
compensation of every track (the ball model's way).

Per cognition frame: predict every track; associate percepts to tracks greedily by
Mahalanobis distance (nearest pair first) within a chi-square gate; update; start a
tentative track from each unassociated percept. A track is reported once a second
percept confirmed it (``confirm_percepts`` within ``confirm_window_ms``; false positives
rarely repeat at one place). Its team is the jersey votes' leader by at least
``team_vote_margin`` votes, else unknown. Tracks are dropped when unseen for
``forget_after_ms``, or when they should have been seen (in the cameras' field of view
about the head yaw, near enough) ``view_misses_to_drop`` frames in a row; the head yaw is the last motion tick's HeadJointRequest, the one the
cameras looked with. No view misses count while the robot is down.
"""

from __future__ import annotations

import math

import numpy as np
from msgspec import Struct

from match_runtime.messages import Pose2D
from robot_agent.framework import Inputs, Module, ModuleContext
from robot_agent.geometry import compose, inverse, to_parent
from robot_agent.modules.cognition.ball_model_provider import (
    constant_velocity_model,
    rotate_covariance,
)
from robot_agent.representations import (
    FallDownState,
    FrameInfo,
    HeadJointRequest,
    Odometry,
    RobotMap,
    RobotPercepts,
    RobotPose,
    TrackedRobot,
)


class RobotMapParameters(Struct, frozen=True, forbid_unknown_fields=True):
    acceleration_std_mmps2: float = 400.0  # process noise (white acceleration)
    velocity_decay_time_s: float = 1.0  # unseen tracks: v *= exp(-dt / this)
    initial_velocity_std_mmps: float = 300.0
    max_velocity_mmps: float = 700.0  # estimates beyond are clipped
    association_gate_chi2: float = 13.8  # 2 dof, 99.9 %
    confirm_percepts: int = 2  # a new track is reported once this many percepts fed it ...
    confirm_window_ms: int = 500  # ... within this time since its first
    forget_after_ms: int = 4000  # unseen this long: dropped
    field_of_view_rad: float = math.radians(60.0)  # both cameras, about the head yaw
    view_margin_rad: float = 0.1  # a track this close to the edge of the view may be missed
    view_min_range_mm: float = 300.0  # tracks nearer or farther are not expected to be seen
    view_max_range_mm: float = 2500.0
    view_misses_to_drop: int = 5  # frames in a row in view and not seen
    team_vote_margin: int = 2  # jersey votes the leading team needs over the other
    max_tracks: int = 20  # the oldest-seen are dropped beyond

    def __post_init__(self) -> None:
        for name in self.__struct_fields__:
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0")
        if self.view_min_range_mm >= self.view_max_range_mm:
            raise ValueError("view_min_range_mm must be < view_max_range_mm")


class RobotMapProvider(Module):
    REQUIRES = (RobotPercepts, Odometry, RobotPose, HeadJointRequest, FallDownState, FrameInfo)
    PROVIDES = (RobotMap,)
    Parameters = RobotMapParameters

    def __init__(self, params: RobotMapParameters, context: ModuleContext) -> None:
        super().__init__(params, context)
        self.x = np.zeros((0, 4))  # odometry frame: x, y mm, vx, vy mm/s
        self.P = np.zeros((0, 4, 4))
        self.first_seen_ms = np.zeros(0, dtype=np.int64)
        self.last_seen_ms = np.zeros(0, dtype=np.int64)
        self.hits = np.zeros(0, dtype=np.int64)
        self.misses = np.zeros(0, dtype=np.int64)  # in view and not seen, in a row
        self.votes = np.zeros((0, 2), dtype=np.int64)  # jersey of team 1, team 2
        self.fallen = np.zeros(0, dtype=bool)
        self._last_time_ms: int | None = None
        self._half_view_rad = params.field_of_view_rad / 2.0 - params.view_margin_rad

    def provide(self, inputs: Inputs) -> RobotMap:
        now = inputs[FrameInfo].time_ms
        odometry = inputs[Odometry].pose_odometry
        previous = self._last_time_ms
        self._last_time_ms = now
        if previous is not None and now > previous and len(self.x):
            self._predict((now - previous) / 1000.0, self.last_seen_ms < previous)
        seen = self._perceive(inputs[RobotPercepts].robots, odometry, now)
        if not inputs[FallDownState].fallen:
            self._count_view_misses(odometry, inputs[HeadJointRequest].yaw_rad, seen)
        self._drop(now)
        return self._map(compose(inputs[RobotPose].pose_field, inverse(odometry)), now)

    # ----------------------------------------------------------------------- filter
    def _predict(self, dt: float, unseen: np.ndarray) -> None:
        """Constant velocity; the velocity of tracks ``unseen`` last frame decays."""
        F, Q = constant_velocity_model(dt, self.params.acceleration_std_mmps2)
        decaying = F.copy()
        decaying[2, 2] = decaying[3, 3] = math.exp(-dt / self.params.velocity_decay_time_s)
        F = np.where(unseen[:, None, None], decaying, F)  # (tracks, 4, 4)
        self.x = (F @ self.x[:, :, None])[:, :, 0]
        self.P = F @ self.P @ F.transpose(0, 2, 1) + Q

    def _perceive(self, percepts, odometry: Pose2D, now: int) -> np.ndarray:
        """Associate, update and start tracks; which tracks (new ones too) were seen."""
        seen = np.zeros(len(self.x), dtype=bool)
        if not percepts:
            return seen
        c, s = math.cos(odometry.theta_rad), math.sin(odometry.theta_rad)
        rotation = np.array([[c, -s], [s, c]])  # robot -> odometry frame
        z = np.array([r.position_robot_mm for r in percepts]) @ rotation.T \
            + (odometry.x_mm, odometry.y_mm)
        R = np.array([[(xx, xy), (xy, yy)] for xx, xy, yy in
                      (r.covariance_robot_mm2 for r in percepts)])
        R = rotation @ R @ rotation.T
        pairs = self._associate(z, R)
        if pairs:
            index = np.array(pairs)
            self._update(index[:, 1], z[index[:, 0]], R[index[:, 0]])
            for percept_index, track in pairs:
                self._observe(track, percepts[percept_index], now)
            seen[index[:, 1]] = True
        fresh = sorted(set(range(len(percepts))) - {i for i, _ in pairs})
        for i in fresh:
            self._start(z[i], R[i], percepts[i], now)
        return np.concatenate([seen, np.ones(len(fresh), dtype=bool)])

    def _associate(self, z: np.ndarray, R: np.ndarray) -> list[tuple[int, int]]:
        """(percept, track) pairs, nearest in Mahalanobis distance first, within the gate."""
        if not len(self.x):
            return []
        S = self.P[None, :, :2, :2] + R[:, None]  # (percepts, tracks, 2, 2)
        e = z[:, None, :] - self.x[None, :, :2]
        sxx, sxy, syy = S[..., 0, 0], S[..., 0, 1], S[..., 1, 1]
        d2 = (syy * e[..., 0] ** 2 - 2.0 * sxy * e[..., 0] * e[..., 1]
              + sxx * e[..., 1] ** 2) / (sxx * syy - sxy * sxy)
        pairs: list[tuple[int, int]] = []
        used_percepts: set[int] = set()
        used_tracks: set[int] = set()
        order = np.argsort(d2, axis=None)
        for flat in order[:np.count_nonzero(d2 <= self.params.association_gate_chi2)]:
            i, j = divmod(int(flat), d2.shape[1])
            if i not in used_percepts and j not in used_tracks:
                pairs.append((i, j))
                used_percepts.add(i)
                used_tracks.add(j)
        return pairs

    def _update(self, tracks: np.ndarray, z: np.ndarray, R: np.ndarray) -> None:
        """The Kalman update of the given tracks, one percept each (batched)."""
        P = self.P[tracks]
        S = P[:, :2, :2] + R
        K = P[:, :, :2] @ np.linalg.inv(S)  # (n, 4, 2)
        innovation = z - self.x[tracks, :2]
        x = self.x[tracks] + (K @ innovation[:, :, None])[:, :, 0]
        speed = np.hypot(x[:, 2], x[:, 3])
        limit = self.params.max_velocity_mmps
        x[:, 2:] *= np.minimum(1.0, limit / np.maximum(speed, 1e-9))[:, None]
        self.x[tracks] = x
        self.P[tracks] = P - K @ P[:, :2, :]

    def _observe(self, track: int, percept, now: int) -> None:
        self.last_seen_ms[track] = now
        self.hits[track] += 1
        self.misses[track] = 0
        self.fallen[track] = percept.fallen
        if percept.team in (1, 2):
            self.votes[track, percept.team - 1] += 1

    def _start(self, z: np.ndarray, R: np.ndarray, percept, now: int) -> None:
        P = np.zeros((4, 4))
        P[:2, :2] = R
        P[2, 2] = P[3, 3] = self.params.initial_velocity_std_mmps ** 2
        self.x = np.vstack([self.x, (z[0], z[1], 0.0, 0.0)])
        self.P = np.concatenate([self.P, P[None]])
        for name, value in (("first_seen_ms", now), ("last_seen_ms", now), ("hits", 0),
                            ("misses", 0), ("fallen", False)):
            setattr(self, name, np.append(getattr(self, name), value))
        self.votes = np.vstack([self.votes, (0, 0)])
        self._observe(len(self.x) - 1, percept, now)

    # ----------------------------------------------------------------------- dropping
    def _count_view_misses(self, odometry: Pose2D, head_yaw_rad: float, seen: np.ndarray) -> None:
        """Tracks in the cameras' view, near enough to be seen, that were not seen."""
        if not len(self.x):
            return
        c, s = math.cos(odometry.theta_rad), math.sin(odometry.theta_rad)
        d = self.x[:, :2] - (odometry.x_mm, odometry.y_mm)
        x_robot, y_robot = c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]
        distance = np.hypot(x_robot, y_robot)
        off_axis = np.abs(np.remainder(np.arctan2(y_robot, x_robot) - head_yaw_rad + math.pi,
                                       2.0 * math.pi) - math.pi)
        p = self.params
        in_view = ((off_axis <= self._half_view_rad) & (distance >= p.view_min_range_mm)
                   & (distance <= p.view_max_range_mm))
        self.misses[in_view & ~seen] += 1

    def _drop(self, now: int) -> None:
        p = self.params
        confirmed = self.hits >= p.confirm_percepts
        keep = ((confirmed & (now - self.last_seen_ms <= p.forget_after_ms))
                | (~confirmed & (now - self.first_seen_ms <= p.confirm_window_ms)))
        keep &= self.misses < p.view_misses_to_drop
        if np.count_nonzero(keep) > p.max_tracks:
            newest = np.argsort(-self.last_seen_ms, kind="stable")[:p.max_tracks]
            keep &= np.isin(np.arange(len(keep)), newest)
        if keep.all():
            return
        for name in ("x", "P", "first_seen_ms", "last_seen_ms", "hits", "misses", "votes",
                     "fallen"):
            setattr(self, name, getattr(self, name)[keep])

    # ----------------------------------------------------------------------- output
    def _map(self, odometry_to_field: Pose2D, now: int) -> RobotMap:
        theta = odometry_to_field.theta_rad
        c, s = math.cos(theta), math.sin(theta)
        margin = self.params.team_vote_margin
        robots = []
        for i in np.flatnonzero(self.hits >= self.params.confirm_percepts):
            x, y, vx, vy = self.x[i].tolist()
            one, two = self.votes[i].tolist()
            team = 1 if one - two >= margin else 2 if two - one >= margin else 0
            P = self.P[i]
            robots.append(TrackedRobot(
                position_field_mm=to_parent(odometry_to_field, x, y),
                velocity_field_mmps=(c * vx - s * vy, s * vx + c * vy),
                covariance_field_mm2=rotate_covariance(
                    (float(P[0, 0]), float(P[0, 1]), float(P[1, 1])), theta),
                team=team, fallen=bool(self.fallen[i]), age_ms=now - int(self.last_seen_ms[i])))
        return RobotMap(robots=tuple(robots))
