"""Physics core of the world server, "dynamic" fidelity: articulated Naos on DART. Pure: no I/O.

Model
-----
* Each robot is the articulated Nao H25 of ``nao_model`` (24 revolute joints on a free
  torso, primitive collision shapes, published masses and centres of mass).
* Servos: every motor joint is a DART SERVO joint (a velocity motor solved inside the
  contact LCP, bounded by the joint's torque limit) driven by a position loop run before
  every substep: ``velocity command = clip(servo_gain_per_s * (target - angle), +-speed)``.
  So a joint reaches its target at most at the joint's published speed, and holds it
  against any load up to its torque limit (beyond that it gives way). The torque limit
  (``servo_torque_model``): ``"dc_motor"`` is a current-limited DC motor's
  torque-speed line, recomputed before every substep from the joint's velocity w: driving
  torque up to ``stall * (1 - |w| / w0)`` in the direction of motion (w0 the no-load
  speed), braking torque up to ``stall`` against it (the default: the real robot's
  motors); ``"rated"`` is the constant rated torque (``nao.urdf``'s effort) both ways, far
  weaker (the model cannot stand up with it). Heating is not modelled. Targets are clamped
  to the joint limits, and DART enforces the position limits as constraints as well.
  A target is held until the next ``set_targets`` (the motion cycle normally sends one per
  10 ms tick). ``set_stiffness`` scales the torque limits, of all joints or per joint (0:
  limp), like the motion engine's joint hardness on a real Nao. Below its limit the
  velocity servo does not give way at all, unlike a real joint's finite-gain position
  loop: a motion that needs compliance (the walk's ankles, which keep the support sole
  flat) has to ask for it with a lower stiffness.
* HipYawPitch: one motor for both legs, modelled as a servo pair (see ``nao_model``): one
  target for both (``LHipYawPitch``'s; ``RHipYawPitch``'s only when the left one is not
  given), both joints driven towards it from the pair's mean angle plus
  ``pair_sync_gain_per_s`` times each joint's distance from the mean, each with half the
  motor torque.
* Physics at ``substep_s`` (1 ms or 2 ms; a 10 ms tick is 10 or 5 substeps).
* Push: ``push`` applies an impulse (N*s, field frame) at the torso's centre of mass,
  spread as a constant force over ``push_duration_s`` (default 10 ms, one tick).
  Measured with the default parameters (1 ms and 2 ms substeps alike; the tests check
  the documented sizes): a standing Nao is knocked over by a horizontal push of
  ``KNOCK_OVER_IMPULSE_NS`` (4 N*s, a 0.75 m/s change of the CoM speed) in any
  direction, fallen flag set 0.29-0.41 s after the push; it stays up after
  ``SAFE_IMPULSE_NS`` (1 N*s) in any direction (it rocks and settles); both hold for the
  DC motors and the rated torques alike. Thresholds found with the rated torques (10 ms
  push): backward (-x) and forward about 2 N*s (a forward fall at 2 N*s takes 1.5 s),
  sideways about 3 N*s.
* Contacts: friction 1.0 on feet and ground, no restitution on the robot. Self-collision
  is off.

Sensors (``DynamicNao.sensors``; truth taken at the end of each tick, fresh noise per call)
-------
* joint angles (rad, ``JOINT_NAMES`` order): angle + bias + N(0, std), optionally quantized
  to the encoder resolution.
* accelerometer (m/s^2, torso frame, at the IMU position ``IMU_OFFSET_MM``): the proper
  acceleration averaged over the tick, (v_end - v_start) / tick - g, so a robot at rest
  reads +9.81 along its z axis. Gyro (rad/s, torso frame): the torso's mean angular
  velocity over the tick, from its turn since the last tick (the velocity at the end of the
  tick alone read 12 % less yaw rate than the turn of a walking robot: the servos get new
  targets every tick, so the body's motion within a tick repeats with the ticks).
  Both: + bias + N(0, std); a per-robot bias drawn once from
  N(0, bias_spread) is added on top of the configured bias.
* FSR (kg, like LoLA; order front-left, front-right, rear-left, rear-right per foot): the
  normal forces of the contacts on each foot's sole, each contact shared among the four
  sensors by bilinear weights of its position in the rectangle the sensors span (points
  outside are clamped to it), averaged over all substeps of the tick, in kgf (N / 9.81);
  + noise, clipped at 0. Standing, the eight values sum to the robot's mass. The average:
  a real FSR is read once per 10 ms and its resistance (and the board's filter) smooths
  the load over that time, while DART's contact forces hop between the sole's corners from
  one substep to the next (the last substep alone gave a ZMP about 85 mm RMS off in a walk).
* fallen: the torso's z axis tilted more than ``fallen_tilt_rad`` from vertical sets the
  flag; it clears when the tilt is back under ``upright_tilt_rad`` (hysteresis) or on
  ``reset_standing``. Not noisy (it is the world's verdict, like the kinematic mode's).
All noise comes from one seeded ``numpy.random.Generator`` per robot.

Per-tick use (``DynamicWorld``): ``set_targets`` for each robot, ``step(tick_s)``, then
``sensors``/``robot_truths``. The robots can live in a DART world owned by someone else
(``DynamicWorld(..., world=w, add_ground=False)``), whose own substep loop then calls
``before_substep()`` / ``world.step(False)`` / ``after_substep()`` and, once per tick,
``end_tick(tick_s)``.

Units: SI inside (m, kg, s, rad); ``Pose2D`` at the interface is mm and rad (messages.py).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field as dataclass_field

import dartpy as dart
import numpy as np

from match_runtime.messages import Pose2D, RobotTruth
from world_sim.nao_model import (FOOT_HEIGHT, FSR_LEFT_MM, FSR_RIGHT_MM, IMU_OFFSET_MM, JOINT_INDEX, JOINT_NAMES,
                                 MM, STAND_POSE, NaoModel, build_nao, pose_array)

MM_PER_M = 1000.0
KNOCK_OVER_IMPULSE_NS = 4.0  # horizontal push at the torso CoM that fells a standing Nao (any direction)
SAFE_IMPULSE_NS = 1.0  # horizontal push a standing Nao survives (any direction)
FSR_NEWTON_PER_KG = 9.81  # FSRs read kilogram-force
RobotKey = tuple[int, int]

COLLISION_DETECTORS = {
    "fcl": "FCLCollisionDetector",
    "dart": "DARTCollisionDetector",
    "bullet": "BulletCollisionDetector",
    "ode": "OdeCollisionDetector",
}

_L_HYP, _R_HYP = JOINT_INDEX["LHipYawPitch"], JOINT_INDEX["RHipYawPitch"]
_FEET = ("LFoot", "RFoot")


@dataclass(frozen=True)
class SensorNoise:
    """Additive noise of one sensor: reading = truth + bias + per-robot bias + N(0, std).

    ``bias`` is a float or one value per axis; ``bias_spread`` is the standard deviation of
    a per-robot (per-axis) bias drawn once when the robot is built.
    """

    std: float = 0.0
    bias: float | tuple[float, ...] = 0.0
    bias_spread: float = 0.0

    def __post_init__(self) -> None:
        if self.std < 0 or self.bias_spread < 0:
            raise ValueError("noise std and bias_spread must be >= 0")


@dataclass(frozen=True)
class NaoSensorParams:
    joint_angle: SensorNoise = SensorNoise(std=0.001)  # rad
    joint_encoder_resolution_rad: float = 0.0  # 0: no quantization (a 12-bit encoder: 2 pi / 4096)
    accelerometer: SensorNoise = SensorNoise(std=0.05)  # m/s^2
    gyro: SensorNoise = SensorNoise(std=0.005)  # rad/s
    fsr: SensorNoise = SensorNoise(std=0.01)  # kg per sensor


SERVO_TORQUE_MODELS = ("dc_motor", "rated")


@dataclass(frozen=True)
class DynamicParams:
    """Every tunable of the dynamic world (units in the names)."""

    substep_s: float = 0.001  # 1 ms or 2 ms
    gravity_mps2: float = 9.81
    collision_detector: str = "fcl"
    servo_gain_per_s: float = 50.0  # position loop: velocity command = gain * error (then clipped)
    servo_torque_model: str = "dc_motor"  # "dc_motor" | "rated" (see the module doc)
    pair_sync_gain_per_s: float = 50.0  # pulls the two HipYawPitch joints towards their mean
    robot_friction: float = 1.0
    robot_restitution: float = 0.0
    joint_damping_nms: float = 0.0  # viscous damping in every joint (Nm per rad/s)
    ground_friction: float = 1.0
    ground_size_m: float = 30.0  # DynamicWorld's own ground: a square box, top face z = 0
    ground_thickness_m: float = 0.1
    fallen_tilt_rad: float = 0.8  # fallen flag set above this torso tilt (about 46 deg)
    upright_tilt_rad: float = 0.5  # and cleared below this one
    push_duration_s: float = 0.01  # an impulse is spread over this time
    stand_clearance_m: float = 0.0002  # reset_standing puts the soles this far above the ground
    fsr_sole_tolerance_m: float = 0.005  # contacts at most this far above the sole press on the FSRs
    sensors: NaoSensorParams = dataclass_field(default_factory=NaoSensorParams)

    def __post_init__(self) -> None:
        if not 0 < self.substep_s <= 0.01:
            raise ValueError(f"substep_s {self.substep_s} must be in (0, 0.01]")
        if self.collision_detector not in COLLISION_DETECTORS:
            raise ValueError(f"collision_detector {self.collision_detector!r} is not one of "
                             f"{sorted(COLLISION_DETECTORS)}")
        if not self.upright_tilt_rad < self.fallen_tilt_rad:
            raise ValueError("upright_tilt_rad must be below fallen_tilt_rad")
        if self.servo_torque_model not in SERVO_TORQUE_MODELS:
            raise ValueError(f"servo_torque_model {self.servo_torque_model!r} is not one of "
                             f"{list(SERVO_TORQUE_MODELS)}")
        if self.servo_gain_per_s * self.substep_s >= 1.0:
            raise ValueError("servo_gain_per_s * substep_s must be < 1 (stable position loop)")


@dataclass(frozen=True)
class NaoSensors:
    """One tick's sensor readings of a robot (see the module doc for each)."""

    joint_angles_rad: np.ndarray  # JOINT_NAMES order
    accelerometer_mps2: np.ndarray  # (3,) torso frame
    gyro_radps: np.ndarray  # (3,) torso frame
    fsr_left_kg: np.ndarray  # (4,) front-left, front-right, rear-left, rear-right
    fsr_right_kg: np.ndarray  # (4,)
    fallen: bool

    def joint_angle(self, name: str) -> float:
        return float(self.joint_angles_rad[JOINT_INDEX[name]])

    def joint_angles(self) -> dict[str, float]:
        return {name: float(v) for name, v in zip(JOINT_NAMES, self.joint_angles_rad)}

    @property
    def fsr_total_kg(self) -> float:
        return float(self.fsr_left_kg.sum() + self.fsr_right_kg.sum())


