"""Nao leg kinematics: FK geometry, closed-form IK round trips, the shared HipYawPitch,
clamping of unreachable targets, and the centre of mass against an independent model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_agent.motion_engine import kinematics as kin
from robot_agent.motion_engine import nao_model as nao

RNG = np.random.default_rng(20110)
TOL_M = 1e-4  # 0.1 mm


def _sample_legs(side: int, count: int) -> np.ndarray:
    low, high = nao.LEG_MIN[side].copy(), nao.LEG_MAX[side].copy()
    low[3] = 0.0  # the IK solves the bent-knee branch (a hyperextended knee mirrors it)
    return RNG.uniform(low, high, size=(count, 6))


def _rotation_error(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (rad) of the rotation between a and b."""
    cos = (np.trace(a.T @ b) - 1.0) / 2.0
    return float(math.acos(min(1.0, max(-1.0, cos))))


def test_zero_pose_geometry():
    for side, sign in ((nao.LEFT, 1.0), (nao.RIGHT, -1.0)):
        rot, ankle = kin.leg_forward(side, np.zeros(6))
        assert ankle == pytest.approx([0.0, sign * 0.05, -0.085 - 0.100 - 0.1029], abs=1e-12)
        assert rot == pytest.approx(np.eye(3), abs=1e-12)
        assert kin.sole_position(rot, ankle)[2] == pytest.approx(-0.2879 - nao.FOOT_HEIGHT)


def test_hip_yaw_pitch_axis_is_tilted_45_degrees_and_mirrored():
    for side, axis in ((nao.LEFT, (0.0, 1.0, -1.0)), (nao.RIGHT, (0.0, 1.0, 1.0))):
        axis = np.array(axis) / math.sqrt(2.0)
        rot = kin.hip_yaw_pitch_rotation(side, 0.7)
        assert rot @ axis == pytest.approx(axis, abs=1e-12)  # the axis is fixed
        assert _rotation_error(rot, np.eye(3)) == pytest.approx(0.7)
    # One positive HipYawPitch turns both toes inwards (left foot yaws right, right left).
    left = kin.leg_forward(nao.LEFT, [0.3, 0, 0, 0, 0, 0])[0]
    right = kin.leg_forward(nao.RIGHT, [0.3, 0, 0, 0, 0, 0])[0]
    assert math.atan2(left[1, 0], left[0, 0]) < 0.0 < math.atan2(right[1, 0], right[0, 0])


@pytest.mark.parametrize("side", [nao.LEFT, nao.RIGHT])
def test_ik_then_fk_round_trip_over_the_reachable_workspace(side):
    worst_position = worst_rotation = 0.0
    for q in _sample_legs(side, 2000):
        rot, ankle = kin.leg_forward(side, q)
        solved, reachable = kin.leg_inverse(side, rot, ankle)
        assert reachable
        rot2, ankle2 = kin.leg_forward(side, solved)
        worst_position = max(worst_position, float(np.max(np.abs(ankle2 - ankle))))
        worst_rotation = max(worst_rotation, _rotation_error(rot, rot2))
    assert worst_position < TOL_M
    assert worst_rotation < 1e-6


def test_both_legs_with_one_hip_yaw_pitch_round_trip_for_any_support_share():
    for _ in range(500):
        ql = _sample_legs(nao.LEFT, 1)[0]
        qr = _sample_legs(nao.RIGHT, 1)[0]
        qr[0] = ql[0]  # a configuration the robot can have: one motor
        left, right = kin.leg_forward(nao.LEFT, ql), kin.leg_forward(nao.RIGHT, qr)
        sl, sr, reachable = kin.legs_inverse(left, right, float(RNG.uniform()))
        assert reachable and sl[0] == pytest.approx(sr[0], abs=1e-9)
        for side, solved, (rot, ankle) in ((nao.LEFT, sl, left), (nao.RIGHT, sr, right)):
            rot2, ankle2 = kin.leg_forward(side, solved)
            assert np.max(np.abs(ankle2 - ankle)) < TOL_M
            assert _rotation_error(rot, rot2) < 1e-6


def test_support_leg_chooses_the_hip_yaw_pitch_and_the_swing_leg_keeps_position_and_sole():
    """Feet turned unlike one motor can do: the support foot is met exactly, the swing foot
    in position and sole normal (flat), only its yaw follows."""
    flat = kin.rpy(0.0, 0.0, 0.0)
    left = (kin.rot_z(0.25), np.array([0.02, 0.06, -0.26]))
    right = (flat, np.array([-0.03, -0.05, -0.25]))
    ql, qr, reachable = kin.legs_inverse(left, right, left_weight=1.0)
    assert reachable and ql[0] == qr[0]
    rot_l, pos_l = kin.leg_forward(nao.LEFT, ql)
    assert pos_l == pytest.approx(left[1], abs=TOL_M) and _rotation_error(rot_l, left[0]) < 1e-6
    rot_r, pos_r = kin.leg_forward(nao.RIGHT, qr)
    assert pos_r == pytest.approx(right[1], abs=TOL_M)
    assert rot_r[:, 2] == pytest.approx([0.0, 0.0, 1.0], abs=1e-9)  # sole flat


