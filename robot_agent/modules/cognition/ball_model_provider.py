"""BallModelProvider: a Kalman filter of the ball in the robot frame.

State (x, y, vx, vy), robot frame, mm and mm/s. Each cycle: compensate the robot's own
motion (odometry since the last cycle), predict with the rolling deceleration the world
uses (:func:`rolled`: a constant deceleration against the velocity until the ball stops),
then update with the ball percept nearest in Mahalanobis distance. The covariance is
propagated as for constant velocity (the deceleration's Jacobian along the motion), so a
ball at rest keeps some velocity uncertainty and a kick is picked up. A percept that does
not fit (or the first one ever) only becomes the ball once a second percept confirms it
(false positives rarely repeat at one place), so a single false positive neither
creates nor moves the ball.

Referee placements (GameState): entering the Set of a kick-off puts the ball on the
centre spot; entering Ready or the start of a set play forgets the ball unless it is seen
in that frame (the referee placed it elsewhere). Outputs in the field frame via RobotPose,
and for behaviour the ball rolled on by the walk's preview, in the robot frame of
``MotionEngineState.after_preview_robot``, and where it comes to rest.
"""

from __future__ import annotations

import math

import numpy as np
from filterpy.kalman import KalmanFilter
from msgspec import Struct

from match_runtime.messages import Pose2D
from robot_agent.framework import Inputs, Module, ModuleContext
from robot_agent.geometry import pose_delta, to_local, to_parent
from robot_agent.motion_engine import parameters as motion_parameters
from robot_agent.representations import (
    BallModel,
    BallPercepts,
    Cov2,
    FrameInfo,
    GameState,
    MotionEngineState,
    Odometry,
    RobotPose,
    Vec2,
)

# world_sim PhysicsParams.ball_rolling_decel_mmps2 (B-Human's ball model on SPL carpet).
ROLLING_DECEL_MMPS2 = 350.0

_H = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])


def rolled(position: Vec2, velocity: Vec2, dt_s: float, decel_mmps2: float) -> tuple[Vec2, Vec2]:
    """Position and velocity after ``dt_s`` (``math.inf``: at rest) of rolling with a
    constant deceleration against the velocity, which stops the ball."""
    speed = math.hypot(velocity[0], velocity[1])
    if speed == 0.0 or dt_s <= 0.0:
        return position, velocity
    t = min(dt_s, speed / decel_mmps2)
    travel = t - 0.5 * decel_mmps2 * t * t / speed  # displacement / velocity
    scale = max(speed - decel_mmps2 * t, 0.0) / speed
    return ((position[0] + velocity[0] * travel, position[1] + velocity[1] * travel),
            (velocity[0] * scale, velocity[1] * scale))


def rotate_covariance(cov: Cov2, angle_rad: float) -> Cov2:
    """R cov R^T for the rotation by ``angle_rad`` (a covariance into a turned frame)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    xx, xy, yy = cov
    return (c * c * xx - 2.0 * c * s * xy + s * s * yy,
            c * s * (xx - yy) + (c * c - s * s) * xy,
            s * s * xx + 2.0 * c * s * xy + c * c * yy)


def constant_velocity_model(dt_s: float, acceleration_std_mmps2: float
                            ) -> tuple[np.ndarray, np.ndarray]:
    """Transition F and process noise Q (white acceleration) of a state (x, y, vx, vy)."""
    F = np.array([[1.0, 0.0, dt_s, 0.0], [0.0, 1.0, 0.0, dt_s],
                  [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    q = acceleration_std_mmps2 ** 2
    a, b, d = dt_s ** 4 / 4.0 * q, dt_s ** 3 / 2.0 * q, dt_s ** 2 * q
    Q = np.array([[a, 0.0, b, 0.0], [0.0, a, 0.0, b], [b, 0.0, d, 0.0], [0.0, b, 0.0, d]])
    return F, Q


def walk_preview_ms() -> int:
    """The walk's preview time: a request made now takes effect this much later (the
    ZMP/IP controller's preview, N frames of dt)."""
    controller = motion_parameters.load_controller()
    return round(controller.n * controller.dt * 1000.0)


class BallModelParameters(Struct, frozen=True, forbid_unknown_fields=True):
    rolling_decel_mmps2: float = ROLLING_DECEL_MMPS2
    acceleration_std_mmps2: float = 500.0  # process noise (white acceleration)
    initial_velocity_std_mmps: float = 500.0
    association_gate_chi2: float = 13.8  # 2 dof, 99.9 %
    candidate_gate_mm: float = 300.0  # a second percept this close confirms a candidate
    candidate_window_ms: int = 500  # ... within this time
    max_velocity_mmps: float = 5000.0  # estimates beyond are clipped
    lost_after_ms: int = 3000  # BallModel.lost once unseen for longer
    placed_std_mm: float = 50.0  # a ball the referee placed on the centre spot
    preview_ms: int | None = None  # None: the walk's preview (walk_preview_ms)

    def __post_init__(self) -> None:
        for name in self.__struct_fields__:
            value = getattr(self, name)
            if value is not None and value <= 0:
                raise ValueError(f"{name} must be > 0")


