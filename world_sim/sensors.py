"""Robot sensor readings for both fidelities, and the kinematic fidelity's sensor synthesis. Pure: no I/O.

What a robot senses each tick is a ``RobotSensorReadings``: its fields are exactly the
optional sensor fields of ``match_runtime.messages.SensorFrame`` (``frame_fields()`` gives
them as SensorFrame keyword arguments). Units and frames as in SensorFrame: rad, m/s^2
(torso frame, +9.81 along z at rest), rad/s (torso frame), kg-force per FSR in the order
front-left, front-right, rear-left, rear-right per foot; joints in ``JOINT_NAMES`` order.

Noise (both fidelities, one block: ``SensorParams``)
-----
Every sensor value is truth + bias + per-robot bias + N(0, std): ``bias`` is configured
(one value or one per axis), the per-robot bias is drawn once per robot from
N(0, ``bias_spread``), the Gaussian is fresh on every read. Joint angles can in addition be
quantized to the encoder resolution; FSR readings are clipped at 0. All draws come from
one seeded ``numpy.random.Generator`` per robot (``PhysicsWorld(..., seed=...)`` spawns
them in robot order). The dynamic fidelity uses the same numbers
(``SensorParams.nao_params()`` -> ``dynamic_robot.NaoSensorParams``).

Kinematic synthesis (``KinematicSensorModel``; a box on a planar joint has no joints, no
IMU and no feet, so the readings are made up from what the body does and what the motion
cycle commanded)
-------------------
* Joint angles: the last commanded ``MotionOutput.joint_targets_rad`` (clamped to the joint
  limits), or, when a command carries none, ``STAND_POSE`` with ``HeadYaw`` /
  ``HeadPitch`` from ``head_yaw_rad`` / ``head_pitch_rad``. Held until the next command
  (an ideal servo that is always at its target).
* Accelerometer: upright, the body's planar acceleration in x and y (robot frame), and +g
  in z. The acceleration is that of the planar joint's velocity low-passed with
  ``acceleration_time_constant_s`` (field frame, turned into the robot frame): the odometry
  slip moves the body with a fresh velocity error every tick (a stand-in for how a walk
  departs from its plan, not a jerk the torso feels), and read raw those steps were 3.5 m/s^2
  rms on a walking robot, which its tilt filter took for 0.03 rad of roll and pitch. Lying (fallen), gravity only: -g times the unit direction the
  robot fell in (robot frame), i.e. (-9.81, 0, 0) on the front, (+9.81, 0, 0) on the back.
* Gyro: upright (0, 0, yaw rate of the body); lying: 0.
* FSR: the robot's weight (``robot_mass_kg`` kg-force) split between the feet by a gait
  clock, then within each foot over its four sensors by the bilinear weights of the
  centre of pressure in the rectangle the sensors span (the same rule as the dynamic
  fidelity's contact forces). The gait clock runs while the executed command moves the
  robot (speed at least ``walk_speed_threshold_mmps`` or turn rate at least
  ``walk_turn_threshold_radps``) with phase p in [0, 1) advancing by tick / ``gait_period_s``
  (one left and one right step, 0.4 s as the walking engine's ``stepDuration``); the share
  on the left foot is 0.5 + 0.5 clip(sin(2 pi p) / sin(pi d / 2), -1, 1) with d the
  ``double_support_ratio``: the lateral CoM swing, with double support (a linear-ish
  hand-over) around p = 0 and 0.5 lasting d of each step and single support in between.
  Standing (or when the robot stops) the phase is 0: equal split. The centre of pressure
  of each foot sits at ``cop_mm`` (left foot frame, mirrored in y for the right; default
  under the ankle) shifted by the ZMP offset of the planar acceleration,
  -(``com_height_m`` / g) a (robot frame), clamped to the sensor rectangle. So the eight
  values always sum to the robot's weight. Lying: 0.
The kinematic readings are not measured: they only have to look plausible to the robot's
software (a fall detector, a support-foot switch, a gyro-aided odometry). The planar
acceleration is the change of the low-passed velocity since the previous reading (the
server reads every tick). Noise is drawn ``NOISE_BATCH`` readings at a time (one numpy
call). Cost: about 25-35 us per ``PhysicsWorld.sensors`` call (2 shared vCPUs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from match_runtime.messages import MotionOutput, Vec3
from world_sim.dynamic_robot import NaoSensorParams, NaoSensors, SensorNoise
from world_sim.nao_model import FSR_LEFT_MM, FSR_RIGHT_MM, JOINT_INDEX, JOINT_NAMES, NAO_JOINTS, STAND_POSE, pose_array

N_JOINTS = len(JOINT_NAMES)
_HEAD_YAW, _HEAD_PITCH = JOINT_INDEX["HeadYaw"], JOINT_INDEX["HeadPitch"]
_LOWER = np.array([j.lower_rad for j in NAO_JOINTS])
_UPPER = np.array([j.upper_rad for j in NAO_JOINTS])
_STAND = np.clip(pose_array(STAND_POSE), _LOWER, _UPPER)
# reading layout of one noise draw: joints, accelerometer, gyro, FSR (left then right)
_J, _A, _G, _F = slice(0, N_JOINTS), slice(N_JOINTS, N_JOINTS + 3), slice(N_JOINTS + 3, N_JOINTS + 6), \
    slice(N_JOINTS + 6, N_JOINTS + 14)
_N_VALUES = N_JOINTS + 14
NOISE_BATCH = 100  # kinematic readings' noise is drawn this many readings at a time


@dataclass(frozen=True)
class RobotSensorReadings:
    """One tick's sensor readings of a robot; the field names are SensorFrame's."""

    joint_angles_rad: list[float]  # JOINT_NAMES order
    accelerometer_mps2: tuple[float, float, float]  # torso frame
    gyro_radps: tuple[float, float, float]  # torso frame
    fsr_left_kg: list[float]  # front-left, front-right, rear-left, rear-right
    fsr_right_kg: list[float]

    def frame_fields(self) -> dict:
        """The readings as ``SensorFrame`` keyword arguments (Vec3 for the IMU)."""
        return {
            "joint_angles_rad": list(self.joint_angles_rad),
            "accelerometer_mps2": Vec3(*self.accelerometer_mps2),
            "gyro_radps": Vec3(*self.gyro_radps),
            "fsr_left_kg": list(self.fsr_left_kg),
            "fsr_right_kg": list(self.fsr_right_kg),
        }

    @property
    def fsr_total_kg(self) -> float:
        return float(sum(self.fsr_left_kg) + sum(self.fsr_right_kg))

    @classmethod
    def from_list(cls, flat: list[float]) -> RobotSensorReadings:
        """From the flat layout (24 joints, 3 acc, 3 gyro, 8 FSR)."""
        return cls(flat[0:N_JOINTS], tuple(flat[_A]), tuple(flat[_G]), flat[N_JOINTS + 6:N_JOINTS + 10],
                   flat[N_JOINTS + 10:N_JOINTS + 14])

    @classmethod
    def from_nao(cls, sensors: NaoSensors) -> RobotSensorReadings:
        """From the dynamic fidelity's ``DynamicNao.sensors()``."""
        return cls([float(v) for v in sensors.joint_angles_rad],
                   tuple(float(v) for v in sensors.accelerometer_mps2),
                   tuple(float(v) for v in sensors.gyro_radps),
                   [float(v) for v in sensors.fsr_left_kg], [float(v) for v in sensors.fsr_right_kg])


