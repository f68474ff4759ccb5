"""The articulated Nao H25 (V5/V6) as a DART skeleton built from primitive shapes. Pure: no I/O.

Sources
-------
Link lengths, masses, the given centres of mass, leg and head joint limits, leg torques and
speeds, FSR positions and the IMU offset are the numbers in ``../shared/reference/spl-facts.md``
(Aldebaran documentation / the public BSD-3 ``nao.urdf``). Values that file does not list are
marked ``# approx.`` below: the centres of mass of the small links (neck, pelvis, hip,
ankle, arm links) as in the public ``nao.urdf``; arm joint limits, head and arm torques
and speeds as in the Aldebaran joint tables (rounded). Stall torques are the Aldebaran motor
tables' (H25 V3.2: RE-Max 24 / RE-Max 17 / A-max 12 motors, 8000 / 11900 / 12300 rpm no-load,
59.5 / 15.1 / 1.52 mNm stall) times each joint's gear ratio, without the gear's efficiency;
their no-load speeds are the joint speeds used here (e.g. 130.85:1 gives 6.40 rad/s, 7.78 Nm).

Frames
------
Every link frame is the frame of the joint that moves it; at zero joint angles all link
frames are parallel to the torso frame (x forward, y left, z up), as in ``nao.urdf``.
The torso frame sits on the hip line's centre plus ``HipOffsetZ`` (85 mm) up. The root
joint is a free joint (the torso floats). The sole frame of a foot is the ankle (roll
link) frame moved down by ``FootHeight``; the FSR positions and the foot box's bottom face
lie on it. Link data below is in mm and kg; the skeleton is in m.

Joints
------
24 revolute joints (``JOINT_NAMES``, the order of every joint array): head 2, arms 2 x 5
(no hand open/close: the hand is rigid), legs 2 x 6. The two HipYawPitch joints (axis at
45 deg in the y-z plane, mirrored) are driven by *one* motor on the real robot. The
skeleton keeps both joints (each leg has its own kinematics) and couples them as a
*servo pair*: both are SERVO joints, the servo layer (``dynamic_robot``) commands both with
the same target and keeps them together (both track the common target from the pair's
mean angle, plus a term pulling each towards the mean), and each joint gets half of the
motor's torque limit, so the two limits sum to the one motor's (3.348 Nm rated, 11.97 Nm
stall for the DC-motor servos). Loads on the
two legs in the same sense thus share the motor; what the pair cannot model is one leg's
twist being carried over to the other through the shared shaft.
(DART's bilateral MIMIC coupler constraint was tried first: with a SERVO reference joint
and the coupler in the same LCP, dartpy 6.20 let the pair drift away from its target
under the standing load, so the robot sank and fell.)

Collision shapes: boxes for torso, thighs, tibias and feet, a sphere for the head,
cylinders for upper arms and forearms, a box for each hand. Self-collision is off (the
servo layer enforces the joint limits; DART enforces them too). The foot box spans the
published foot extents from the ankle (front 100, back 50, inner 39, outer 50 mm) and its
bottom face is the sole, so the FSRs lie on the sole. Inertias are those of a solid box
per link (sized like the link) about its centre of mass, with the link's published mass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field as dataclass_field

import dartpy as dart
import numpy as np

MM = 1e-3  # m per mm

# --------------------------------------------------------------------------- published data (mm)
NECK_OFFSET_Z = 126.5
SHOULDER_OFFSET_Y, SHOULDER_OFFSET_Z = 98.0, 100.0
UPPER_ARM_LENGTH, ELBOW_OFFSET_Y = 105.0, 15.0
LOWER_ARM_LENGTH, HAND_OFFSET_X, HAND_OFFSET_Z = 55.95, 57.75, 12.31
HIP_OFFSET_Y, HIP_OFFSET_Z = 50.0, 85.0
THIGH_LENGTH, TIBIA_LENGTH, FOOT_HEIGHT = 100.0, 102.9, 45.19
FOOT_FRONT, FOOT_BACK, FOOT_INNER, FOOT_OUTER = 100.0, 50.0, 39.0, 50.0
IMU_OFFSET_MM = (-8.0, 6.06, 112.0)  # in the torso frame
FOOT_BOX_THICKNESS = 20.0  # the sole plate, up from the sole (not published; a modelling choice)

# FSR positions (x, y) at the sole, left foot, in the order front-left, front-right,
# rear-left, rear-right (LoLA order); the right foot is mirrored in y.
FSR_LEFT_MM = ((70.25, 29.9), (70.25, -23.1), (-30.25, 29.9), (-29.65, -19.1))
FSR_RIGHT_MM = tuple((x, -y) for x, y in FSR_LEFT_MM)
# reordered so the right foot too reads front-left, front-right, rear-left, rear-right
FSR_RIGHT_MM = (FSR_RIGHT_MM[1], FSR_RIGHT_MM[0], FSR_RIGHT_MM[3], FSR_RIGHT_MM[2])

_S2 = math.sqrt(0.5)


@dataclass(frozen=True)
class LinkSpec:
    """A body: mass (kg), centre of mass (mm, link frame), inertia box (mm) and collision shapes.

    ``shapes``: tuples ("box", (sx, sy, sz), (cx, cy, cz)) | ("sphere", r, centre) |
    ("cylinder", (radius, length), centre, axis) with axis "x", "y" or "z" (mm).
    """

    name: str
    mass_kg: float
    com_mm: tuple[float, float, float]
    inertia_box_mm: tuple[float, float, float]
    shapes: tuple = ()


@dataclass(frozen=True)
class JointSpec:
    """A revolute joint moving ``child`` relative to ``parent`` (origin in the parent frame, mm)."""

    name: str
    parent: str
    child: str
    origin_mm: tuple[float, float, float]
    axis: tuple[float, float, float]
    lower_rad: float
    upper_rad: float
    torque_nm: float  # rated (continuous) torque, the nao.urdf effort
    speed_radps: float  # no-load speed
    stall_torque_nm: float  # motor stall torque times the gear ratio (Aldebaran motor tables)


def _mirror(value: tuple[float, float, float]) -> tuple[float, float, float]:
    return (value[0], -value[1], value[2])


def _side_links(side: str) -> list[LinkSpec]:
    """Arm and leg links of one side (``"L"`` or ``"R"``); right = left mirrored in y."""
    s = 1.0 if side == "L" else -1.0

    def m(v):
        return v if s > 0 else _mirror(v)

    foot_y_centre = s * (FOOT_OUTER - FOOT_INNER) / 2  # the outer edge is further out
    foot_box = ("box", (FOOT_FRONT + FOOT_BACK, FOOT_INNER + FOOT_OUTER, FOOT_BOX_THICKNESS),
                ((FOOT_FRONT - FOOT_BACK) / 2, foot_y_centre, -FOOT_HEIGHT + FOOT_BOX_THICKNESS / 2))
    return [
        LinkSpec(f"{side}Shoulder", 0.09304, m((-1.65, -26.63, 0.14)), (40, 40, 40)),  # approx. CoM
        LinkSpec(f"{side}Bicep", 0.15777, m((24.55, 5.63, 3.3)), (90, 50, 50),  # approx. CoM
                 (("cylinder", (25.0, 80.0), m((50.0, 5.0, 0.0)), "x"),)),
        LinkSpec(f"{side}Elbow", 0.06483, m((-27.44, 0.0, -0.14)), (40, 40, 40)),  # approx. CoM
        LinkSpec(f"{side}ForeArm", 0.07761, m((25.56, 2.81, 0.76)), (50, 40, 40),  # approx. CoM
                 (("cylinder", (22.0, 55.0), (28.0, 0.0, 0.0), "x"),)),
        LinkSpec(f"{side}Hand", 0.18533, m((34.34, -0.88, 3.08)), (70, 40, 50),  # approx. CoM
                 (("box", (70.0, 40.0, 50.0), (35.0, 0.0, 0.0)),)),
        LinkSpec(f"{side}Pelvis", 0.06981, m((-7.81, -11.14, 26.61)), (40, 40, 40)),  # approx. CoM
        LinkSpec(f"{side}Hip", 0.14053, m((-15.49, 0.29, -5.15)), (50, 40, 40)),  # approx. CoM
        LinkSpec(f"{side}Thigh", 0.38968, m((1.38, 2.21, -53.73)), (60, 60, 100),
                 (("box", (60.0, 60.0, 80.0), (0.0, 0.0, -50.0)),)),
        LinkSpec(f"{side}Tibia", 0.30142, m((4.53, 2.25, -49.36)), (60, 60, 100),
                 (("box", (60.0, 60.0, 80.0), (0.0, 0.0, -50.0)),)),
        LinkSpec(f"{side}AnklePitch", 0.13416, m((0.45, 0.29, 6.85)), (40, 40, 40)),  # approx. CoM
        LinkSpec(f"{side}Foot", 0.17184, m((25.42, 3.3, -32.39)), (150, 89, 30), (foot_box,)),
    ]


NAO_LINKS: tuple[LinkSpec, ...] = (
    LinkSpec("Torso", 1.04956, (-4.13, 0.0, 43.42), (100, 150, 180),
             (("box", (100.0, 150.0, 180.0), (-10.0, 0.0, 30.0)),)),
    LinkSpec("Neck", 0.07842, (-0.01, 0.0, -27.42), (40, 40, 60)),  # approx. CoM
    LinkSpec("Head", 0.60533, (-1.12, 0.0, 52.58), (120, 130, 120),
             (("sphere", 65.0, (0.0, 0.0, 55.0)),)),
    *_side_links("L"),
    *_side_links("R"),
)


def _side_joints(side: str) -> list[JointSpec]:
    s = 1.0 if side == "L" else -1.0

    def lim(lo, hi):  # roll limits of the left side, mirrored for the right
        return (lo, hi) if s > 0 else (-hi, -lo)

    return [
        # arms: limits approx. (Aldebaran), torque / speed approx. (Aldebaran)
        JointSpec(f"{side}ShoulderPitch", "Torso", f"{side}Shoulder", (0.0, s * SHOULDER_OFFSET_Y, SHOULDER_OFFSET_Z),
                  (0, 1, 0), -2.0857, 2.0857, 1.33, 8.27, 2.27),
        JointSpec(f"{side}ShoulderRoll", f"{side}Shoulder", f"{side}Bicep", (0.0, 0.0, 0.0),
                  (0, 0, 1), *lim(-0.3142, 1.3265), 1.78, 7.19, 2.61),
        JointSpec(f"{side}ElbowYaw", f"{side}Bicep", f"{side}Elbow", (UPPER_ARM_LENGTH, s * ELBOW_OFFSET_Y, 0.0),
                  (1, 0, 0), -2.0857, 2.0857, 1.55, 8.27, 2.27),
        JointSpec(f"{side}ElbowRoll", f"{side}Elbow", f"{side}ForeArm", (0.0, 0.0, 0.0),
                  (0, 0, 1), *lim(-1.5446, -0.0349), 1.53, 7.19, 2.61),
        JointSpec(f"{side}WristYaw", f"{side}ForeArm", f"{side}Hand", (LOWER_ARM_LENGTH, 0.0, 0.0),
                  (1, 0, 0), -1.8238, 1.8238, 0.41, 24.6, 0.76),  # RE-Max 17 at 50.61:1
        # legs (spl-facts)
        JointSpec(f"{side}HipYawPitch", "Torso", f"{side}Pelvis", (0.0, s * HIP_OFFSET_Y, -HIP_OFFSET_Z),
                  (0, _S2, -s * _S2), -1.14529, 0.740718, 3.348, 4.16, 11.97),
        JointSpec(f"{side}HipRoll", f"{side}Pelvis", f"{side}Hip", (0.0, 0.0, 0.0),
                  (1, 0, 0), *lim(-0.379435, 0.79046), 3.348, 4.16, 11.97),
        JointSpec(f"{side}HipPitch", f"{side}Hip", f"{side}Thigh", (0.0, 0.0, 0.0),
                  (0, 1, 0), -1.53589, 0.48398, 3.023, 6.40, 7.78),
        JointSpec(f"{side}KneePitch", f"{side}Thigh", f"{side}Tibia", (0.0, 0.0, -THIGH_LENGTH),
                  (0, 1, 0), -0.0923, 2.11255, 3.023, 6.40, 7.78),
        JointSpec(f"{side}AnklePitch", f"{side}Tibia", f"{side}AnklePitch", (0.0, 0.0, -TIBIA_LENGTH),
                  (0, 1, 0), -1.18944, 0.922581, 3.023, 6.40, 7.78),
        JointSpec(f"{side}AnkleRoll", f"{side}AnklePitch", f"{side}Foot", (0.0, 0.0, 0.0),
                  (1, 0, 0), *lim(-0.397761, 0.768992), 3.348, 4.16, 11.97),
    ]


NAO_JOINTS: tuple[JointSpec, ...] = (
    # head: limits spl-facts; torque / speed approx. (Aldebaran)
    JointSpec("HeadYaw", "Torso", "Neck", (0.0, 0.0, NECK_OFFSET_Z), (0, 0, 1), -2.08567, 2.08567, 1.55, 8.27, 2.27),
    JointSpec("HeadPitch", "Neck", "Head", (0.0, 0.0, 0.0), (0, 1, 0), -0.67195, 0.51487, 1.53, 7.19, 2.61),
    *_side_joints("L"),
    *_side_joints("R"),
)

JOINT_NAMES: tuple[str, ...] = tuple(j.name for j in NAO_JOINTS)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINT_NAMES)}
TOTAL_MASS_KG: float = sum(link.mass_kg for link in NAO_LINKS)

# A stand: knees bent (whole-body CoM 0.264 m and torso origin 0.315 m above the ground), torso upright,
# arms hanging slightly away from the body, feet flat and parallel.
STAND_POSE: dict[str, float] = {
    "HeadYaw": 0.0, "HeadPitch": 0.0,
    "LShoulderPitch": 1.55, "LShoulderRoll": 0.20, "LElbowYaw": -1.20, "LElbowRoll": -0.40, "LWristYaw": 0.0,
    "RShoulderPitch": 1.55, "RShoulderRoll": -0.20, "RElbowYaw": 1.20, "RElbowRoll": 0.40, "RWristYaw": 0.0,
    "LHipYawPitch": 0.0, "LHipRoll": 0.0, "LHipPitch": -0.43, "LKneePitch": 0.86, "LAnklePitch": -0.43,
    "LAnkleRoll": 0.0,
    "RHipYawPitch": 0.0, "RHipRoll": 0.0, "RHipPitch": -0.43, "RKneePitch": 0.86, "RAnklePitch": -0.43,
    "RAnkleRoll": 0.0,
}


def _isometry(translation_m, rotation=None):
    transform = dart.math.Isometry3()
    if rotation is not None:
        transform.set_rotation(rotation)
    transform.set_translation(np.asarray(translation_m, dtype=float))
    return transform


_AXIS_TO_ROTATION = {  # rotates a shape's z axis (DART cylinders) onto the named axis
    "x": dart.math.eulerXYZToMatrix(np.array([0.0, math.pi / 2, 0.0])),
    "y": dart.math.eulerXYZToMatrix(np.array([math.pi / 2, 0.0, 0.0])),
    "z": None,
}


@dataclass
class NaoModel:
    """A built Nao: the skeleton plus the handles the servo and sensor layers need.

    Arrays are in ``JOINT_NAMES`` order. ``dof_index`` is each joint's index in the
    skeleton's generalized coordinates (the free root joint takes 0..5: rotation vector
    and translation of the torso, world frame). ``torque_nm`` is each joint's rated
    torque, the servo limit as built, and ``stall_torque_nm`` its stall torque (both half
    the motor's for the two HipYawPitch joints); ``speed_radps`` is the no-load speed.
    ``shapes``: every collision shape, id(shape) -> the link it belongs to.
    """

    name: str
    skeleton: object
    root_joint: object
    joints: dict[str, object]
    bodies: dict[str, object]
    dof_index: np.ndarray
    lower_rad: np.ndarray
    upper_rad: np.ndarray
    torque_nm: np.ndarray
    speed_radps: np.ndarray
    stall_torque_nm: np.ndarray
    shapes: dict[int, str]
    keep_alive: list = dataclass_field(default_factory=list, repr=False)

    @property
    def torso(self):
        return self.bodies["Torso"]


def _add_shape(body, spec, keep_alive: list, shapes: dict[int, str], link_name: str,
               friction: float, restitution: float) -> None:
    kind = spec[0]
    if kind == "box":
        shape = dart.dynamics.BoxShape(np.asarray(spec[1], dtype=float) * MM)
        rotation = None
    elif kind == "sphere":
        shape = dart.dynamics.SphereShape(spec[1] * MM)
        rotation = None
    elif kind == "cylinder":
        radius, length = spec[1]
        shape = dart.dynamics.CylinderShape(radius * MM, length * MM)
        rotation = _AXIS_TO_ROTATION[spec[3]]
    else:  # pragma: no cover - specs are static
        raise ValueError(f"unknown shape kind {kind!r}")
    node = body.createShapeNode(shape)
    node.createCollisionAspect()
    dynamics = node.createDynamicsAspect()
    dynamics.setFrictionCoeff(friction)
    dynamics.setRestitutionCoeff(restitution)
    node.setRelativeTransform(_isometry(np.asarray(spec[2], dtype=float) * MM, rotation))
    shapes[id(shape)] = link_name
    keep_alive.extend((shape, node))


def build_nao(name: str = "nao", friction: float = 1.0, restitution: float = 0.0,
              joint_damping_nms: float = 0.0) -> NaoModel:
    """Build the articulated Nao H25 as a DART skeleton (not yet added to a world).

    All joints start at 0 with the root at the origin. Every joint is a SERVO joint (DART
    velocity motor) with the joint's torque limit as force limits (each HipYawPitch joint:
    half the shared motor's) and its speed as velocity limits; position limits are
    enforced by DART. Self-collision is off.
    """
    links = {link.name: link for link in NAO_LINKS}
    skeleton = dart.dynamics.Skeleton(name)
    keep_alive: list = [skeleton]
    shapes: dict[int, str] = {}
    bodies: dict[str, object] = {}
    joints: dict[str, object] = {}

    def configure_body(body, link: LinkSpec) -> None:
        body.setName(link.name)
        body.setMass(link.mass_kg)
        body.setLocalCOM(np.asarray(link.com_mm, dtype=float) * MM)
        sx, sy, sz = (v * MM for v in link.inertia_box_mm)
        mass = link.mass_kg
        body.setMomentOfInertia(mass * (sy * sy + sz * sz) / 12, mass * (sx * sx + sz * sz) / 12,
                                mass * (sx * sx + sy * sy) / 12, 0.0, 0.0, 0.0)
        for spec in link.shapes:
            _add_shape(body, spec, keep_alive, shapes, link.name, friction, restitution)
        bodies[link.name] = body
        keep_alive.append(body)

    root_joint, torso = skeleton.createFreeJointAndBodyNodePair(None)
    root_joint.setName("root")
    configure_body(torso, links["Torso"])
    keep_alive.append(root_joint)

    torques, stall_torques = [], []
    for spec in NAO_JOINTS:
        props = dart.dynamics.RevoluteJointProperties()
        props.mName = spec.name
        axis = np.asarray(spec.axis, dtype=float)
        props.mAxis = axis / np.linalg.norm(axis)
        props.mT_ParentBodyToJoint = _isometry(np.asarray(spec.origin_mm, dtype=float) * MM)
        joint, body = skeleton.createRevoluteJointAndBodyNodePair(
            bodies[spec.parent], props, dart.dynamics.BodyNodeProperties())
        configure_body(body, links[spec.child])
        joint.setPositionLowerLimit(0, spec.lower_rad)
        joint.setPositionUpperLimit(0, spec.upper_rad)
        joint.setLimitEnforcement(True)
        joint.setVelocityLowerLimit(0, -spec.speed_radps)
        joint.setVelocityUpperLimit(0, spec.speed_radps)
        joint.setDampingCoefficient(0, joint_damping_nms)
        joint.setActuatorType(dart.dynamics.ActuatorType.SERVO)
        share = 0.5 if spec.name.endswith("HipYawPitch") else 1.0
        torque = spec.torque_nm * share
        joint.setForceLowerLimit(0, -torque)
        joint.setForceUpperLimit(0, torque)
        torques.append(torque)
        stall_torques.append(spec.stall_torque_nm * share)
        joints[spec.name] = joint
        keep_alive.append(joint)
    skeleton.disableSelfCollisionCheck()

    specs = NAO_JOINTS
    return NaoModel(
        name=name, skeleton=skeleton, root_joint=root_joint, joints=joints, bodies=bodies,
        dof_index=np.array([joints[s.name].getIndexInSkeleton(0) for s in specs], dtype=int),
        lower_rad=np.array([s.lower_rad for s in specs]),
        upper_rad=np.array([s.upper_rad for s in specs]),
        torque_nm=np.array(torques),
        speed_radps=np.array([s.speed_radps for s in specs]),
        stall_torque_nm=np.array(stall_torques),
        shapes=shapes, keep_alive=keep_alive)


def pose_array(pose: dict[str, float] | None = None) -> np.ndarray:
    """Joint angles in ``JOINT_NAMES`` order from a name -> rad mapping (missing: 0)."""
    values = np.zeros(len(JOINT_NAMES))
    for name, value in (pose or {}).items():
        try:
            values[JOINT_INDEX[name]] = value
        except KeyError:
            raise KeyError(f"unknown Nao joint {name!r}") from None
    return values
