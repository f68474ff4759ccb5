"""BallModelProvider: a Kalman filter of the ball in the robot frame.

State (x, y, vx, vy), robot frame, mm and mm/s. Each cycle: compensate the robot's own
motion (odometry since the last cycle), predict with constant velocity and exponential
rolling friction, then update with the ball percept nearest in Mahalanobis distance. A
percept that does not fit (or the first one ever) only becomes the ball once a second
percept confirms it (false positives rarely repeat at one place), so a single false
positive neither creates nor moves the ball. Field position and velocity via RobotPose.
"""

from __future__ import annotations

import math

import numpy as np
from filterpy.kalman import KalmanFilter
from msgspec import Struct

from match_runtime.messages import Pose2D
from robot_agent.framework import Inputs, Module, ModuleContext
from robot_agent.geometry import pose_delta, to_local, to_parent
from robot_agent.representations import BallModel, BallPercepts, FrameInfo, Odometry, RobotPose

_H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])


class BallModelParameters(Struct, frozen=True, forbid_unknown_fields=True):
    velocity_decay_time_s: float = 1.5  # rolling friction: v *= exp(-dt / this)
    acceleration_std_mmps2: float = 500.0  # process noise (white acceleration)
    initial_velocity_std_mmps: float = 500.0
    association_gate_chi2: float = 13.8  # 2 dof, 99.9 %
    candidate_gate_mm: float = 300.0  # a second percept this close confirms a candidate
    candidate_window_ms: int = 500  # ... within this time
    max_velocity_mmps: float = 5000.0  # estimates beyond are clipped

    def __post_init__(self) -> None:
        for name in self.__struct_fields__:
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0")