def _check_bias(name: str, noise: SensorNoise, n: int) -> None:
    bias = noise.bias
    if isinstance(bias, (int, float)):
        values = [float(bias)]
    else:
        values = [float(v) for v in bias]
        if len(values) not in (1, n):
            raise ValueError(f"{name}.bias: {len(values)} values, expected 1 or {n}")
    if not all(math.isfinite(v) for v in values) or not math.isfinite(noise.std) \
            or not math.isfinite(noise.bias_spread):
        raise ValueError(f"{name}: noise values must be finite")


@dataclass(frozen=True)
class SensorParams:
    """Noise of every sensor (both fidelities) and the kinematic synthesis' model constants.

    Noise: see ``SensorNoise`` (std, bias (one or per-axis), per-robot bias spread); units of
    the sensor (rad, m/s^2, rad/s, kg). The defaults are those of ``NaoSensorParams``.
    """

    joint_angle: SensorNoise = SensorNoise(std=0.001)  # rad
    joint_encoder_resolution_rad: float = 0.0  # 0: no quantization (12-bit encoder: 2 pi / 4096)
    accelerometer: SensorNoise = SensorNoise(std=0.05)  # m/s^2
    gyro: SensorNoise = SensorNoise(std=0.005)  # rad/s
    fsr: SensorNoise = SensorNoise(std=0.01)  # kg per sensor
    # --- kinematic synthesis only
    gait_period_s: float = 0.4  # one left and one right step (walking engine stepDuration)
    double_support_ratio: float = 0.2  # share of a step in double support (doubleSupportRatio)
    com_height_m: float = 0.26  # CoM height for the ZMP shift of the centre of pressure
    cop_mm: tuple[float, float] = (0.0, 0.0)  # CoP of a foot at rest, left foot frame (x, y); mirrored for the right
    walk_speed_threshold_mmps: float = 1.0  # the gait clock runs at this commanded speed or more
    walk_turn_threshold_radps: float = 0.01  # or at this commanded turn rate or more
    acceleration_time_constant_s: float = 0.05  # low-pass of the velocity the accelerometer reads

    def __post_init__(self) -> None:
        _check_bias("joint_angle", self.joint_angle, N_JOINTS)
        _check_bias("accelerometer", self.accelerometer, 3)
        _check_bias("gyro", self.gyro, 3)
        _check_bias("fsr", self.fsr, 8)
        if not (self.joint_encoder_resolution_rad >= 0 and math.isfinite(self.joint_encoder_resolution_rad)):
            raise ValueError("joint_encoder_resolution_rad must be >= 0")
        if not self.gait_period_s > 0:
            raise ValueError("gait_period_s must be > 0")
        if not 0.0 < self.double_support_ratio < 1.0:
            raise ValueError("double_support_ratio must be in (0, 1)")
        if not self.com_height_m > 0:
            raise ValueError("com_height_m must be > 0")
        if len(self.cop_mm) != 2:
            raise ValueError("cop_mm must be (x, y)")
        if self.walk_speed_threshold_mmps < 0 or self.walk_turn_threshold_radps < 0:
            raise ValueError("walk thresholds must be >= 0")
        if not self.acceleration_time_constant_s > 0:
            raise ValueError("acceleration_time_constant_s must be > 0")

    def nao_params(self) -> NaoSensorParams:
        """The same noise for the dynamic fidelity's ``DynamicNao``."""
        return NaoSensorParams(joint_angle=self.joint_angle,
                               joint_encoder_resolution_rad=self.joint_encoder_resolution_rad,
                               accelerometer=self.accelerometer, gyro=self.gyro, fsr=self.fsr)