@pytest.mark.parametrize("target", [
    (0.0, 0.05, -0.5),  # far below: beyond the leg's length
    (0.5, 0.5, 0.5),  # above and away
    (0.0, 0.05, -0.085),  # in the hip joint itself
    (math.nan, 0.0, -0.2),
    (math.inf, -math.inf, 0.0),
    (0.0, -0.3, -0.2),  # far across the other leg
])
def test_unreachable_targets_are_clamped_never_nan(target):
    for side in (nao.LEFT, nao.RIGHT):
        q, reachable = kin.leg_inverse(side, kin.rpy(0.3, -2.0, 1.0), np.array(target))
        assert not reachable
        assert np.all(np.isfinite(q))
        assert np.all(q >= nao.LEG_MIN[side]) and np.all(q <= nao.LEG_MAX[side])
        q2, reachable2 = kin.leg_inverse(side, np.eye(3), np.array(target), hip_yaw_pitch=0.2)
        assert not reachable2 and np.all(np.isfinite(q2))
        assert np.all(q2 >= nao.LEG_MIN[side]) and np.all(q2 <= nao.LEG_MAX[side])
    ql, qr, ok = kin.legs_inverse((np.eye(3), np.array(target)), (np.eye(3), np.array(target)))
    assert not ok and np.all(np.isfinite(ql)) and np.all(np.isfinite(qr))


def test_a_target_just_beyond_reach_is_met_as_closely_as_the_leg_allows():
    side = nao.LEFT
    hip = np.array([0.0, 0.05, -0.085])
    target = hip + np.array([0.0, 0.0, -0.25])  # 4.7 cm beyond the straight leg
    q, reachable = kin.leg_inverse(side, np.eye(3), target)
    assert not reachable
    assert q[3] == pytest.approx(0.0, abs=1e-4)  # knee straight
    assert kin.leg_forward(side, q)[1] == pytest.approx(hip + [0.0, 0.0, -0.2029], abs=1e-4)


# --------------------------------------------------------------------------- centre of mass
def _transform(rot: np.ndarray, pos) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = rot
    t[:3, 3] = pos
    return t


def _axis_rotation(axis, angle) -> np.ndarray:
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * k @ k


def _reference_com(q: np.ndarray) -> np.ndarray:
    """An independent URDF-style chain evaluation (4x4 matrices, axis-angle joints)."""
    total = nao.TORSO[0] * np.array(nao.TORSO[1])
    head = [(np.array([0, 0, nao.NECK_OFFSET_Z]), (0, 0, 1), q[0], nao.NECK),
            (np.zeros(3), (0, 1, 0), q[1], nao.HEAD)]
    chains = [head]
    for side, s in ((0, 1.0), (1, -1.0)):
        leg = q[nao.LEG_START[side]:nao.LEG_START[side] + 6]
        origins = [np.array([0, s * 0.05, -0.085]), np.zeros(3), np.zeros(3),
                   np.array([0, 0, -0.1]), np.array([0, 0, -0.1029]), np.zeros(3)]
        axes = [(0, 1, -s), (1, 0, 0), (0, 1, 0), (0, 1, 0), (0, 1, 0), (1, 0, 0)]
        links = [(m, (c[0], s * c[1], c[2])) for m, c in nao.LEG_LINKS]
        chains.append(list(zip(origins, axes, leg, links)))
        arm = q[nao.ARM_START[side]:nao.ARM_START[side] + 5]
        origins = [np.array([0, s * 0.098, 0.1]), np.zeros(3), np.array([0.105, s * 0.015, 0]),
                   np.zeros(3), np.array([0.05595, 0, 0])]
        axes = [(0, 1, 0), (0, 0, 1), (1, 0, 0), (0, 0, 1), (1, 0, 0)]
        links = [(m, (c[0], s * c[1], c[2])) for m, c in nao.ARM_LINKS]
        chains.append(list(zip(origins, axes, arm, links)))
    for chain in chains:
        t = np.eye(4)
        for origin, axis, angle, (mass, com) in chain:
            t = t @ _transform(np.eye(3), origin) @ _transform(_axis_rotation(axis, angle),
                                                               np.zeros(3))
            total = total + mass * (t @ np.array([*com, 1.0]))[:3]
    return total / nao.TOTAL_MASS


def test_total_mass_is_the_nao_h25():
    assert nao.TOTAL_MASS == pytest.approx(5.305, abs=0.01)


def test_center_of_mass_matches_an_independent_chain_model():
    for _ in range(200):
        q = RNG.uniform(nao.JOINT_MIN, nao.JOINT_MAX)
        q[nao.R_LEG] = q[nao.L_LEG]
        assert kin.center_of_mass(q) == pytest.approx(_reference_com(q), abs=1e-9)


def test_center_of_mass_of_a_symmetric_posture_is_on_the_sagittal_plane():
    q = np.zeros(nao.NUM_JOINTS)
    for side, s in ((nao.LEFT, 1.0), (nao.RIGHT, -1.0)):
        leg, arm = nao.LEG_START[side], nao.ARM_START[side]
        q[leg:leg + 6] = (0.1, 0.05 * s, -0.4, 0.8, -0.4, -0.05 * s)
        q[arm:arm + 5] = (1.5, 0.2 * s, -1.4 * s, -0.4 * s, 0.0)
    com = kin.center_of_mass(q)
    assert com[1] == pytest.approx(0.0, abs=1e-12)
    assert -0.06 < com[2] < -0.04  # a little below the torso origin, as for the real Nao