class BallModelProvider(Module):
    REQUIRES = (BallPercepts, Odometry, RobotPose, FrameInfo)
    PROVIDES = (BallModel,)
    Parameters = BallModelParameters
    DEBUG_OUTPUTS = ("candidate",)

    def __init__(self, params: BallModelParameters, context: ModuleContext) -> None:
        super().__init__(params, context)
        self.kf = KalmanFilter(dim_x=4, dim_z=2)
        self.kf.H = _H
        self.last_seen_ms = -1
        self._last_time_ms: int | None = None
        self._last_odometry: Pose2D | None = None
        self._candidate: tuple[float, float, int] | None = None  # x, y (robot frame), ms

    def provide(self, inputs: Inputs) -> BallModel:
        now = inputs[FrameInfo].time_ms
        odometry = inputs[Odometry].pose_odometry
        dt = 0.0 if self._last_time_ms is None else max(now - self._last_time_ms, 0) / 1000.0
        self._last_time_ms = now
        if self._last_odometry is not None:
            self._compensate(pose_delta(self._last_odometry, odometry))
        self._last_odometry = odometry
        if self.last_seen_ms >= 0 and dt > 0.0:
            self._predict(dt)

        seen = False
        percepts = inputs[BallPercepts].balls
        if percepts:
            seen = self._update(percepts, now)
        if self._candidate is not None and now - self._candidate[2] > self.params.candidate_window_ms:
            self._candidate = None
        if self.debug_requested("candidate"):
            self.debug("candidate", self._candidate)
        return self._model(inputs[RobotPose].pose_field, now, seen)

    # ----------------------------------------------------------------------- filter
    def _compensate(self, delta: Pose2D) -> None:
        """Express the state in the robot frame after the robot moved by ``delta``."""
        if delta.x_mm == 0.0 and delta.y_mm == 0.0 and delta.theta_rad == 0.0:
            return
        c, s = math.cos(delta.theta_rad), math.sin(delta.theta_rad)
        rotation = np.array([[c, s], [-s, c]])
        if self.last_seen_ms >= 0:
            x = self.kf.x[:, 0]
            position = rotation @ (x[:2] - (delta.x_mm, delta.y_mm))
            velocity = rotation @ x[2:]
            self.kf.x = np.concatenate([position, velocity]).reshape(4, 1)
            A = np.zeros((4, 4))
            A[:2, :2] = rotation
            A[2:, 2:] = rotation
            self.kf.P = A @ self.kf.P @ A.T
        if self._candidate is not None:
            cx, cy, t = self._candidate
            px, py = to_local(delta, cx, cy)
            self._candidate = (px, py, t)

    def _predict(self, dt: float) -> None:
        decay = math.exp(-dt / self.params.velocity_decay_time_s)
        F = np.array([[1.0, 0.0, dt, 0.0], [0.0, 1.0, 0.0, dt],
                      [0.0, 0.0, decay, 0.0], [0.0, 0.0, 0.0, decay]])
        q = self.params.acceleration_std_mmps2 ** 2
        a, b, d = dt ** 4 / 4.0 * q, dt ** 3 / 2.0 * q, dt ** 2 * q
        Q = np.array([[a, 0.0, b, 0.0], [0.0, a, 0.0, b], [b, 0.0, d, 0.0], [0.0, b, 0.0, d]])
        self.kf.predict(F=F, Q=Q)

    def _update(self, percepts, now: int) -> bool:
        """Fold in the best-fitting percept; True when the ball counts as seen."""
        if self.last_seen_ms >= 0:
            best, best_distance = None, math.inf
            x, P = self.kf.x[:2, 0], self.kf.P[:2, :2]
            for percept in percepts:
                R = _matrix(percept.covariance_robot_mm2)
                y = np.array(percept.position_robot_mm) - x
                distance = float(y @ np.linalg.solve(P + R, y))
                if distance < best_distance:
                    best, best_distance = (percept, R), distance
            if best is not None and best_distance <= self.params.association_gate_chi2:
                percept, R = best
                # kf.H is set; passing H to update would skip filterpy's reshaping of z.
                self.kf.update(np.array(percept.position_robot_mm), R=R)
                self._clip_velocity()
                self.last_seen_ms = now
                self._candidate = None
                return True
        return self._confirm(percepts, now)

    def _confirm(self, percepts, now: int) -> bool:
        """Candidate logic: a percept near the pending candidate starts the ball there."""
        if self._candidate is not None:
            cx, cy, _ = self._candidate
            for percept in percepts:
                px, py = percept.position_robot_mm
                if math.hypot(px - cx, py - cy) <= self.params.candidate_gate_mm:
                    self._start(percept, now)
                    return True
        nearest = min(percepts, key=lambda p: math.hypot(*p.position_robot_mm))
        self._candidate = (*nearest.position_robot_mm, now)
        return False

    def _start(self, percept, now: int) -> None:
        self.kf.x = np.array([[percept.position_robot_mm[0]], [percept.position_robot_mm[1]],
                              [0.0], [0.0]])
        P = np.zeros((4, 4))
        P[:2, :2] = _matrix(percept.covariance_robot_mm2)
        P[2, 2] = P[3, 3] = self.params.initial_velocity_std_mmps ** 2
        self.kf.P = P
        self.last_seen_ms = now
        self._candidate = None

    def _clip_velocity(self) -> None:
        speed = math.hypot(self.kf.x[2, 0], self.kf.x[3, 0])
        limit = self.params.max_velocity_mmps
        if speed > limit:
            self.kf.x[2:, 0] *= limit / speed

    def _model(self, pose: Pose2D, now: int, seen: bool) -> BallModel:
        if self.last_seen_ms < 0:
            return BallModel()
        x = self.kf.x[:, 0]
        P = self.kf.P
        px, py, vx, vy = float(x[0]), float(x[1]), float(x[2]), float(x[3])
        c, s = math.cos(pose.theta_rad), math.sin(pose.theta_rad)
        return BallModel(position_robot_mm=(px, py), velocity_robot_mmps=(vx, vy),
                         covariance_robot_mm2=(float(P[0, 0]), float(P[0, 1]), float(P[1, 1])),
                         position_field_mm=to_parent(pose, px, py),
                         velocity_field_mmps=(c * vx - s * vy, s * vx + c * vy),
                         age_ms=now - self.last_seen_ms, seen_this_frame=seen)


def _matrix(cov: tuple[float, float, float]) -> np.ndarray:
    return np.array([[cov[0], cov[1]], [cov[1], cov[2]]])