def _fsr_layout(positions_mm) -> tuple[float, float, float, float]:
    """(x_rear, x_front, y_right, y_left) of the rectangle the four sensors span (m)."""
    xs = [p[0] * MM for p in positions_mm]
    ys = [p[1] * MM for p in positions_mm]
    front = (xs[0] + xs[1]) / 2
    rear = (xs[2] + xs[3]) / 2
    left = (ys[0] + ys[2]) / 2
    right = (ys[1] + ys[3]) / 2
    return rear, front, right, left


def _rotation_from_vector(wx: float, wy: float, wz: float) -> np.ndarray:
    """Rotation matrix of a rotation vector (the free joint's first three coordinates)."""
    theta = math.sqrt(wx * wx + wy * wy + wz * wz)
    if theta < 1e-12:
        return np.array([[1.0, -wz, wy], [wz, 1.0, -wx], [-wy, wx, 1.0]])
    x, y, z = wx / theta, wy / theta, wz / theta
    c, s = math.cos(theta), math.sin(theta)
    t = 1.0 - c
    return np.array([[c + x * x * t, x * y * t - z * s, x * z * t + y * s],
                     [y * x * t + z * s, c + y * y * t, y * z * t - x * s],
                     [z * x * t - y * s, z * y * t + x * s, c + z * z * t]])


