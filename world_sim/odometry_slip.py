"""Odometry slip of the kinematic world: a body moves a little otherwise than its walk planned.

A kinematic robot is moved by the torso displacement its walking engine planned for the
tick (``MotionOutput.torso_delta_robot``, robot frame) and its odometry integrates the same
plan, so without slip odometry would be perfect. ``OdometrySlip`` perturbs each tick's
planned displacement before it becomes the body's servo velocity:

* a scale error per robot on x, y and the turn, drawn once at start (mean and std each);
* per-tick noise, zero mean: std a fraction of the tick's displacement (translation: of
  its length, on x and on y; turn: of its size), plus an absolute floor while moving
  (a random-walk density, so it does not depend on the tick length);
* a heading drift: an Ornstein-Uhlenbeck yaw rate (stationary std, time constant), drawn
  from its stationary distribution at start, advanced and applied only while moving.

A tick with zero planned displacement passes unchanged and advances nothing: a standing
robot never drifts. Every robot draws from its own generator
``default_rng([seed, team, player, SLIP_STREAM])``, so its slip depends neither on the
order of the robots nor on what the others do. All parameters zero: the exact plan.

Defaults from the articulated DART Nao (docs/benchmarks.md and docs/notes.md, "Motion
engine on the DART Nao"): it walks 0.295 m/s forward for 0.30 asked (x -1.7 %), 0.145
sideways for 0.15 (y -3.3 %), turns 8 % more than planned (the feet slip in yaw) and
drifts 0.04 deg/s in heading walking straight. Spreads between robots (2 % on x and y,
3 % on the turn) and the per-tick noise are chosen, not measured.
"""

from __future__ import annotations

import math

import numpy as np
from msgspec import Struct

from match_runtime.messages import Pose2D

SLIP_STREAM = 0x511B  # the slip's entry in a robot's seed sequence (other streams use other tags)


class OdometrySlipParams(Struct, frozen=True, forbid_unknown_fields=True):
    """How a kinematic body's motion departs from the plan (fractions, robot frame)."""

    x_scale_error_mean: float = -0.017  # forward: 0.295 m/s walked for 0.30 planned
    x_scale_error_std: float = 0.02  # spread between robots
    y_scale_error_mean: float = -0.033  # sideways: 0.145 m/s walked for 0.15 planned
    y_scale_error_std: float = 0.02
    turn_scale_error_mean: float = 0.08  # the feet slip in yaw: 8 % more turn than planned
    turn_scale_error_std: float = 0.03
    step_noise_fraction: float = 0.1  # per-tick noise std / that tick's displacement
    noise_floor_mm_per_sqrt_s: float = 1.0  # translation noise while moving, per axis
    noise_floor_rad_per_sqrt_s: float = 0.001  # turn noise while moving
    heading_drift_std_radps: float = math.radians(0.04)  # stationary std of the drift rate
    heading_drift_time_constant_s: float = 30.0  # correlation time of the drift rate

    def __post_init__(self) -> None:
        for name in self.__struct_fields__:
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ValueError(f"odometry_slip.{name}: {value} must be finite")
            if name.endswith("_mean"):
                if not value > -1.0:
                    raise ValueError(f"odometry_slip.{name}: {value} must be > -1 (the scale stays positive)")
            elif name == "heading_drift_time_constant_s":
                if not value > 0.0:
                    raise ValueError(f"odometry_slip.{name}: {value} must be > 0")
            elif value < 0.0:
                raise ValueError(f"odometry_slip.{name}: {value} must be >= 0")

    @classmethod
    def off(cls) -> OdometrySlipParams:
        """No slip: the body follows the plan exactly."""
        return cls(**{name: 0.0 for name in cls.__struct_fields__ if name != "heading_drift_time_constant_s"})


class OdometrySlip:
    """The slip of one robot: ``perturb`` turns a tick's planned displacement into the
    executed one. Pure apart from its own generator."""

    def __init__(self, params: OdometrySlipParams, seed: int, team: int, player: int) -> None:
        self.params = params
        self._rng = np.random.default_rng([seed, team, player, SLIP_STREAM])
        scale, drift = self._rng.standard_normal(3), self._rng.standard_normal()
        p = params
        self.scale_errors = (p.x_scale_error_mean + p.x_scale_error_std * float(scale[0]),
                             p.y_scale_error_mean + p.y_scale_error_std * float(scale[1]),
                             p.turn_scale_error_mean + p.turn_scale_error_std * float(scale[2]))
        self.drift_rate_radps = p.heading_drift_std_radps * float(drift)

    def perturb(self, delta: Pose2D, tick_s: float) -> Pose2D:
        """The displacement executed over a tick of ``tick_s`` for the planned ``delta``
        (robot frame at the tick's start, mm and rad)."""
        if delta.x_mm == 0.0 and delta.y_mm == 0.0 and delta.theta_rad == 0.0:
            return delta
        p = self.params
        noise = self._rng.standard_normal(4)
        floor_mm2 = p.noise_floor_mm_per_sqrt_s ** 2 * tick_s
        translation_std = math.sqrt((p.step_noise_fraction * math.hypot(delta.x_mm, delta.y_mm)) ** 2 + floor_mm2)
        turn_std = math.sqrt((p.step_noise_fraction * delta.theta_rad) ** 2
                             + p.noise_floor_rad_per_sqrt_s ** 2 * tick_s)
        decay = math.exp(-tick_s / p.heading_drift_time_constant_s)
        self.drift_rate_radps = (decay * self.drift_rate_radps
                                 + math.sqrt(1.0 - decay * decay) * p.heading_drift_std_radps * float(noise[3]))
        ex, ey, eturn = self.scale_errors
        return Pose2D(delta.x_mm * (1.0 + ex) + translation_std * float(noise[0]),
                      delta.y_mm * (1.0 + ey) + translation_std * float(noise[1]),
                      delta.theta_rad * (1.0 + eturn) + turn_std * float(noise[2]) + self.drift_rate_radps * tick_s)
