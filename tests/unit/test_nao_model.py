"""The articulated Nao H25 model: joints, limits, masses, centres of mass, feet and FSRs."""

from __future__ import annotations

import math

import dartpy as dart
import numpy as np
import pytest

from world_sim import nao_model as nm
from world_sim.nao_model import JOINT_NAMES, STAND_POSE, build_nao, pose_array

EXPECTED_JOINTS = {
    "HeadYaw", "HeadPitch",
    *(f"{s}{j}" for s in "LR" for j in ("ShoulderPitch", "ShoulderRoll", "ElbowYaw", "ElbowRoll", "WristYaw",
                                        "HipYawPitch", "HipRoll", "HipPitch", "KneePitch", "AnklePitch",
                                        "AnkleRoll")),
}


@pytest.fixture(scope="module")
def model():
    return build_nao("test_nao")


def _set_pose(model, pose: dict[str, float]) -> None:
    positions = np.zeros(model.skeleton.getNumDofs())
    positions[model.dof_index] = pose_array(pose)
    model.skeleton.setPositions(positions)


def _sole(model, side: str) -> np.ndarray:
    frame = model.bodies[f"{side}Foot"].getWorldTransform().matrix()
    return frame[:3, :3] @ np.array([0.0, 0.0, -nm.FOOT_HEIGHT * nm.MM]) + frame[:3, 3]


def test_all_joints_are_revolute_with_published_limits(model):
    assert set(JOINT_NAMES) == EXPECTED_JOINTS and len(JOINT_NAMES) == 24
    assert model.skeleton.getNumDofs() == 6 + 24
    published = {  # spl-facts (left side; right roll limits mirrored)
        "HeadYaw": (-2.08567, 2.08567), "HeadPitch": (-0.67195, 0.51487),
        "LHipYawPitch": (-1.14529, 0.740718), "RHipYawPitch": (-1.14529, 0.740718),
        "LHipRoll": (-0.379435, 0.79046), "RHipRoll": (-0.79046, 0.379435),
        "LHipPitch": (-1.53589, 0.48398), "LKneePitch": (-0.0923, 2.11255),
        "LAnklePitch": (-1.18944, 0.922581),
        "LAnkleRoll": (-0.397761, 0.768992), "RAnkleRoll": (-0.768992, 0.397761),
    }
    for name, (lower, upper) in published.items():
        joint = model.joints[name]
        assert isinstance(joint, dart.dynamics.RevoluteJoint)
        assert joint.getPositionLowerLimit(0) == pytest.approx(lower)
        assert joint.getPositionUpperLimit(0) == pytest.approx(upper)
        assert joint.areLimitsEnforced()
    for name in JOINT_NAMES:
        joint = model.joints[name]
        assert joint.getPositionLowerLimit(0) < joint.getPositionUpperLimit(0)
        assert joint.getActuatorType() == dart.dynamics.ActuatorType.SERVO


def test_leg_torques_and_speeds_follow_spl_facts_and_hip_yaw_pitch_shares_one_motor(model):
    index = nm.JOINT_INDEX
    for side in "LR":
        assert model.speed_radps[index[f"{side}KneePitch"]] == pytest.approx(6.40)
        assert model.torque_nm[index[f"{side}KneePitch"]] == pytest.approx(3.023)
        assert model.torque_nm[index[f"{side}HipRoll"]] == pytest.approx(3.348)
        assert model.speed_radps[index[f"{side}AnkleRoll"]] == pytest.approx(4.16)
        joint = model.joints[f"{side}HipYawPitch"]
        assert joint.getForceUpperLimit(0) == pytest.approx(3.348 / 2)
    # the two halves of the one motor sum to its torque
    assert (model.joints["LHipYawPitch"].getForceUpperLimit(0)
            + model.joints["RHipYawPitch"].getForceUpperLimit(0)) == pytest.approx(3.348)
    # axes at 45 degrees in the y-z plane, mirrored
    left = model.joints["LHipYawPitch"].getAxis()
    right = model.joints["RHipYawPitch"].getAxis()
    assert left == pytest.approx([0.0, math.sqrt(0.5), -math.sqrt(0.5)])
    assert right == pytest.approx([0.0, math.sqrt(0.5), math.sqrt(0.5)])