def _rotation_vector(rotation: np.ndarray) -> np.ndarray:
    """The rotation vector (axis * angle) of a rotation matrix: the free joint's coordinates."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rotation.tolist()
    cos_theta = min(max((r00 + r11 + r22 - 1.0) / 2.0, -1.0), 1.0)
    theta = math.acos(cos_theta)
    if theta < 1e-9:
        return np.zeros(3)
    if theta > math.pi - 1e-6:  # half turn: the axis from the symmetric part
        axis = np.sqrt(np.maximum((np.diag(rotation) + 1.0) / 2.0, 0.0))
        k = int(np.argmax(axis))
        axis = (rotation[:, k] + np.eye(3)[:, k]) / (2.0 * axis[k])
        return axis / np.linalg.norm(axis) * theta
    scale = theta / (2.0 * math.sin(theta))
    return np.array([(r21 - r12) * scale, (r02 - r20) * scale, (r10 - r01) * scale])


class DynamicNao:
    """One articulated Nao in a DART world: servos, pushes, sensors."""

    def __init__(self, world, name: str, params: DynamicParams | None = None,
                 rng: np.random.Generator | None = None) -> None:
        self.params = p = params if params is not None else DynamicParams()
        self.name = name
        self.model: NaoModel = build_nao(name, friction=p.robot_friction, restitution=p.robot_restitution,
                                         joint_damping_nms=p.joint_damping_nms)
        self.skeleton = self.model.skeleton
        self.torso = self.model.torso
        self._world = world
        world.addSkeleton(self.skeleton)
        self.rng = rng if rng is not None else np.random.default_rng(0)

        m = self.model
        self._dofs = m.dof_index
        n_dofs = self.skeleton.getNumDofs()
        self._n_dofs = n_dofs
        # The position loop runs on full generalized-coordinate vectors: the root entries
        # have speed 0, so their command is always 0 (the root joint is unactuated).
        self._speed_full = np.zeros(n_dofs)
        self._speed_full[self._dofs] = m.speed_radps
        self._target_full = np.zeros(n_dofs)
        self._commands = np.zeros(n_dofs)
        self._hyp_dofs = (int(self._dofs[_L_HYP]), int(self._dofs[_R_HYP]))
        self._rated_full = np.full(n_dofs, np.inf)  # the rated torques; root entries unbounded
        self._rated_full[self._dofs] = m.torque_nm
        # the DC motor's torque-speed line on full generalized-coordinate vectors; the root
        # entries stay unbounded (the root joint is unactuated)
        self._dc_motor = p.servo_torque_model == "dc_motor"
        self._stall_full = np.zeros(n_dofs)
        self._stall_full[self._dofs] = m.stall_torque_nm
        self._inv_no_load_full = np.zeros(n_dofs)
        self._inv_no_load_full[self._dofs] = 1.0 / m.speed_radps
        self._unbounded = np.ones(n_dofs, dtype=bool)
        self._unbounded[self._dofs] = False
        self._force_upper = np.zeros(n_dofs)
        self._force_lower = np.zeros(n_dofs)
        self._target = pose_array(STAND_POSE)
        self._stiffness = np.ones(len(JOINT_NAMES))  # JOINT_NAMES order
        self._stiffness_full = np.ones(n_dofs)  # on generalized coordinates (root entries stay 1)

        self._imu_offset = np.asarray(IMU_OFFSET_MM, dtype=float) * MM
        self._feet = (m.bodies["LFoot"], m.bodies["RFoot"])
        self._sole_offset = np.array([0.0, 0.0, -FOOT_HEIGHT * MM])
        self._fsr_layouts = (_fsr_layout(FSR_LEFT_MM), _fsr_layout(FSR_RIGHT_MM))
        self._gravity = np.array([0.0, 0.0, -p.gravity_mps2])

        s = p.sensors
        self._bias = {
            "joint": np.broadcast_to(np.asarray(s.joint_angle.bias, dtype=float), (len(JOINT_NAMES),))
            + self.rng.normal(0.0, s.joint_angle.bias_spread, len(JOINT_NAMES)),
            "acc": np.broadcast_to(np.asarray(s.accelerometer.bias, dtype=float), (3,))
            + self.rng.normal(0.0, s.accelerometer.bias_spread, 3),
            "gyro": np.broadcast_to(np.asarray(s.gyro.bias, dtype=float), (3,))
            + self.rng.normal(0.0, s.gyro.bias_spread, 3),
            "fsr": np.broadcast_to(np.asarray(s.fsr.bias, dtype=float), (8,))
            + self.rng.normal(0.0, s.fsr.bias_spread, 8),
        }

        self._push_force: np.ndarray | None = None
        self._push_substeps = 0
        # truth at the end of the last tick
        self._imu_velocity = np.zeros(3)
        # torso -> world at the end of the last tick (the gyro's turn starts there)
        self._imu_rotation = _rotation_from_vector(*self.skeleton.getPositions()[0:3])
        self._acc = np.array([0.0, 0.0, p.gravity_mps2])
        self._gyro = np.zeros(3)
        self._fsr = np.zeros(8)
        self._fallen = False
        self.reset_standing(Pose2D(0.0, 0.0, 0.0))

    # ------------------------------------------------------------------ commands
    def set_targets(self, targets: dict[str, float]) -> None:
        """Servo targets (joint name -> rad), clamped to the joint limits; others keep theirs.

        The HipYawPitch pair has one target: ``LHipYawPitch`` if given, else ``RHipYawPitch``.
        """
        for joint_name, value in targets.items():
            try:
                index = JOINT_INDEX[joint_name]
            except KeyError:
                raise KeyError(f"unknown Nao joint {joint_name!r}") from None
            self._target[index] = float(value)
        hyp = targets.get("LHipYawPitch", targets.get("RHipYawPitch"))
        if hyp is not None:
            self._target[_L_HYP] = self._target[_R_HYP] = float(hyp)
        np.clip(self._target, self.model.lower_rad, self.model.upper_rad, out=self._target)
        self._target_full[self._dofs] = self._target

    def targets(self) -> dict[str, float]:
        return {joint_name: float(v) for joint_name, v in zip(JOINT_NAMES, self._target)}

    def set_stiffness(self, stiffness) -> None:
        """Scale the servos' torque limits by stiffness in [0, 1] (0: limp): one value for
        every joint, a mapping joint name -> value (the joints not named keep theirs), or
        one value per joint in ``JOINT_NAMES`` order. The HipYawPitch pair is one motor:
        ``LHipYawPitch``'s value (``RHipYawPitch``'s when the left one is not named)
        applies to both."""
        if isinstance(stiffness, Mapping):
            for joint_name, value in stiffness.items():
                try:
                    self._stiffness[JOINT_INDEX[joint_name]] = float(value)
                except KeyError:
                    raise KeyError(f"unknown Nao joint {joint_name!r}") from None
            hyp = stiffness.get("LHipYawPitch", stiffness.get("RHipYawPitch"))
            if hyp is not None:
                self._stiffness[_L_HYP] = self._stiffness[_R_HYP] = float(hyp)
        elif np.ndim(stiffness) == 0:
            self._stiffness[:] = float(stiffness)
        else:
            values = np.asarray(stiffness, dtype=float)
            if values.shape != self._stiffness.shape:
                raise ValueError(f"stiffness: {values.size} values, expected {len(JOINT_NAMES)} "
                                 f"(JOINT_NAMES order)")
            self._stiffness[:] = values
            self._stiffness[_R_HYP] = self._stiffness[_L_HYP]
        np.clip(self._stiffness, 0.0, 1.0, out=self._stiffness)
        self._stiffness_full[self._dofs] = self._stiffness
        if self._dc_motor:
            return  # applied with the torque-speed line before every substep
        limit = self._rated_full * self._stiffness_full
        self.skeleton.setForceUpperLimits(limit)
        self.skeleton.setForceLowerLimits(-limit)

    @property
    def stiffness(self) -> np.ndarray:
        """The servos' stiffness (``JOINT_NAMES`` order)."""
        return self._stiffness.copy()

    def push(self, impulse_ns, duration_s: float | None = None) -> None:
        """Push the torso at its centre of mass with ``impulse_ns`` (N*s, field frame, 3 values).

        The impulse is spread as a constant force over ``duration_s`` (default
        ``params.push_duration_s``, rounded to whole substeps, at least one) from the next
        substep on. A new push replaces one still in progress.
        """
        impulse = np.asarray(impulse_ns, dtype=float).reshape(3)
        duration = self.params.push_duration_s if duration_s is None else float(duration_s)
        substeps = max(1, round(duration / self.params.substep_s))
        self._push_force = impulse / (substeps * self.params.substep_s)
        self._push_substeps = substeps

    def reset_standing(self, pose: Pose2D, joint_angles: dict[str, float] | None = None) -> None:
        """Teleport: the robot stands at ``pose`` (field frame, mm / rad) in the given joint
        angles (``STAND_POSE`` for the joints not given), soles just above the ground, at
        rest; the servo targets become these angles and the fallen flag clears."""
        angles = self._pose_angles(joint_angles)
        positions = np.zeros(self._n_dofs)
        positions[2] = pose.theta_rad  # rotation vector about z
        positions[self._dofs] = angles
        self.skeleton.setPositions(positions)
        lowest = min(self._sole_point_world(foot)[2] for foot in self._feet)
        self._teleport(positions, angles, pose, lowest, fallen=False)

    def reset_lying(self, pose: Pose2D, face_down: bool, joint_angles: dict[str, float] | None = None) -> None:
        """Teleport: the robot lies on its front (``face_down``) or its back, head towards
        ``pose.theta_rad``, torso above ``pose`` (field frame, mm / rad), in the given joint
        angles (``STAND_POSE`` for the others), its lowest point just above the ground, at
        rest; the servo targets become these angles and the fallen flag is set."""
        angles = self._pose_angles(joint_angles)
        # torso z (up) along the heading, torso x (front) down when face down, up otherwise
        c, s = math.cos(pose.theta_rad), math.sin(pose.theta_rad)
        front = np.array([0.0, 0.0, -1.0 if face_down else 1.0])
        up = np.array([c, s, 0.0])
        rotation = np.column_stack((front, np.cross(up, front), up))
        positions = np.zeros(self._n_dofs)
        positions[0:3] = _rotation_vector(rotation)
        positions[self._dofs] = angles
        self.skeleton.setPositions(positions)
        self._teleport(positions, angles, pose, self._lowest_point_z(), fallen=True)

    def _pose_angles(self, joint_angles: dict[str, float] | None) -> np.ndarray:
        angles = pose_array({**STAND_POSE, **(joint_angles or {})})
        if joint_angles and "LHipYawPitch" not in joint_angles and "RHipYawPitch" in joint_angles:
            angles[_L_HYP] = angles[_R_HYP]
        angles[_R_HYP] = angles[_L_HYP]
        return np.clip(angles, self.model.lower_rad, self.model.upper_rad)

    def _lowest_point_z(self) -> float:
        """The lowest corner of any collision shape's bounding box (world z, m)."""
        lowest = math.inf
        corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)
        for b in range(self.skeleton.getNumBodyNodes()):
            body = self.skeleton.getBodyNode(b)
            for n in range(body.getNumShapeNodes()):
                node = body.getShapeNode(n)
                box = node.getShape().getBoundingBox()
                low, high = np.asarray(box.getMin()), np.asarray(box.getMax())
                frame = node.getWorldTransform().matrix()
                points = (low + corners * (high - low)) @ frame[:3, :3].T + frame[:3, 3]
                lowest = min(lowest, float(points[:, 2].min()))
        return lowest

    def _teleport(self, positions: np.ndarray, angles: np.ndarray, pose: Pose2D, lowest_m: float,
                  fallen: bool) -> None:
        """Move the posed skeleton over ``pose`` with its lowest point ``lowest_m`` lifted to
        the clearance, at rest, servo targets the angles; sensors reset."""
        p = self.params
        skeleton = self.skeleton
        positions[3:6] = (pose.x_mm / MM_PER_M, pose.y_mm / MM_PER_M,
                          positions[5] + p.stand_clearance_m - lowest_m)
        skeleton.setPositions(positions)
        skeleton.setVelocities(np.zeros(self._n_dofs))
        skeleton.setAccelerations(np.zeros(self._n_dofs))
        self._commands[:] = 0.0
        skeleton.setCommands(self._commands)
        self.torso.clearExternalForces()
        self._push_force, self._push_substeps = None, 0
        self._target = angles.copy()
        self._target_full[self._dofs] = angles
        self._imu_velocity = np.zeros(3)
        self._imu_rotation = _rotation_from_vector(*positions[0:3])
        self._acc = -self._gravity @ self._imu_rotation  # at rest: -g, torso frame
        self._gyro = np.zeros(3)
        self._fsr = np.zeros(8)
        self._fsr_sum_n = np.zeros(8)  # the substeps' forces since the last end_tick
        self._fsr_substeps = 0
        self._fallen = fallen

    # ------------------------------------------------------------------ stepping hooks
    def before_substep(self) -> None:
        """Servo commands from the position loop, and the push force if one is active."""
        q = self.skeleton.getPositions()
        command = self._commands
        np.subtract(self._target_full, q, out=command)
        # the HipYawPitch pair: both track the common target from the pair's mean angle
        il, ir = self._hyp_dofs
        mean = 0.5 * (q[il] + q[ir])
        command[il] = command[ir] = self._target_full[il] - mean
        command *= self.params.servo_gain_per_s
        speed = self._speed_full
        np.minimum(command, speed, out=command)
        np.maximum(command, -speed, out=command)
        sync = self.params.pair_sync_gain_per_s
        command[il] += sync * (mean - q[il])
        command[ir] += sync * (mean - q[ir])
        self.skeleton.setCommands(command)
        if self._dc_motor:
            self._apply_motor_limits()
        if self._push_substeps > 0:
            self.torso.addExtForce(self._push_force, self.torso.getLocalCOM(), False, True)

    def _apply_motor_limits(self) -> None:
        """Torque limits of the DC motors at the joints' present velocities (module doc)."""
        ratio = self.skeleton.getVelocities() * self._inv_no_load_full  # w / w0
        scale = self._stall_full * self._stiffness_full
        upper, lower = self._force_upper, self._force_lower
        # positive torque drives a joint moving forwards (less with speed) and brakes one
        # moving backwards (the full stall torque); negative torque the other way round
        np.clip(1.0 - ratio, 0.0, 1.0, out=upper)
        upper *= scale
        np.clip(1.0 + ratio, 0.0, 1.0, out=lower)
        lower *= -scale
        upper[self._unbounded] = np.inf
        lower[self._unbounded] = -np.inf
        self.skeleton.setForceUpperLimits(upper)
        self.skeleton.setForceLowerLimits(lower)

    def after_substep(self) -> None:
        if self._push_substeps > 0:
            self.torso.clearExternalForces()  # world.step(False) keeps external forces
            self._push_substeps -= 1
            if self._push_substeps == 0:
                self._push_force = None

    def add_foot_contacts(self, foot_contacts: tuple[list, list]) -> None:
        """One substep's sole contacts for the FSRs: per foot (left, right) a list of
        (contact point in the world frame (3,), normal force in N); an empty list is a foot
        in the air (it counts in the tick's average)."""
        ceiling = self.params.fsr_sole_tolerance_m - FOOT_HEIGHT * MM  # sole height in the foot frame
        fsr = self._fsr_sum_n
        for side, contacts in enumerate(foot_contacts):
            if not contacts:
                continue
            (r00, r01, r02, t0), (r10, r11, r12, t1), (r20, r21, r22, t2), _ = \
                self._feet[side].getWorldTransform().matrix().tolist()
            rear, front, right, left = self._fsr_layouts[side]
            base = 4 * side
            for point, force in contacts:
                # the point in the foot frame: R^T (p - t)
                dx, dy, dz = point[0] - t0, point[1] - t1, point[2] - t2
                if r02 * dx + r12 * dy + r22 * dz > ceiling:
                    continue  # on the top or the sides of the foot, not pressing on the sole
                x = r00 * dx + r10 * dy + r20 * dz
                y = r01 * dx + r11 * dy + r21 * dz
                u = min(max((x - rear) / (front - rear), 0.0), 1.0)  # 1: the front row
                v = min(max((y - right) / (left - right), 0.0), 1.0)  # 1: the left column
                fsr[base] += force * u * v
                fsr[base + 1] += force * u * (1.0 - v)
                fsr[base + 2] += force * (1.0 - u) * v
                fsr[base + 3] += force * (1.0 - u) * (1.0 - v)
        self._fsr_substeps += 1

    def end_tick(self, tick_s: float) -> None:
        """Take the tick's sensor truth (the FSRs: the mean of the substeps given to
        ``add_foot_contacts`` since the last call)."""
        skeleton = self.skeleton
        positions = skeleton.getPositions()
        velocities = skeleton.getVelocities()
        rotation = _rotation_from_vector(positions[0], positions[1], positions[2])
        omega = velocities[0:3]  # the free joint's velocities are in world coordinates
        rx, ry, rz = rotation @ self._imu_offset
        wx, wy, wz = omega
        velocity = velocities[3:6] + np.array([wy * rz - wz * ry, wz * rx - wx * rz, wx * ry - wy * rx])
        acceleration = (velocity - self._imu_velocity) / tick_s
        self._imu_velocity = velocity
        self._acc = (acceleration - self._gravity) @ rotation  # world -> torso frame: R^T a
        # the mean rate over the tick, torso frame: R_start^T R_end = exp([w] tick)
        self._gyro = _rotation_vector(self._imu_rotation.T @ rotation) / tick_s
        self._imu_rotation = rotation

        self._fsr = self._fsr_sum_n / (max(self._fsr_substeps, 1) * FSR_NEWTON_PER_KG)
        self._fsr_sum_n = np.zeros(8)
        self._fsr_substeps = 0

        tilt = math.acos(min(max(rotation[2, 2], -1.0), 1.0))
        if self._fallen:
            self._fallen = tilt > self.params.upright_tilt_rad
        else:
            self._fallen = tilt > self.params.fallen_tilt_rad

    # ------------------------------------------------------------------ state
    def torso_rotation(self) -> np.ndarray:
        """The torso's orientation (rotation matrix, torso frame -> field frame)."""
        return _rotation_from_vector(*self.skeleton.getPositions()[0:3])

    def _sole_point_world(self, foot) -> np.ndarray:
        frame = foot.getWorldTransform().matrix()
        return frame[:3, :3] @ self._sole_offset + frame[:3, 3]

    def sole_points_world(self) -> tuple[np.ndarray, np.ndarray]:
        """Centres of the left and right sole frames (the ankle projected onto the sole), m."""
        return self._sole_point_world(self._feet[0]), self._sole_point_world(self._feet[1])

    @property
    def fallen(self) -> bool:
        return self._fallen

    def torso_height_m(self) -> float:
        """Height of the torso frame's origin above z = 0 (the ground)."""
        return float(self.skeleton.getPositions()[5])

    def torso_tilt_rad(self) -> float:
        """Angle between the torso's z axis and the vertical."""
        return math.acos(min(max(self.torso_rotation()[2, 2], -1.0), 1.0))

    def pose(self) -> Pose2D:
        """Torso position on the ground and heading of its x axis (field frame, mm / rad)."""
        positions = self.skeleton.getPositions()
        rotation = _rotation_from_vector(positions[0], positions[1], positions[2])
        return Pose2D(float(positions[3] * MM_PER_M), float(positions[4] * MM_PER_M),
                      math.atan2(rotation[1, 0], rotation[0, 0]))

    def joint_angles_true(self) -> np.ndarray:
        return self.skeleton.getPositions()[self._dofs]

    def truth(self) -> NaoSensors:
        """The noiseless sensor values of the last tick (joint angles: now)."""
        return NaoSensors(self.joint_angles_true(), self._acc.copy(), self._gyro.copy(),
                          self._fsr[:4].copy(), self._fsr[4:].copy(), self._fallen)

    def sensors(self) -> NaoSensors:
        """The last tick's sensor readings with noise (fresh noise on every call)."""
        s, rng, bias = self.params.sensors, self.rng, self._bias
        joints = self.joint_angles_true() + bias["joint"] + rng.normal(0.0, s.joint_angle.std, len(JOINT_NAMES))
        if s.joint_encoder_resolution_rad > 0:
            joints = np.round(joints / s.joint_encoder_resolution_rad) * s.joint_encoder_resolution_rad
        acc = self._acc + bias["acc"] + rng.normal(0.0, s.accelerometer.std, 3)
        gyro = self._gyro + bias["gyro"] + rng.normal(0.0, s.gyro.std, 3)
        fsr = np.maximum(self._fsr + bias["fsr"] + rng.normal(0.0, s.fsr.std, 8), 0.0)
        return NaoSensors(joints, acc, gyro, fsr[:4], fsr[4:], self._fallen)


