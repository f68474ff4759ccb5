"""SimpleWalkProvider: a walking-engine stand-in for the kinematic body.

Turns the MotionRequest into a planned torso displacement per motion tick, with speed
limits (an ellipse in x/y, a separate limit when walking backwards, a turn limit) and
acceleration limits per axis. ``walk_to`` brakes so it stops at the target
(v <= sqrt(2 a d)); the target is kept in the robot frame by the robot's own planned
motion between cognition cycles. The planned motion is integrated into Odometry, the
robot's own odometry (as a real Nao integrates its walk). A Dortmund-style ZMP walk will
replace this behind WalkOutput and Odometry.
"""

from __future__ import annotations

import math

from msgspec import Struct

from match_runtime.config import MOTION_TICK_MS
from match_runtime.messages import Pose2D
from robot_agent.framework import Inputs, Module, ModuleContext
from robot_agent.geometry import compose, pose_delta, wrap_angle
from robot_agent.representations import (
    ZERO_POSE,
    FallDownState,
    MotionRequest,
    Odometry,
    Speed2D,
    WalkOutput,
)


class SimpleWalkParameters(Struct, frozen=True, forbid_unknown_fields=True):
    max_forward_mmps: float = 250.0
    max_backward_mmps: float = 150.0
    max_sideways_mmps: float = 150.0
    max_turn_radps: float = 1.5
    max_accel_x_mmps2: float = 600.0  # also the deceleration limit
    max_accel_y_mmps2: float = 400.0
    max_accel_turn_radps2: float = 4.0
    walk_to_gain_per_s: float = 2.0  # walk_to speed <= gain * remaining distance
    turn_to_gain_per_s: float = 3.0
    target_tolerance_mm: float = 15.0  # walk_to: inside both tolerances, the robot stands
    target_tolerance_rad: float = 0.03
    kick_duration_ms: int = 600  # standing still while a kick is executed
    standing_speed_mmps: float = 1.0  # below this (and 0.01 rad/s) a kick may start

    def __post_init__(self) -> None:
        for name in self.__struct_fields__:
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0")


class SimpleWalkProvider(Module):
    REQUIRES = (MotionRequest, FallDownState)
    PROVIDES = (WalkOutput, Odometry)
    Parameters = SimpleWalkParameters
    DEBUG_OUTPUTS = ("target_robot",)

    def __init__(self, params: SimpleWalkParameters, context: ModuleContext) -> None:
        super().__init__(params, context)
        self.dt_s = MOTION_TICK_MS / 1000.0
        self.speed = (0.0, 0.0, 0.0)  # robot frame: mm/s, mm/s, rad/s
        self.odometry = ZERO_POSE
        self._request: MotionRequest | None = None
        self._target: Pose2D | None = None  # walk_to target, robot frame, kept by odometry
        self._kick_until_ms = 0.0
        self._elapsed_ms = 0.0
        self._kick_armed = True

    def provide(self, inputs: Inputs) -> tuple[WalkOutput, Odometry]:
        request = inputs[MotionRequest]
        fallen = inputs[FallDownState].fallen
        if request is not self._request:
            self._request = request
            self._target = request.target_robot if request.kind == "walk_to" else None
        if request.kind != "kick":
            self._kick_armed = True
        self._elapsed_ms += MOTION_TICK_MS

        kick = None
        if fallen:
            self.speed = (0.0, 0.0, 0.0)
        elif self._elapsed_ms < self._kick_until_ms:
            self.speed = (0.0, 0.0, 0.0)
        else:
            wanted = self._wanted_speed(request)
            self.speed = self._accelerate(wanted)
            if (request.kind == "kick" and request.kick is not None and self._kick_armed
                    and self._is_standing()):
                kick = request.kick
                self._kick_armed = False
                self._kick_until_ms = self._elapsed_ms + self.params.kick_duration_ms

        vx, vy, w = self.speed
        dt = self.dt_s
        delta = Pose2D(vx * dt, vy * dt, w * dt)
        self.odometry = compose(self.odometry, delta)
        if self._target is not None:
            self._target = pose_delta(delta, self._target)
            if self.debug_requested("target_robot"):
                self.debug("target_robot", self._target)
        return (WalkOutput(torso_delta_robot=delta, speed_robot=Speed2D(vx, vy, w), kick=kick,
                           standing=self._is_standing()),
                Odometry(pose_odometry=self.odometry))

    # ----------------------------------------------------------------------- planning
    def _wanted_speed(self, request: MotionRequest) -> tuple[float, float, float]:
        if request.kind == "walk_speed":
            s = request.speed_robot
            return self._limit(s.x_mmps, s.y_mmps, s.theta_radps)
        if request.kind == "walk_to" and self._target is not None:
            return self._walk_to(self._target)
        return (0.0, 0.0, 0.0)

    def _walk_to(self, target: Pose2D) -> tuple[float, float, float]:
        p = self.params
        distance = math.hypot(target.x_mm, target.y_mm)
        angle = wrap_angle(target.theta_rad)
        if distance <= p.target_tolerance_mm and abs(angle) <= p.target_tolerance_rad:
            return (0.0, 0.0, 0.0)
        vx = vy = 0.0
        if distance > p.target_tolerance_mm:
            ux, uy = target.x_mm / distance, target.y_mm / distance
            limit = self._speed_limit_along(ux, uy)
            accel = 1.0 / math.hypot(ux / p.max_accel_x_mmps2, uy / p.max_accel_y_mmps2)
            speed = min(limit, math.sqrt(2.0 * accel * distance), p.walk_to_gain_per_s * distance)
            vx, vy = ux * speed, uy * speed
        w = 0.0
        if abs(angle) > p.target_tolerance_rad:
            magnitude = min(p.max_turn_radps, math.sqrt(2.0 * p.max_accel_turn_radps2 * abs(angle)),
                            p.turn_to_gain_per_s * abs(angle))
            w = math.copysign(magnitude, angle)
        return (vx, vy, w)

    def _speed_limit_along(self, ux: float, uy: float) -> float:
        """Largest speed in direction (ux, uy) inside the speed ellipse."""
        p = self.params
        forward = p.max_forward_mmps if ux >= 0.0 else p.max_backward_mmps
        return 1.0 / math.hypot(ux / forward, uy / p.max_sideways_mmps)

    def _limit(self, vx: float, vy: float, w: float) -> tuple[float, float, float]:
        p = self.params
        forward = p.max_forward_mmps if vx >= 0.0 else p.max_backward_mmps
        norm = math.hypot(vx / forward, vy / p.max_sideways_mmps)
        if norm > 1.0:
            vx, vy = vx / norm, vy / norm
        return (vx, vy, max(-p.max_turn_radps, min(p.max_turn_radps, w)))

    def _accelerate(self, wanted: tuple[float, float, float]) -> tuple[float, float, float]:
        p, dt = self.params, self.dt_s
        limits = (p.max_accel_x_mmps2 * dt, p.max_accel_y_mmps2 * dt, p.max_accel_turn_radps2 * dt)
        return tuple(current + max(-step, min(step, goal - current))
                     for current, goal, step in zip(self.speed, wanted, limits))  # type: ignore[return-value]

    def _is_standing(self) -> bool:
        vx, vy, w = self.speed
        return math.hypot(vx, vy) < self.params.standing_speed_mmps and abs(w) < 0.01