def test_masses_and_centres_of_mass(model):
    assert model.skeleton.getMass() == pytest.approx(5.305, abs=0.01)
    assert nm.TOTAL_MASS_KG == pytest.approx(model.skeleton.getMass())
    assert model.bodies["Torso"].getMass() == pytest.approx(1.04956)
    assert model.bodies["LThigh"].getMass() == pytest.approx(0.38968)
    assert model.bodies["Torso"].getLocalCOM() == pytest.approx([-0.00413, 0.0, 0.04342])
    assert model.bodies["LFoot"].getLocalCOM() == pytest.approx([0.02542, 0.0033, -0.03239])
    assert model.bodies["RFoot"].getLocalCOM() == pytest.approx([0.02542, -0.0033, -0.03239])
    for body in model.bodies.values():
        assert body.getMass() > 0


def test_zero_pose_link_lengths(model):
    _set_pose(model, {})
    torso = model.bodies["Torso"].getWorldTransform().translation()
    head = model.bodies["Head"].getWorldTransform().translation()
    assert head - torso == pytest.approx([0.0, 0.0, 0.1265])
    shoulder = model.bodies["LShoulder"].getWorldTransform().translation()
    assert shoulder - torso == pytest.approx([0.0, 0.098, 0.100])
    hand = model.bodies["LHand"].getWorldTransform().translation()
    assert hand - shoulder == pytest.approx([0.105 + 0.05595, 0.015, 0.0])
    sole = _sole(model, "L")
    # straight leg: hip 85 mm below the torso, then thigh + tibia + foot height
    assert sole - torso == pytest.approx([0.0, 0.05, -(0.085 + 0.100 + 0.1029 + 0.04519)])
    assert _sole(model, "R") - torso == pytest.approx([0.0, -0.05, -(0.085 + 0.100 + 0.1029 + 0.04519)])


def test_foot_box_spans_the_published_extents_and_the_fsrs_lie_on_the_sole(model):
    _set_pose(model, {})
    for side, fsrs in (("L", nm.FSR_LEFT_MM), ("R", nm.FSR_RIGHT_MM)):
        foot = model.bodies[f"{side}Foot"]
        boxes = [node.getShape() for node in foot.getShapeNodes()
                 if isinstance(node.getShape(), dart.dynamics.BoxShape)]
        assert len(boxes) == 1
        node = foot.getShapeNodes()[0]
        size = boxes[0].getSize() / nm.MM
        centre = node.getRelativeTransform().translation() / nm.MM
        x_min, x_max = centre[0] - size[0] / 2, centre[0] + size[0] / 2
        y_min, y_max = centre[1] - size[1] / 2, centre[1] + size[1] / 2
        bottom = centre[2] - size[2] / 2
        assert (x_min, x_max) == pytest.approx((-50.0, 100.0))
        outer, inner = (y_max, -y_min) if side == "L" else (-y_min, y_max)
        assert (inner, outer) == pytest.approx((39.0, 50.0))
        assert bottom == pytest.approx(-nm.FOOT_HEIGHT)  # the box's bottom face is the sole
        for x, y in fsrs:
            assert x_min < x < x_max and y_min < y < y_max
    # the right foot is the left one mirrored, in the same sensor order
    assert nm.FSR_RIGHT_MM[0] == (70.25, 23.1) and nm.FSR_RIGHT_MM[1] == (70.25, -29.9)


def test_stand_pose_is_within_limits_and_puts_the_com_at_about_0_265_m(model):
    angles = pose_array(STAND_POSE)
    assert np.all(angles >= model.lower_rad) and np.all(angles <= model.upper_rad)
    _set_pose(model, STAND_POSE)
    left, right = _sole(model, "L"), _sole(model, "R")
    assert left[2] == pytest.approx(right[2])
    com = model.skeleton.getCOM()
    assert 0.255 <= com[2] - left[2] <= 0.275
    # over the feet: between heel and toe of the soles, centred sideways
    assert -0.05 < com[0] - left[0] < 0.10
    assert com[1] == pytest.approx(0.0, abs=1e-9)
    # feet flat: the sole frames are parallel to the ground
    frame = model.bodies["LFoot"].getWorldTransform().matrix()
    assert frame[2, 2] == pytest.approx(1.0)


def test_pose_array_rejects_unknown_joints():
    with pytest.raises(KeyError):
        pose_array({"LToe": 0.1})