@dataclass(frozen=True)
class DynamicStepResult:
    """Robot pairs in contact in the tick's last substep ((a, b), a < b)."""

    robot_contacts: list[tuple[RobotKey, RobotKey]]


class DynamicWorld:
    """Articulated Naos (and by default a flat ground, top face z = 0), stepped per motion tick.

    ``world``: an existing DART world to put the robots into (its time step must be
    ``params.substep_s``; the server's static goals and ball can live there), else a new
    one is made with the params' gravity and collision detector. ``self.world`` is the DART
    world either way. Robot noise generators are spawned from ``seed`` in ``robots`` order.

    ``step`` is the whole tick. A caller running its own substep loop (to look at every
    substep's contacts, say) does per tick: ``before_substep()``, ``world.step(False)``,
    ``after_substep()`` for every substep, then ``end_tick(tick_s)``.
    """

    def __init__(self, robots, params: DynamicParams | None = None, seed: int = 0,
                 add_ground: bool = True, world=None) -> None:
        self.params = p = params if params is not None else DynamicParams()
        if world is None:
            world = dart.simulation.World()
            world.setTimeStep(p.substep_s)
            world.setGravity(np.array([0.0, 0.0, -p.gravity_mps2]))
            world.setNumSimulationThreads(1)
            world.setCollisionDetector(getattr(dart.collision, COLLISION_DETECTORS[p.collision_detector])())
            deactivation = world.getDeactivationOptions()
            deactivation.mEnabled = False  # no sleeping bodies
            world.setDeactivationOptions(deactivation)
        elif abs(world.getTimeStep() - p.substep_s) > 1e-12:
            raise ValueError(f"the world's time step {world.getTimeStep()} is not substep_s {p.substep_s}")
        self.world = world
        self._keep_alive: list[object] = []
        if add_ground:
            self._build_ground()

        keys = [(int(team), int(player)) for team, player in robots]
        if len(set(keys)) != len(keys):
            raise ValueError("a robot is listed twice")
        self._naos: dict[RobotKey, DynamicNao] = {}
        # id(shape) -> (robot key, link name, foot: 0 left, 1 right, -1 not a foot)
        self._shape_owner: dict[int, tuple[RobotKey, str, int]] = {}
        for key, child_seed in zip(keys, np.random.SeedSequence(seed).spawn(len(keys))):
            nao = DynamicNao(world, f"nao_{key[0]}_{key[1]}", p, np.random.default_rng(child_seed))
            self._naos[key] = nao
            for shape_id, link in nao.model.shapes.items():
                self._shape_owner[shape_id] = (key, link, _FEET.index(link) if link in _FEET else -1)
        for index, key in enumerate(keys):  # until placed: a row along y = 0, 0.5 m apart
            self._naos[key].reset_standing(Pose2D((index - (len(keys) - 1) / 2) * 500.0, 0.0, 0.0))
        self._naos_list = list(self._naos.values())
        self._substeps_per_tick: dict[float, int] = {}
        self._robot_pairs: set[tuple[RobotKey, RobotKey]] = set()  # of the last substep

    def _build_ground(self) -> None:
        p = self.params
        skeleton = dart.dynamics.Skeleton("ground")
        joint, body = skeleton.createWeldJointAndBodyNodePair(None)
        shape = dart.dynamics.BoxShape(np.array([p.ground_size_m, p.ground_size_m, p.ground_thickness_m]))
        node = body.createShapeNode(shape)
        node.createCollisionAspect()
        dynamics = node.createDynamicsAspect()
        dynamics.setFrictionCoeff(p.ground_friction)
        dynamics.setRestitutionCoeff(0.0)
        transform = dart.math.Isometry3()
        transform.set_translation(np.array([0.0, 0.0, -p.ground_thickness_m / 2]))
        node.setRelativeTransform(transform)
        skeleton.setMobile(False)
        self.world.addSkeleton(skeleton)
        self._keep_alive.extend((skeleton, joint, body, shape, node))

    # ------------------------------------------------------------------ access
    def robot(self, key: RobotKey) -> DynamicNao:
        try:
            return self._naos[(int(key[0]), int(key[1]))]
        except KeyError:
            raise KeyError(f"no robot {key[0]}.{key[1]} in this world") from None

    def robot_keys(self) -> list[RobotKey]:
        return list(self._naos)

    def shape_owner(self, shape) -> tuple[RobotKey, str] | None:
        """(robot key, link name) of a collision shape (``contact.collisionObjectN.getShape()``),
        None when it is not a robot's."""
        owner = self._shape_owner.get(id(shape))
        return None if owner is None else (owner[0], owner[1])

    def set_targets(self, key: RobotKey, targets: dict[str, float]) -> None:
        self.robot(key).set_targets(targets)

    def push(self, key: RobotKey, impulse_ns, duration_s: float | None = None) -> None:
        self.robot(key).push(impulse_ns, duration_s)

    def reset_standing(self, key: RobotKey, pose: Pose2D, joint_angles: dict[str, float] | None = None) -> None:
        self.robot(key).reset_standing(pose, joint_angles)

    def reset_lying(self, key: RobotKey, pose: Pose2D, face_down: bool,
                    joint_angles: dict[str, float] | None = None) -> None:
        self.robot(key).reset_lying(pose, face_down, joint_angles)

    def sensors(self, key: RobotKey) -> NaoSensors:
        return self.robot(key).sensors()

    def robot_truths(self, active: dict[RobotKey, bool] | None = None) -> list[RobotTruth]:
        """Ground truth of every robot, in construction order (``active``: as in PhysicsWorld)."""
        active = active or {}
        return [RobotTruth(team=key[0], player=key[1], pose_field=nao.pose(),
                           torso_height_m=nao.torso_height_m(), fallen=nao.fallen,
                           active=bool(active.get(key, True)))
                for key, nao in self._naos.items()]

    @property
    def time_s(self) -> float:
        return float(self.world.getTime())

    # ------------------------------------------------------------------ stepping
    def before_substep(self) -> None:
        for nao in self._naos_list:
            nao.before_substep()

    def after_substep(self) -> None:
        """Ends pushes, hands every robot the substep's sole contacts (FSRs), keeps the
        robot-robot pairs for ``end_tick``."""
        for nao in self._naos_list:
            if nao._push_substeps:
                nao.after_substep()
        self._robot_pairs = self._scan_contacts()

    def _scan_contacts(self) -> set[tuple[RobotKey, RobotKey]]:
        """The last substep's contacts: sole contacts to each robot, robot pairs returned."""
        feet: dict[RobotKey, tuple[list, list]] = {key: ([], []) for key in self._naos}
        pairs: set[tuple[RobotKey, RobotKey]] = set()
        owners = self._shape_owner
        for contact in self.world.getLastCollisionResult().getContacts():
            a = owners.get(id(contact.collisionObject1.getShape()))
            b = owners.get(id(contact.collisionObject2.getShape()))
            if a is None and b is None:
                continue
            if a is not None and b is not None and a[0] != b[0]:
                pairs.add((a[0], b[0]) if a[0] < b[0] else (b[0], a[0]))
            for owner in (a, b):
                if owner is not None and owner[2] >= 0:
                    fx, fy, fz = contact.force.tolist()
                    nx, ny, nz = contact.normal.tolist()
                    magnitude = abs(fx * nx + fy * ny + fz * nz)
                    feet[owner[0]][owner[2]].append((contact.point.tolist(), magnitude))
        for key, nao in self._naos.items():
            nao.add_foot_contacts(feet[key])
        return pairs

    def step(self, tick_s: float = 0.01) -> DynamicStepResult:
        """Advance one motion tick (a whole number of substeps); sensors then hold its end."""
        substeps = self._substeps_per_tick.get(tick_s)
        if substeps is None:
            substeps = round(tick_s / self.params.substep_s)
            if substeps < 1 or abs(substeps * self.params.substep_s - tick_s) > 1e-9:
                raise ValueError(f"tick_s {tick_s} is not a positive multiple of substep_s "
                                 f"{self.params.substep_s}")
            self._substeps_per_tick[tick_s] = substeps
        naos = self._naos_list
        world = self.world
        for _ in range(substeps):
            for nao in naos:
                nao.before_substep()
            world.step(False)  # False: keep the servo commands set above
            self.after_substep()
        return self.end_tick(tick_s)

    def end_tick(self, tick_s: float) -> DynamicStepResult:
        """Sensor truth of every robot (FSRs: the mean over the tick's substeps); the robot
        pairs in contact in the last substep."""
        for nao in self._naos_list:
            nao.end_tick(tick_s)
        return DynamicStepResult(sorted(self._robot_pairs))
