"""SelfLocator: a single-hypothesis unscented Kalman filter of the robot's field pose.

State (x mm, y mm, theta rad) in the field frame, initialised from the known start pose
(the sideline pose of this robot, or the ``start_pose_field`` parameter). Prediction from
the robot's own odometry with noise growing with the motion; updates from goal-post and
line-crossing percepts (relative positions in the robot frame), each associated with the
known landmark of its kind nearest in Mahalanobis distance and gated, then folded in with
one stacked update per cycle. Angles are wrapped
at +-pi in the sigma-point residuals, means and state additions. On the return from a
penalty the pose is reset to the nearer of the two re-entry poses on the touchlines.
A UKF/particle localisation will replace this behind RobotPose.
"""

from __future__ import annotations

import logging
import math

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter
from msgspec import Struct

from match_runtime.field import attack_direction, sideline_pose
from match_runtime.messages import Pose2D
from robot_agent.framework import Inputs, Module, ModuleContext
from robot_agent.geometry import pose_delta, wrap_angle
from robot_agent.representations import (
    GameState,
    GoalPostPercepts,
    LineCrossingPercepts,
    Odometry,
    RobotPose,
)

log = logging.getLogger(__name__)


class SelfLocatorParameters(Struct, frozen=True, forbid_unknown_fields=True):
    start_pose_field: Pose2D | None = None  # None: sideline_pose(team, player)
    start_std_mm: float = 100.0
    start_std_rad: float = 0.1
    process_std_mm: float = 2.0  # per cognition cycle, whatever the motion
    process_std_rad: float = 0.002
    odometry_translation_std_fraction: float = 0.1  # of the translation of the cycle
    odometry_rotation_std_fraction: float = 0.1  # of the rotation of the cycle
    odometry_rotation_std_rad_per_mm: float = 0.0002  # heading drift from translation
    measurement_extra_std_mm: float = 20.0  # model error added to each percept's covariance
    association_gate_chi2: float = 9.21  # 2 dof, 99 %
    max_updates_per_cycle: int = 8
    sigma_alpha: float = 1.0  # Merwe scaled sigma points
    sigma_beta: float = 2.0
    sigma_kappa: float = 0.0
    quality_zero_std_mm: float = 500.0  # position std at which quality reaches 0
    quality_zero_std_rad: float = 0.5
    reset_on_unpenalize: bool = True
    unpenalized_distance_from_goal_line_mm: float = 1300.0  # re-entry at the penalty mark
    unpenalized_std_mm: float = 300.0
    unpenalized_std_rad: float = 0.2

    def __post_init__(self) -> None:
        for name in ("start_std_mm", "start_std_rad", "quality_zero_std_mm",
                     "quality_zero_std_rad", "association_gate_chi2", "unpenalized_std_mm",
                     "unpenalized_std_rad", "sigma_alpha"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0")
        if self.max_updates_per_cycle < 0:
            raise ValueError("max_updates_per_cycle must be >= 0")


def _upper_cholesky(P: np.ndarray) -> np.ndarray:
    """Upper Cholesky factor U (U.T @ U = P), as filterpy expects; numpy's is cheaper."""
    return np.linalg.cholesky(P).T


def _residual_x(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    y = np.subtract(a, b)
    y[2] = wrap_angle(y[2])
    return y


def _state_add(x: np.ndarray, dx: np.ndarray) -> np.ndarray:
    y = np.add(x, dx)
    y[2] = wrap_angle(y[2])
    return y


def _state_mean(sigmas: np.ndarray, weights: np.ndarray) -> np.ndarray:
    x = np.empty(3)
    x[0] = np.dot(sigmas[:, 0], weights)
    x[1] = np.dot(sigmas[:, 1], weights)
    x[2] = math.atan2(np.dot(np.sin(sigmas[:, 2]), weights), np.dot(np.cos(sigmas[:, 2]), weights))
    return x


def _move(x: np.ndarray, dt: float, delta: tuple[float, float, float]) -> np.ndarray:
    c, s = math.cos(x[2]), math.sin(x[2])
    dx, dy, dtheta = delta
    return np.array([x[0] + c * dx - s * dy, x[1] + s * dx + c * dy, wrap_angle(x[2] + dtheta)])


def _observe(x: np.ndarray, landmark: tuple[float, float]) -> np.ndarray:
    c, s = math.cos(x[2]), math.sin(x[2])
    dx, dy = landmark[0] - x[0], landmark[1] - x[1]
    return np.array([c * dx + s * dy, -s * dx + c * dy])


def _observe_all(x: np.ndarray, landmarks: np.ndarray) -> np.ndarray:
    """Every landmark in the robot frame of pose ``x``, stacked (x0, y0, x1, y1, ...)."""
    c, s = math.cos(x[2]), math.sin(x[2])
    d = landmarks - x[:2]
    out = np.empty(2 * len(landmarks))
    out[0::2] = c * d[:, 0] + s * d[:, 1]
    out[1::2] = -s * d[:, 0] + c * d[:, 1]
    return out


def _covariance(cov: tuple[float, float, float], extra_std: float) -> np.ndarray:
    extra = extra_std * extra_std
    return np.array([[cov[0] + extra, cov[1]], [cov[1], cov[2] + extra]])


class SelfLocator(Module):
    REQUIRES = (Odometry, GoalPostPercepts, LineCrossingPercepts, GameState)
    PROVIDES = (RobotPose,)
    Parameters = SelfLocatorParameters
    DEBUG_OUTPUTS = ("associations",)

    def __init__(self, params: SelfLocatorParameters, context: ModuleContext) -> None:
        super().__init__(params, context)
        field = context.field
        posts = {side: field.goal_post_centres(side) for side in (1, -1)}
        self._goals = [posts[1], posts[-1]]  # each (post, post)
        self._posts = np.array([p for pair in self._goals for p in pair])
        crossings = field.line_crossings()
        self._crossings = {kind: np.array([(x, y) for x, y, k in crossings if k == kind]).reshape(-1, 2)
                           for kind in ("L", "T", "X")}
        points = MerweScaledSigmaPoints(3, alpha=params.sigma_alpha, beta=params.sigma_beta,
                                        kappa=params.sigma_kappa, subtract=_residual_x,
                                        sqrt_method=_upper_cholesky)
        self.ukf = UnscentedKalmanFilter(dim_x=3, dim_z=2, dt=0.0, hx=_observe_all, fx=_move,
                                         points=points, x_mean_fn=_state_mean,
                                         residual_x=_residual_x, state_add=_state_add)
        start = params.start_pose_field or sideline_pose(context.team, context.player, field)
        self.reset(start, params.start_std_mm, params.start_std_rad)
        self._last_odometry: Pose2D | None = None
        self._was_penalized = False
        self._repaired = 0

    def _repair(self) -> None:
        """Make P symmetric positive definite again (eigenvalues floored)."""
        P = (self.ukf.P + self.ukf.P.T) / 2.0
        values, vectors = np.linalg.eigh(P)
        self.ukf.P = (vectors @ np.diag(np.maximum(values, 1e-6)) @ vectors.T
                      + np.diag([1.0, 1.0, 1e-6]))  # mm^2, mm^2, rad^2
        if not np.all(np.isfinite(self.ukf.x)):
            start = self.params.start_pose_field or sideline_pose(self.context.team,
                                                                  self.context.player)
            self.reset(start, self.params.start_std_mm, self.params.start_std_rad)

    def reset(self, pose: Pose2D, std_mm: float, std_rad: float) -> None:
        self.ukf.x = np.array([pose.x_mm, pose.y_mm, wrap_angle(pose.theta_rad)])
        self.ukf.P = np.diag([std_mm ** 2, std_mm ** 2, std_rad ** 2])

    def provide(self, inputs: Inputs) -> RobotPose:
        self._handle_penalty(inputs[GameState])
        measurements = []
        try:
            self._predict(inputs[Odometry].pose_odometry)
            measurements = self._associate(inputs[GoalPostPercepts], inputs[LineCrossingPercepts])
            used = measurements[: self.params.max_updates_per_cycle]
            if used:
                self._update(used)
        except np.linalg.LinAlgError:  # a covariance that lost definiteness: repair, go on
            if not self._repaired:
                log.warning("player %d.%d: self-locator covariance repaired",
                            self.context.team, self.context.player)
            self._repaired += 1
            self._repair()
        if self.debug_requested("associations"):
            self.debug("associations", [(tuple(z), landmark) for z, _, landmark in measurements])
        return self._pose()

    # ----------------------------------------------------------------------- steps
    def _update(self, measurements) -> None:
        """One update with every associated percept stacked (independent noise)."""
        ukf = self.ukf
        count = len(measurements)
        z = np.concatenate([m[0] for m in measurements])
        R = np.zeros((2 * count, 2 * count))
        for i, (_, cov, _) in enumerate(measurements):
            R[2 * i:2 * i + 2, 2 * i:2 * i + 2] = cov
        landmarks = np.array([m[2] for m in measurements])
        # Sigma points around the current estimate (the predict's may be stale after a reset).
        ukf.sigmas_f = ukf.points_fn.sigma_points(ukf.x, ukf.P)
        ukf.update(z, R=R, hx=_observe_all, landmarks=landmarks)
        ukf.x[2] = wrap_angle(ukf.x[2])
        ukf.P = (ukf.P + ukf.P.T) / 2.0

    def _handle_penalty(self, game: GameState) -> None:
        penalized = game.penalized
        if self._was_penalized and not penalized and self.params.reset_on_unpenalize:
            field = self.context.field
            x = -attack_direction(self.context.team) * (
                field.half_length_mm - self.params.unpenalized_distance_from_goal_line_mm)
            side = 1.0 if self.ukf.x[1] >= 0.0 else -1.0
            pose = Pose2D(x, side * field.half_width_mm, -side * math.pi / 2)
            self.reset(pose, self.params.unpenalized_std_mm, self.params.unpenalized_std_rad)
        self._was_penalized = penalized

    def _predict(self, odometry: Pose2D) -> None:
        previous, self._last_odometry = self._last_odometry, odometry
        if previous is None:
            return
        delta = pose_delta(previous, odometry)
        p = self.params
        translation = math.hypot(delta.x_mm, delta.y_mm)
        rotation = abs(delta.theta_rad)
        std_xy = p.process_std_mm + p.odometry_translation_std_fraction * translation
        std_theta = (p.process_std_rad + p.odometry_rotation_std_fraction * rotation
                     + p.odometry_rotation_std_rad_per_mm * translation)
        self.ukf.Q = np.diag([std_xy ** 2, std_xy ** 2, std_theta ** 2])
        self.ukf.predict(delta=(delta.x_mm, delta.y_mm, delta.theta_rad))
        self.ukf.x[2] = wrap_angle(self.ukf.x[2])

    def _associate(self, posts: GoalPostPercepts, crossings: LineCrossingPercepts
                   ) -> list[tuple[np.ndarray, np.ndarray, tuple[float, float]]]:
        """(measurement, covariance, landmark) of every gated percept, nearest first."""
        out = []
        extra = self.params.measurement_extra_std_mm
        for percept in posts.posts:
            candidates = self._posts if percept.side == "unknown" else self._sided_posts(percept.side)
            match = self._nearest(percept.position_robot_mm,
                                  _covariance(percept.covariance_robot_mm2, extra), candidates)
            if match is not None:
                out.append(match)
        for percept in crossings.crossings:
            match = self._nearest(percept.position_robot_mm,
                                  _covariance(percept.covariance_robot_mm2, extra),
                                  self._crossings[percept.kind])
            if match is not None:
                out.append(match)
        out.sort(key=lambda item: item[0][0] ** 2 + item[0][1] ** 2)
        return [(z, R, landmark) for z, R, landmark, _ in out]

    def _sided_posts(self, side: str) -> np.ndarray:
        """The post of each goal that appears on ``side`` seen from the current estimate."""
        chosen = []
        for a, b in self._goals:
            za, zb = _observe(self.ukf.x, a), _observe(self.ukf.x, b)
            a_is_left = wrap_angle(math.atan2(za[1], za[0]) - math.atan2(zb[1], zb[0])) > 0.0
            chosen.append(a if a_is_left == (side == "left") else b)
        return np.array(chosen)

    def _nearest(self, position: tuple[float, float], R: np.ndarray,
                 landmarks: np.ndarray):
        """(z, R, landmark, Mahalanobis distance) of the best gated candidate, or None."""
        x, P = self.ukf.x, self.ukf.P
        c, s = math.cos(x[2]), math.sin(x[2])
        d = landmarks - x[:2]
        ex = c * d[:, 0] + s * d[:, 1]
        ey = -s * d[:, 0] + c * d[:, 1]
        H = np.empty((len(landmarks), 2, 3))
        H[:, 0, 0], H[:, 0, 1], H[:, 0, 2] = -c, -s, ey
        H[:, 1, 0], H[:, 1, 1], H[:, 1, 2] = s, -c, -ex
        S = np.einsum("nij,jk,nlk->nil", H, P, H) + R
        y0, y1 = position[0] - ex, position[1] - ey
        a, b, e = S[:, 0, 0], S[:, 0, 1], S[:, 1, 1]
        distance = (e * y0 * y0 - 2.0 * b * y0 * y1 + a * y1 * y1) / (a * e - b * b)
        best = int(np.argmin(distance))
        if distance[best] > self.params.association_gate_chi2:
            return None
        return (np.array(position), R, tuple(landmarks[best]), float(distance[best]))

    def _pose(self) -> RobotPose:
        x, P = self.ukf.x, self.ukf.P
        std_x, std_y = math.sqrt(max(P[0, 0], 0.0)), math.sqrt(max(P[1, 1], 0.0))
        std_theta = math.sqrt(max(P[2, 2], 0.0))
        p = self.params
        quality = min(1.0 - math.hypot(std_x, std_y) / p.quality_zero_std_mm,
                      1.0 - std_theta / p.quality_zero_std_rad)
        return RobotPose(pose_field=Pose2D(float(x[0]), float(x[1]), float(wrap_angle(x[2]))),
                         std_x_mm=std_x, std_y_mm=std_y, std_theta_rad=std_theta,
                         quality=max(0.0, min(1.0, quality)))