def _layout(positions_mm) -> tuple[float, float, float, float]:
    """(x_rear, x_front, y_right, y_left) of the rectangle a foot's four sensors span (mm)."""
    xs = [p[0] for p in positions_mm]
    ys = [p[1] for p in positions_mm]
    return (xs[2] + xs[3]) / 2, (xs[0] + xs[1]) / 2, (ys[1] + ys[3]) / 2, (ys[0] + ys[2]) / 2


FSR_LAYOUTS = (_layout(FSR_LEFT_MM), _layout(FSR_RIGHT_MM))


def fsr_split(load_kg: float, cop_x_mm: float, cop_y_mm: float, layout) -> tuple[float, float, float, float]:
    """A foot's load over its four sensors (FL, FR, RL, RR): bilinear weights of the centre
    of pressure in the sensors' rectangle (clamped to it), so the four sum to ``load_kg``."""
    rear, front, right, left = layout
    u = min(max((cop_x_mm - rear) / (front - rear), 0.0), 1.0)  # 1: the front row
    v = min(max((cop_y_mm - right) / (left - right), 0.0), 1.0)  # 1: the left column
    return (load_kg * u * v, load_kg * u * (1.0 - v), load_kg * (1.0 - u) * v, load_kg * (1.0 - u) * (1.0 - v))


