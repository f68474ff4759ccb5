"""The Nao H25 (V5/V6) model the motion engine computes with: joints, limits, links, masses.

Units are SI (m, rad, kg) everywhere inside the motion engine. Sources: the link lengths,
leg and head limits, masses and the centres of mass of torso, head, thigh, tibia and foot
are the numbers of ``../shared/reference/spl-facts.md``; the centres of mass of the
remaining links and the arm limits are those of the public BSD-3 ``nao.urdf``
(ros-naoqi/nao_robot, V5), which spl-facts names as matching.

Frames (as the URDF): the torso frame has x forward, y left, z up. The left leg hangs at
(0, +HipOffsetY, -HipOffsetZ); its HipYawPitch axis is (0, 1, -1)/sqrt(2) (the right
leg's is (0, 1, 1)/sqrt(2)) and both HipYawPitch joints are one motor (always equal).
The "ankle" frame of a leg sits at the AnkleRoll joint; the sole is FOOT_HEIGHT below it.
Positive pitch turns x towards -z (a positive HipPitch swings the leg backwards).
"""

from __future__ import annotations

import numpy as np

# --------------------------------------------------------------------------- link lengths (m)
NECK_OFFSET_Z = 0.1265
SHOULDER_OFFSET_Y = 0.098
SHOULDER_OFFSET_Z = 0.100
UPPER_ARM_LENGTH = 0.105
ELBOW_OFFSET_Y = 0.015
LOWER_ARM_LENGTH = 0.05595
HAND_OFFSET_X = 0.05775
HAND_OFFSET_Z = 0.01231
HIP_OFFSET_Y = 0.050
HIP_OFFSET_Z = 0.085
THIGH_LENGTH = 0.100
TIBIA_LENGTH = 0.1029
FOOT_HEIGHT = 0.04519

# Foot outline around the ankle's ground projection (m): front, back, inner, outer.
FOOT_FRONT = 0.100
FOOT_BACK = 0.050
FOOT_INNER = 0.039
FOOT_OUTER = 0.050

# FSR positions at the sole (m, ankle frame x/y), both feet in the order front-left,
# front-right, rear-left, rear-right (as SensorFrame.fsr_left_kg / fsr_right_kg); the right
# foot is the left one mirrored in y.
FSR_LEFT = ((0.07025, 0.0299), (0.07025, -0.0231), (-0.03025, 0.0299), (-0.02965, -0.0191))
_MIRRORED = tuple((x, -y) for x, y in FSR_LEFT)
FSR_RIGHT = (_MIRRORED[1], _MIRRORED[0], _MIRRORED[3], _MIRRORED[2])

# --------------------------------------------------------------------------- joints
JOINT_NAMES: tuple[str, ...] = (
    "HeadYaw", "HeadPitch",
    "LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll", "LWristYaw", "LHand",
    "LHipYawPitch", "LHipRoll", "LHipPitch", "LKneePitch", "LAnklePitch", "LAnkleRoll",
    "RHipYawPitch", "RHipRoll", "RHipPitch", "RKneePitch", "RAnklePitch", "RAnkleRoll",
    "RShoulderPitch", "RShoulderRoll", "RElbowYaw", "RElbowRoll", "RWristYaw", "RHand",
)
NUM_JOINTS = len(JOINT_NAMES)
JOINT_INDEX = {name: i for i, name in enumerate(JOINT_NAMES)}
# The 24 joints of SensorFrame.joint_angles_rad and MotionOutput.joint_targets_rad (the
# articulated Nao of world_sim.nao_model: no hands, arm and leg of one side together).
SENSOR_JOINT_NAMES: tuple[str, ...] = (
    "HeadYaw", "HeadPitch",
    "LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll", "LWristYaw",
    "LHipYawPitch", "LHipRoll", "LHipPitch", "LKneePitch", "LAnklePitch", "LAnkleRoll",
    "RShoulderPitch", "RShoulderRoll", "RElbowYaw", "RElbowRoll", "RWristYaw",
    "RHipYawPitch", "RHipRoll", "RHipPitch", "RKneePitch", "RAnklePitch", "RAnkleRoll",
)

HEAD_YAW, HEAD_PITCH = 0, 1
L_ARM = 2  # LShoulderPitch .. LHand: 2..7
L_LEG = 8  # LHipYawPitch .. LAnkleRoll: 8..13
R_LEG = 14  # RHipYawPitch .. RAnkleRoll: 14..19
R_ARM = 20  # RShoulderPitch .. RHand: 20..25
LEFT, RIGHT = 0, 1
LEG_START = (L_LEG, R_LEG)
ARM_START = (L_ARM, R_ARM)
SIDE_SIGN = (1.0, -1.0)  # y mirror of the left (+1) and right (-1) side