class BallModelProvider(Module):
    REQUIRES = (BallPercepts, Odometry, RobotPose, GameState, MotionEngineState, FrameInfo)
    PROVIDES = (BallModel,)
    Parameters = BallModelParameters
    DEBUG_OUTPUTS = ("candidate",)

    def __init__(self, params: BallModelParameters, context: ModuleContext) -> None:
        super().__init__(params, context)
        self.kf = KalmanFilter(dim_x=4, dim_z=2)
        self.kf.H = _H
        self.last_seen_ms = -1
        self.preview_s = (walk_preview_ms() if params.preview_ms is None
                          else params.preview_ms) / 1000.0
        self._last_time_ms: int | None = None
        self._last_odometry: Pose2D | None = None
        self._candidate: tuple[float, float, int] | None = None  # x, y (robot frame), ms
        self._game = GameState()

    def provide(self, inputs: Inputs) -> BallModel:
        now = inputs[FrameInfo].time_ms
        odometry = inputs[Odometry].pose_odometry
        pose = inputs[RobotPose]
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
        self._follow_referee(inputs[GameState], pose, now, seen)
        if self.debug_requested("candidate"):
            self.debug("candidate", self._candidate)
        return self._model(pose.pose_field, inputs[MotionEngineState].after_preview_robot,
                           now, seen)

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
        x = self.kf.x[:, 0]
        (px, py), (vx, vy) = rolled((x[0], x[1]), (x[2], x[3]), dt,
                                    self.params.rolling_decel_mmps2)
        self.kf.x = np.array([[px], [py], [vx], [vy]])
        F, Q = constant_velocity_model(dt, self.params.acceleration_std_mmps2)
        self.kf.P = F @ self.kf.P @ F.T + Q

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
                    self._start(percept.position_robot_mm, _matrix(percept.covariance_robot_mm2),
                                now)
                    return True
        nearest = min(percepts, key=lambda p: math.hypot(*p.position_robot_mm))
        self._candidate = (*nearest.position_robot_mm, now)
        return False

    def _start(self, position_robot_mm: Vec2, covariance: np.ndarray, now: int) -> None:
        """The ball at rest at ``position_robot_mm``, seen ``now``."""
        self.kf.x = np.array([[position_robot_mm[0]], [position_robot_mm[1]], [0.0], [0.0]])
        P = np.zeros((4, 4))
        P[:2, :2] = covariance
        P[2, 2] = P[3, 3] = self.params.initial_velocity_std_mmps ** 2
        self.kf.P = P
        self.last_seen_ms = now
        self._candidate = None

    def _clip_velocity(self) -> None:
        speed = math.hypot(self.kf.x[2, 0], self.kf.x[3, 0])
        limit = self.params.max_velocity_mmps
        if speed > limit:
            self.kf.x[2:, 0] *= limit / speed

    # ----------------------------------------------------------------------- referee
    def _follow_referee(self, game: GameState, pose: RobotPose, now: int, seen: bool) -> None:
        """Kick-off Set: the ball is on the centre spot. Ready or a new set play: the
        referee moved the ball, so the old one is forgotten unless seen this frame."""
        previous, self._game = self._game, game
        if game.state == "set" and previous.state != "set" and game.set_play == "none" \
                and game.game_phase != "penalty_shoot_out":
            self._place_on_centre_spot(pose, now)
        elif not seen and ((game.state == "ready" and previous.state != "ready")
                           or (game.set_play != "none" and game.set_play != previous.set_play)):
            self.last_seen_ms = -1
            self._candidate = None

    def _place_on_centre_spot(self, pose: RobotPose, now: int) -> None:
        """The ball at rest on the centre spot; in the robot frame as uncertain as the
        pose makes it (position spread and heading times distance)."""
        x, y = to_local(pose.pose_field, 0.0, 0.0)
        variance = (self.params.placed_std_mm ** 2 + (pose.std_x_mm ** 2 + pose.std_y_mm ** 2) / 2.0
                    + (math.hypot(x, y) * pose.std_theta_rad) ** 2)
        self._start((x, y), np.eye(2) * variance, now)

    # ----------------------------------------------------------------------- output
    def _model(self, pose: Pose2D, after_preview: Pose2D, now: int, seen: bool) -> BallModel:
        if self.last_seen_ms < 0:
            return BallModel()
        x = self.kf.x[:, 0]
        P = self.kf.P
        position, velocity = (float(x[0]), float(x[1])), (float(x[2]), float(x[3]))
        decel = self.params.rolling_decel_mmps2
        ahead, _ = rolled(position, velocity, self.preview_s, decel)
        rest, _ = rolled(position, velocity, math.inf, decel)
        c, s = math.cos(pose.theta_rad), math.sin(pose.theta_rad)
        cov_robot = (float(P[0, 0]), float(P[0, 1]), float(P[1, 1]))
        age = now - self.last_seen_ms
        return BallModel(position_robot_mm=position, velocity_robot_mmps=velocity,
                         covariance_robot_mm2=cov_robot,
                         position_field_mm=to_parent(pose, *position),
                         velocity_field_mmps=(c * velocity[0] - s * velocity[1],
                                              s * velocity[0] + c * velocity[1]),
                         covariance_field_mm2=rotate_covariance(cov_robot, pose.theta_rad),
                         age_ms=age, seen_this_frame=seen, lost=age > self.params.lost_after_ms,
                         after_preview_robot_mm=to_local(after_preview, *ahead),
                         end_position_field_mm=to_parent(pose, *rest))


def _matrix(cov: Cov2) -> np.ndarray:
    return np.array([[cov[0], cov[1]], [cov[1], cov[2]]])