def left_share(phase: float, double_support_ratio: float) -> float:
    """Share of the weight on the left foot at gait phase ``phase`` (see the module doc)."""
    swing = math.sin(2.0 * math.pi * phase) / math.sin(math.pi * double_support_ratio / 2.0)
    return 0.5 + 0.5 * min(max(swing, -1.0), 1.0)


def draw_biases(params: SensorParams, rng: np.random.Generator) -> np.ndarray:
    """Configured plus per-robot bias in the flat reading layout (drawn once per robot)."""
    bias = np.zeros(_N_VALUES)
    for part, noise, n in ((_J, params.joint_angle, N_JOINTS), (_A, params.accelerometer, 3),
                           (_G, params.gyro, 3), (_F, params.fsr, 8)):
        bias[part] = np.broadcast_to(np.asarray(noise.bias, dtype=float), (n,)) + rng.normal(0.0, noise.bias_spread, n)
    return bias


def noise_std(params: SensorParams) -> np.ndarray:
    std = np.zeros(_N_VALUES)
    std[_J], std[_A], std[_G], std[_F] = (params.joint_angle.std, params.accelerometer.std, params.gyro.std,
                                          params.fsr.std)
    return std


_LOWER_LIST, _UPPER_LIST, _STAND_LIST = _LOWER.tolist(), _UPPER.tolist(), _STAND.tolist()
_LIMITS = tuple(zip(_LOWER_LIST, _UPPER_LIST))


def joint_truth_from_command(motion: MotionOutput) -> list[float]:
    """Joint angles a command asks for (``JOINT_NAMES`` order): its joint targets clamped to
    the limits, else the stand pose with the command's head yaw and pitch."""
    targets = motion.joint_targets_rad
    if targets is not None:
        if len(targets) != N_JOINTS:
            raise ValueError(f"joint_targets_rad: {len(targets)} values, expected {N_JOINTS} (JOINT_NAMES order)")
        return [lo if v < lo else hi if v > hi else float(v) for v, (lo, hi) in zip(targets, _LIMITS)]
    angles = list(_STAND_LIST)
    angles[_HEAD_YAW] = min(max(float(motion.head_yaw_rad), _LOWER_LIST[_HEAD_YAW]), _UPPER_LIST[_HEAD_YAW])
    angles[_HEAD_PITCH] = min(max(float(motion.head_pitch_rad), _LOWER_LIST[_HEAD_PITCH]), _UPPER_LIST[_HEAD_PITCH])
    return angles