_LIMITS = {
    "HeadYaw": (-2.08567, 2.08567), "HeadPitch": (-0.67195, 0.51487),
    "LShoulderPitch": (-2.08567, 2.08567), "LShoulderRoll": (-0.314159, 1.32645),
    "LElbowYaw": (-2.08567, 2.08567), "LElbowRoll": (-1.54462, -0.0349066),
    "LWristYaw": (-1.82387, 1.82387), "LHand": (0.0, 1.0),
    "LHipYawPitch": (-1.14529, 0.740718), "LHipRoll": (-0.379435, 0.79046),
    "LHipPitch": (-1.53589, 0.48398), "LKneePitch": (-0.0923, 2.11255),
    "LAnklePitch": (-1.18944, 0.922581), "LAnkleRoll": (-0.397761, 0.768992),
    "RHipYawPitch": (-1.14529, 0.740718), "RHipRoll": (-0.79046, 0.379435),
    "RHipPitch": (-1.53589, 0.48398), "RKneePitch": (-0.0923, 2.11255),
    "RAnklePitch": (-1.18944, 0.922581), "RAnkleRoll": (-0.768992, 0.397761),
    "RShoulderPitch": (-2.08567, 2.08567), "RShoulderRoll": (-1.32645, 0.314159),
    "RElbowYaw": (-2.08567, 2.08567), "RElbowRoll": (0.0349066, 1.54462),
    "RWristYaw": (-1.82387, 1.82387), "RHand": (0.0, 1.0),
}
JOINT_MIN = np.array([_LIMITS[name][0] for name in JOINT_NAMES])
JOINT_MAX = np.array([_LIMITS[name][1] for name in JOINT_NAMES])
LEG_MIN = (JOINT_MIN[L_LEG:L_LEG + 6].copy(), JOINT_MIN[R_LEG:R_LEG + 6].copy())
LEG_MAX = (JOINT_MAX[L_LEG:L_LEG + 6].copy(), JOINT_MAX[R_LEG:R_LEG + 6].copy())


def from_names(values, names) -> np.ndarray:
    """A 26-angle array (JOINT_NAMES order) from values in another order (e.g. the 24
    joints of world_sim's articulated Nao, without the hands): missing joints are 0."""
    out = np.zeros(NUM_JOINTS)
    for name, value in zip(names, values):
        index = JOINT_INDEX.get(name)
        if index is not None:
            out[index] = value
    return out


def to_names(angles, names) -> list[float]:
    """The 26 angles (JOINT_NAMES order) as a list in the order of ``names``."""
    return [float(angles[JOINT_INDEX[name]]) for name in names]


# --------------------------------------------------------------------------- masses (kg) and CoMs (m, link frame)
TORSO = (1.04956, (-0.00413, 0.0, 0.04342))
NECK = (0.07842, (-0.00001, 0.0, -0.02742))
HEAD = (0.60533, (-0.00112, 0.0, 0.05258))
# Leg links of the left leg (y mirrored for the right): the frame after HipYawPitch,
# HipRoll, HipPitch, KneePitch (at the knee), AnklePitch (at the ankle), AnkleRoll.
LEG_LINKS = (
    (0.06981, (-0.00781, -0.01114, 0.02661)),  # pelvis
    (0.14053, (-0.01549, 0.00029, -0.00515)),  # hip
    (0.38968, (0.00138, 0.00221, -0.05373)),  # thigh
    (0.30142, (0.00453, 0.00225, -0.04936)),  # tibia
    (0.13416, (0.00045, 0.00029, 0.00685)),  # ankle
    (0.17184, (0.02542, 0.0033, -0.03239)),  # foot
)
# Arm links of the left arm (y mirrored for the right): after ShoulderPitch, ShoulderRoll,
# ElbowYaw (at the elbow), ElbowRoll, WristYaw (at the wrist, hand included).
ARM_LINKS = (
    (0.09304, (-0.00165, -0.02663, 0.00014)),  # shoulder
    (0.15777, (0.02455, 0.00563, 0.0033)),  # biceps
    (0.06483, (-0.02744, 0.0, -0.00014)),  # elbow
    (0.07761, (0.02556, 0.00281, 0.00076)),  # forearm
    (0.18533, (0.03434, -0.00088, 0.00308)),  # wrist and hand
)
TOTAL_MASS = (TORSO[0] + NECK[0] + HEAD[0] + 2.0 * sum(m for m, _ in LEG_LINKS)
              + 2.0 * sum(m for m, _ in ARM_LINKS))