class KinematicSensorModel:
    """Sensor synthesis for one kinematic robot (see the module doc).

    The physics calls ``command`` for every executed motion command and ``advance_gait``
    once per tick; ``observe`` with the body's state when the readings are wanted (the
    planar acceleration is the change of the low-passed velocity since the previous
    observation at an earlier sim time); ``truth``
    and ``read`` then give the readings.
    """

    __slots__ = ("params", "rng", "mass_kg", "gravity", "_bias", "_std", "_joints", "_command", "_phase",
                 "_velocity", "_time_s", "_acceleration", "_yaw_rate", "_lying", "_quantum", "_zmp_mm", "_ds",
                 "_noise")

    def __init__(self, params: SensorParams, rng: np.random.Generator, mass_kg: float,
                 gravity_mps2: float = 9.81) -> None:
        self.params = params
        self.rng = rng
        self.mass_kg = float(mass_kg)
        self.gravity = float(gravity_mps2)
        self._bias = draw_biases(params, rng)
        self._std = noise_std(params)
        self._noise: list[list[float]] = []  # noise rows drawn ahead, next one last
        self._quantum = params.joint_encoder_resolution_rad
        self._zmp_mm = params.com_height_m / self.gravity * 1000.0  # mm of CoP shift per m/s^2
        self._ds = params.double_support_ratio
        self.reset(0.0)

    def reset(self, time_s: float) -> None:
        """At rest at sim time ``time_s`` (teleport): gait clock at 0, joints in the stand pose."""
        self._joints: list[float] = _STAND_LIST
        self._command: MotionOutput | None = None  # not yet turned into joint angles
        self._phase = 0.0
        self._velocity = (0.0, 0.0)  # low-passed, field frame, m/s, at _time_s
        self._time_s = float(time_s)
        self._acceleration = (0.0, 0.0)  # robot frame, m/s^2
        self._yaw_rate = 0.0
        self._lying: tuple[float, float] | None = None

    def command(self, motion: MotionOutput) -> None:
        self._command = motion  # the joint angles are worked out when read

    def advance_gait(self, tick_s: float, walking: bool) -> None:
        """One tick of the gait clock: runs while ``walking``, else back to 0 (equal split)."""
        if walking:
            self._phase = (self._phase + tick_s / self.params.gait_period_s) % 1.0
        else:
            self._phase = 0.0

    def observe(self, time_s: float, vx_mps: float, vy_mps: float, yaw_rate_radps: float, theta_rad: float,
                lying_direction_field: tuple[float, float] | None) -> None:
        """The body's state at sim time ``time_s``: planar velocity (field frame), yaw rate,
        heading, and while the robot is down the unit direction (field frame) it fell in."""
        c, s = math.cos(theta_rad), math.sin(theta_rad)
        elapsed = time_s - self._time_s
        if elapsed > 1e-9:
            share = -math.expm1(-elapsed / self.params.acceleration_time_constant_s)
            ax = share * (vx_mps - self._velocity[0]) / elapsed
            ay = share * (vy_mps - self._velocity[1]) / elapsed
            self._acceleration = (c * ax + s * ay, -s * ax + c * ay)
            self._velocity = (self._velocity[0] + share * (vx_mps - self._velocity[0]),
                              self._velocity[1] + share * (vy_mps - self._velocity[1]))
            self._time_s = float(time_s)
        self._yaw_rate = yaw_rate_radps
        if lying_direction_field is None:
            self._lying = None
        else:
            dx, dy = lying_direction_field
            self._lying = (c * dx + s * dy, -s * dx + c * dy)

    @property
    def gait_phase(self) -> float:
        return self._phase

    def _truth_values(self) -> list[float]:
        """The noiseless readings in the flat layout (24 joints, 3 acc, 3 gyro, 8 FSR)."""
        if self._command is not None:
            self._joints = joint_truth_from_command(self._command)
            self._command = None
        g = self.gravity
        if self._lying is not None:
            dx, dy = self._lying
            return self._joints + [-g * dx, -g * dy, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        ax, ay = self._acceleration
        share = left_share(self._phase, self._ds)
        cop_x = self.params.cop_mm[0] - self._zmp_mm * ax
        cop_y = self.params.cop_mm[1]
        shift_y = -self._zmp_mm * ay
        left = fsr_split(self.mass_kg * share, cop_x, cop_y + shift_y, FSR_LAYOUTS[0])
        right = fsr_split(self.mass_kg * (1.0 - share), cop_x, -cop_y + shift_y, FSR_LAYOUTS[1])
        return self._joints + [ax, ay, g, 0.0, 0.0, self._yaw_rate, *left, *right]

    def truth(self) -> RobotSensorReadings:
        """The noiseless readings of the last tick."""
        return RobotSensorReadings.from_list(self._truth_values())

    def read(self) -> RobotSensorReadings:
        """The last tick's readings with noise (fresh noise on every call)."""
        if not self._noise:
            # bias + std * N(0, 1) for the next NOISE_BATCH readings in one draw (row by row,
            # so the sequence depends on the number of reads only)
            block = self.rng.standard_normal((NOISE_BATCH, _N_VALUES))
            block *= self._std
            block += self._bias
            self._noise = block.tolist()
            self._noise.reverse()
        values = [t + n for t, n in zip(self._truth_values(), self._noise.pop())]
        quantum = self._quantum
        if quantum > 0:
            values[:N_JOINTS] = [round(v / quantum) * quantum for v in values[:N_JOINTS]]
        values[N_JOINTS + 6:] = [v if v > 0.0 else 0.0 for v in values[N_JOINTS + 6:]]
        return RobotSensorReadings.from_list(values)
