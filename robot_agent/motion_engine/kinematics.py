"""Nao leg kinematics: forward kinematics, closed-form inverse kinematics, centre of mass.

Everything is expressed in the torso frame (see ``nao_model``), in metres and radians. A
pose is a pair ``(R, p)``: a 3x3 rotation and a position, given as numpy arrays or nested
sequences; results are numpy arrays. (The arithmetic inside runs on plain floats: for 3x3
matrices that is several times faster than numpy in CPython, and the motion cycle runs
this every 10 ms.)

Closed-form leg inverse kinematics with the shared 45-degree HipYawPitch
----------------------------------------------------------------------------
Rotating the hip frame by 45 degrees about x turns the tilted HipYawPitch axis into a pure
z axis. In that rotated hip frame the leg is

    Rz(-s q0) Rx(q1 - s pi/4) Ry(q2) Tz(-thigh) Ry(q3) Tz(-tibia) Ry(q4) Rx(q5)

(s = +1 left, -1 right): three hip axes meeting in one point, a knee, a two-axis ankle.
So the hip's position seen from the ankle fixes the knee (q3, law of cosines), the ankle
roll (q5) and the ankle pitch (q4); what is left of the target rotation is Rz Rx Ry and
gives q0, q1, q2. Of the two ankle branches the one inside the joint limits is taken.

Both legs share one HipYawPitch motor. :func:`legs_inverse` solves each leg fully, mixes
the two HipYawPitch values by a weight (the support share of the left leg: 1 in left
single support, so the support leg gets its exact solution) and solves both legs again
with that value fixed: hip roll, hip pitch and knee then place the ankle exactly and the
ankle joints align the sole normal; only the foot yaw of a leg that did not choose q0 can
differ from its target.

Unreachable targets are clamped, never NaN: a hip-ankle distance beyond the leg's reach
is shortened to it, every inverse trigonometric argument is clipped and the angles are
clipped to the joint limits. The ``reachable`` flag says whether any of that was needed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from robot_agent.motion_engine import nao_model as nao

Mat = tuple[float, float, float, float, float, float, float, float, float]  # row-major
Vec = tuple[float, float, float]

_L1 = nao.THIGH_LENGTH
_L2 = nao.TIBIA_LENGTH
_MAX_REACH = _L1 + _L2
_MIN_REACH = abs(_L1 - _L2) + 1e-6
_HIP: tuple[Vec, Vec] = ((0.0, nao.HIP_OFFSET_Y, -nao.HIP_OFFSET_Z),
                         (0.0, -nao.HIP_OFFSET_Y, -nao.HIP_OFFSET_Z))
_SIGN = nao.SIDE_SIGN
_S45 = math.sqrt(0.5)
_LOW = tuple(tuple(float(v) for v in nao.LEG_MIN[side]) for side in (0, 1))
_HIGH = tuple(tuple(float(v) for v in nao.LEG_MAX[side]) for side in (0, 1))
_IDENTITY: Mat = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


# --------------------------------------------------------------------------- 3x3 float algebra
def _mm(a: Mat, b: Mat) -> Mat:
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = a
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = b
    return (a0 * b0 + a1 * b3 + a2 * b6, a0 * b1 + a1 * b4 + a2 * b7, a0 * b2 + a1 * b5 + a2 * b8,
            a3 * b0 + a4 * b3 + a5 * b6, a3 * b1 + a4 * b4 + a5 * b7, a3 * b2 + a4 * b5 + a5 * b8,
            a6 * b0 + a7 * b3 + a8 * b6, a6 * b1 + a7 * b4 + a8 * b7, a6 * b2 + a7 * b5 + a8 * b8)


def _mtm(a: Mat, b: Mat) -> Mat:
    """a^T b."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = a
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = b
    return (a0 * b0 + a3 * b3 + a6 * b6, a0 * b1 + a3 * b4 + a6 * b7, a0 * b2 + a3 * b5 + a6 * b8,
            a1 * b0 + a4 * b3 + a7 * b6, a1 * b1 + a4 * b4 + a7 * b7, a1 * b2 + a4 * b5 + a7 * b8,
            a2 * b0 + a5 * b3 + a8 * b6, a2 * b1 + a5 * b4 + a8 * b7, a2 * b2 + a5 * b5 + a8 * b8)


def _mv(a: Mat, v: Vec) -> Vec:
    x, y, z = v
    return (a[0] * x + a[1] * y + a[2] * z, a[3] * x + a[4] * y + a[5] * z,
            a[6] * x + a[7] * y + a[8] * z)


def _mtv(a: Mat, v: Vec) -> Vec:
    x, y, z = v
    return (a[0] * x + a[3] * y + a[6] * z, a[1] * x + a[4] * y + a[7] * z,
            a[2] * x + a[5] * y + a[8] * z)


def _post_x(m: Mat, angle: float) -> Mat:
    """m @ Rx(angle)."""
    c, s = math.cos(angle), math.sin(angle)
    return (m[0], m[1] * c + m[2] * s, m[2] * c - m[1] * s,
            m[3], m[4] * c + m[5] * s, m[5] * c - m[4] * s,
            m[6], m[7] * c + m[8] * s, m[8] * c - m[7] * s)


def _post_y(m: Mat, angle: float) -> Mat:
    """m @ Ry(angle)."""
    c, s = math.cos(angle), math.sin(angle)
    return (m[0] * c - m[2] * s, m[1], m[0] * s + m[2] * c,
            m[3] * c - m[5] * s, m[4], m[3] * s + m[5] * c,
            m[6] * c - m[8] * s, m[7], m[6] * s + m[8] * c)


def _post_z(m: Mat, angle: float) -> Mat:
    """m @ Rz(angle)."""
    c, s = math.cos(angle), math.sin(angle)
    return (m[0] * c + m[1] * s, m[1] * c - m[0] * s, m[2],
            m[3] * c + m[4] * s, m[4] * c - m[3] * s, m[5],
            m[6] * c + m[7] * s, m[7] * c - m[6] * s, m[8])


def _rx(angle: float) -> Mat:
    return _post_x(_IDENTITY, angle)


def _rz(angle: float) -> Mat:
    return _post_z(_IDENTITY, angle)


def _axis_rotation(kx: float, ky: float, kz: float, angle: float) -> Mat:
    """Rotation by ``angle`` about the unit axis k (Rodrigues)."""
    c, s = math.cos(angle), math.sin(angle)
    t = 1.0 - c
    return (c + kx * kx * t, kx * ky * t - kz * s, kx * kz * t + ky * s,
            ky * kx * t + kz * s, c + ky * ky * t, ky * kz * t - kx * s,
            kz * kx * t - ky * s, kz * ky * t + kx * s, c + kz * kz * t)


def _as_mat(rotation: np.ndarray | Sequence[Sequence[float]]) -> Mat:
    r = np.asarray(rotation, dtype=float).ravel().tolist()
    return tuple(r)  # type: ignore[return-value]


def _as_vec(position: np.ndarray | Sequence[float]) -> Vec:
    x, y, z = (float(v) for v in position)
    return (x, y, z)


def _np_mat(m: Mat) -> np.ndarray:
    return np.array(m).reshape(3, 3)


# --------------------------------------------------------------------------- public rotations
def rot_z(a: float) -> np.ndarray:
    return _np_mat(_rz(a))


def rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rz(yaw) Ry(pitch) Rx(roll)."""
    return _np_mat(rpy_tuple(roll, pitch, yaw))


def rpy_tuple(roll: float, pitch: float, yaw: float) -> Mat:
    return _post_x(_post_y(_rz(yaw), pitch), roll)


def hip_yaw_pitch_rotation(side: int, q0: float) -> np.ndarray:
    """Rotation of the HipYawPitch joint of ``side`` (axis (0, 1, -s)/sqrt(2))."""
    return _np_mat(_hyp(side, q0))


def _hyp(side: int, q0: float) -> Mat:
    return _axis_rotation(0.0, _S45, -_SIGN[side] * _S45, q0)


# --------------------------------------------------------------------------- forward kinematics
def _leg_frames(side: int, q: Sequence[float]) -> list[tuple[Mat, Vec]]:
    r = _hyp(side, q[0])
    p = _HIP[side]
    frames = [(r, p)]
    r = _post_x(r, q[1])
    frames.append((r, p))
    r = _post_y(r, q[2])
    frames.append((r, p))
    p = (p[0] - r[2] * _L1, p[1] - r[5] * _L1, p[2] - r[8] * _L1)
    r = _post_y(r, q[3])
    frames.append((r, p))
    p = (p[0] - r[2] * _L2, p[1] - r[5] * _L2, p[2] - r[8] * _L2)
    r = _post_y(r, q[4])
    frames.append((r, p))
    r = _post_x(r, q[5])
    frames.append((r, p))
    return frames


def leg_forward(side: int, q: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """The ankle pose (R, p) of leg ``side`` for its six joint angles."""
    r, p = _leg_frames(side, [float(v) for v in q])[-1]
    return _np_mat(r), np.array(p)


def sole_position(rotation: np.ndarray, ankle: np.ndarray) -> np.ndarray:
    """The sole point under the ankle for an ankle pose."""
    return np.asarray(ankle) - np.asarray(rotation)[:, 2] * nao.FOOT_HEIGHT


# --------------------------------------------------------------------------- inverse kinematics
def _clip(value: float, low: float = -1.0, high: float = 1.0) -> float:
    return low if value < low else high if value > high else value


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _knee(distance: float) -> float:
    return math.acos(_clip((distance * distance - _L1 * _L1 - _L2 * _L2) / (2.0 * _L1 * _L2)))


def _reach(v: Vec) -> tuple[Vec, float, bool]:
    """The hip-ankle vector limited to the leg's reach; its length; whether it was inside."""
    distance = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if not math.isfinite(distance):
        return (0.0, 0.0, -_MAX_REACH), _MAX_REACH, False
    if distance > _MAX_REACH:
        f = _MAX_REACH / distance
        return (v[0] * f, v[1] * f, v[2] * f), _MAX_REACH, False
    if distance < _MIN_REACH:
        if distance < 1e-9:
            return (0.0, 0.0, -_MIN_REACH), _MIN_REACH, False
        f = _MIN_REACH / distance
        return (v[0] * f, v[1] * f, v[2] * f), _MIN_REACH, False
    return v, distance, True


def _limit_excess(side: int, q: Sequence[float]) -> float:
    excess = 0.0
    for value, lo, hi in zip(q, _LOW[side], _HIGH[side]):
        if not math.isfinite(value):
            return math.inf
        if value < lo:
            excess += lo - value
        elif value > hi:
            excess += value - hi
    return excess


def _finish(side: int, q: list[float], reachable: bool) -> tuple[list[float], bool]:
    out = []
    for value, lo, hi in zip(q, _LOW[side], _HIGH[side]):
        if not math.isfinite(value):
            value, reachable = 0.0, False
        if value < lo - 1e-9 or value > hi + 1e-9:
            reachable = False
        out.append(lo if value < lo else hi if value > hi else value)
    return out, reachable


_TO_ROTATED: tuple[Mat, Mat] = (_rx(-math.pi / 4.0), _rx(math.pi / 4.0))


def _inverse(side: int, rotation: Mat, position: Vec,
             hip_yaw_pitch: float | None) -> tuple[list[float], bool]:
    s = _SIGN[side]
    to_rot = _TO_ROTATED[side]
    hip = _HIP[side]
    rm = _mm(to_rot, rotation)
    pm = _mv(to_rot, (position[0] - hip[0], position[1] - hip[1], position[2] - hip[2]))
    if hip_yaw_pitch is None:
        hx, hy, hz = _mtv(rm, pm)  # the hip in the ankle frame is -(rm^T pm)
        (vx, vy, vz), distance, reachable = _reach((-hx, -hy, -hz))
        q3 = _knee(distance)
        phi = math.atan2(-_L1 * math.sin(q3), _L2 + _L1 * math.cos(q3))
        lateral = math.hypot(vy, vz)
        best: tuple[list[float], bool] | None = None
        best_excess = math.inf
        # Two ankle branches: the hip above the ankle's pitch axis (the usual one) or, for
        # an extreme foot pitch, below it; the one inside the joint limits is kept.
        for sign in (1.0, -1.0):
            q5 = math.atan2(sign * vy, sign * vz)
            q4 = _wrap(phi - math.atan2(vx, sign * lateral))
            h = _post_y(_post_x(rm, -q5), -(q3 + q4))
            a = math.atan2(-h[1], h[4])
            b = math.asin(_clip(h[7]))
            c = math.atan2(-h[6], h[8])
            raw = [-s * a, b + s * math.pi / 4.0, c, q3, q4, q5]
            excess = _limit_excess(side, raw)
            if excess < best_excess:
                best_excess = excess
                best = _finish(side, raw, reachable)
            if excess == 0.0:
                break
        assert best is not None
        return best

    q0 = float(hip_yaw_pitch)
    unyaw = _rz(s * q0)
    (px, py, pz), distance, reachable = _reach(_mv(unyaw, pm))
    rm = _mm(unyaw, rm)
    q3 = _knee(distance)
    q1r = math.atan2(py, -pz)
    ux, uz = -_L2 * math.sin(q3), -_L1 - _L2 * math.cos(q3)
    q2 = math.atan2(-px, math.hypot(py, pz)) - math.atan2(-ux, -uz)
    rest = _mtm(_post_y(_rx(q1r), q2 + q3), rm)
    q5 = math.asin(_clip(-rest[5]))
    q4 = math.atan2(rest[2], rest[8])
    return _finish(side, [q0, q1r + s * math.pi / 4.0, q2, q3, q4, q5], reachable)


def leg_inverse(side: int, rotation: np.ndarray | Sequence[Sequence[float]],
                position: np.ndarray | Sequence[float],
                hip_yaw_pitch: float | None = None) -> tuple[np.ndarray, bool]:
    """Joint angles placing the ankle of leg ``side`` at (rotation, position).

    With ``hip_yaw_pitch`` given, that HipYawPitch is kept: the ankle position is still
    met exactly (if reachable) and the sole normal aligned; the foot yaw follows.
    Returns the six angles (clipped to the limits) and whether the pose was reachable.
    """
    q, ok = _inverse(side, _as_mat(rotation), _as_vec(position), hip_yaw_pitch)
    return np.array(q), ok


def legs_inverse_tuples(left: tuple[Mat, Vec], right: tuple[Mat, Vec],
                        left_weight: float) -> tuple[list[float], list[float], bool]:
    """:func:`legs_inverse` on float tuples (the walking engine's fast path)."""
    w = _clip(left_weight, 0.0, 1.0)
    if w >= 1.0:
        ql, ok_l = _inverse(0, left[0], left[1], None)
        qr, ok_r = _inverse(1, right[0], right[1], ql[0])
        return ql, qr, ok_l and ok_r
    if w <= 0.0:
        qr, ok_r = _inverse(1, right[0], right[1], None)
        ql, ok_l = _inverse(0, left[0], left[1], qr[0])
        return ql, qr, ok_l and ok_r
    ql, _ = _inverse(0, left[0], left[1], None)
    qr, _ = _inverse(1, right[0], right[1], None)
    q0 = _clip(w * ql[0] + (1.0 - w) * qr[0], _LOW[0][0], _HIGH[0][0])
    ql, ok_l = _inverse(0, left[0], left[1], q0)
    qr, ok_r = _inverse(1, right[0], right[1], q0)
    return ql, qr, ok_l and ok_r


def legs_inverse(left: tuple[np.ndarray, np.ndarray], right: tuple[np.ndarray, np.ndarray],
                 left_weight: float = 0.5) -> tuple[np.ndarray, np.ndarray, bool]:
    """Both legs with one shared HipYawPitch: the ``left_weight`` mix (0..1) of the two
    legs' own solutions. Returns (left angles, right angles, both reachable)."""
    ql, qr, ok = legs_inverse_tuples((_as_mat(left[0]), _as_vec(left[1])),
                                     (_as_mat(right[0]), _as_vec(right[1])), left_weight)
    return np.array(ql), np.array(qr), ok


# --------------------------------------------------------------------------- centre of mass
def _mirror(c: Sequence[float], s: float) -> Vec:
    return (c[0], s * c[1], c[2])


_LEG_COMS = tuple(tuple((m, _mirror(c, s)) for m, c in nao.LEG_LINKS) for s in _SIGN)
_ARM_COMS = tuple(tuple((m, _mirror(c, s)) for m, c in nao.ARM_LINKS) for s in _SIGN)
_SHOULDER: tuple[Vec, Vec] = ((0.0, nao.SHOULDER_OFFSET_Y, nao.SHOULDER_OFFSET_Z),
                              (0.0, -nao.SHOULDER_OFFSET_Y, nao.SHOULDER_OFFSET_Z))
_ELBOW: tuple[Vec, Vec] = ((nao.UPPER_ARM_LENGTH, nao.ELBOW_OFFSET_Y, 0.0),
                           (nao.UPPER_ARM_LENGTH, -nao.ELBOW_OFFSET_Y, 0.0))
_WRIST: Vec = (nao.LOWER_ARM_LENGTH, 0.0, 0.0)
_NECK_Z = nao.NECK_OFFSET_Z


def _moment(total: list[float], mass: float, r: Mat, p: Vec, com: Vec) -> None:
    x, y, z = com
    total[0] += mass * (p[0] + r[0] * x + r[1] * y + r[2] * z)
    total[1] += mass * (p[1] + r[3] * x + r[4] * y + r[5] * z)
    total[2] += mass * (p[2] + r[6] * x + r[7] * y + r[8] * z)


def _leg_moment(total: list[float], side: int, q: Sequence[float]) -> None:
    coms = _LEG_COMS[side]
    # The leg chain of _leg_frames, fused with the link moments (the hot path).
    r = _hyp(side, q[0])
    p = _HIP[side]
    _moment(total, coms[0][0], r, p, coms[0][1])
    r = _post_x(r, q[1])
    _moment(total, coms[1][0], r, p, coms[1][1])
    r = _post_y(r, q[2])
    _moment(total, coms[2][0], r, p, coms[2][1])
    p = (p[0] - r[2] * _L1, p[1] - r[5] * _L1, p[2] - r[8] * _L1)
    r = _post_y(r, q[3])
    _moment(total, coms[3][0], r, p, coms[3][1])
    p = (p[0] - r[2] * _L2, p[1] - r[5] * _L2, p[2] - r[8] * _L2)
    r = _post_y(r, q[4])
    _moment(total, coms[4][0], r, p, coms[4][1])
    r = _post_x(r, q[5])
    _moment(total, coms[5][0], r, p, coms[5][1])


_ARM_MASS = sum(m for m, _ in nao.ARM_LINKS)
_arm_cache: dict[tuple[int, float, float, float, float], Vec] = {}


def _arm_local(side: int, q1: float, q2: float, q3: float, q4: float) -> Vec:
    """CoM of an arm in its ShoulderPitch frame (relative to the shoulder) for the
    joints after ShoulderPitch; cached, as the walk keeps them constant."""
    key = (side, q1, q2, q3, q4)
    hit = _arm_cache.get(key)
    if hit is not None:
        return hit
    coms = _ARM_COMS[side]
    total = [0.0, 0.0, 0.0]
    r = _IDENTITY
    p: Vec = (0.0, 0.0, 0.0)
    _moment(total, coms[0][0], r, p, coms[0][1])
    r = _post_z(r, q1)
    _moment(total, coms[1][0], r, p, coms[1][1])
    e = _mv(r, _ELBOW[side])
    p = (p[0] + e[0], p[1] + e[1], p[2] + e[2])
    r = _post_x(r, q2)
    _moment(total, coms[2][0], r, p, coms[2][1])
    r = _post_z(r, q3)
    _moment(total, coms[3][0], r, p, coms[3][1])
    w = _mv(r, _WRIST)
    p = (p[0] + w[0], p[1] + w[1], p[2] + w[2])
    r = _post_x(r, q4)
    _moment(total, coms[4][0], r, p, coms[4][1])
    local = (total[0] / _ARM_MASS, total[1] / _ARM_MASS, total[2] / _ARM_MASS)
    if len(_arm_cache) > 256:
        _arm_cache.clear()
    _arm_cache[key] = local
    return local


def _arm_moment(total: list[float], side: int, q: Sequence[float]) -> None:
    x, y, z = _arm_local(side, q[1], q[2], q[3], q[4])
    c, s = math.cos(q[0]), math.sin(q[0])
    shoulder = _SHOULDER[side]
    total[0] += _ARM_MASS * (shoulder[0] + c * x + s * z)
    total[1] += _ARM_MASS * (shoulder[1] + y)
    total[2] += _ARM_MASS * (shoulder[2] - s * x + c * z)


def _head_moment(total: list[float], yaw: float, pitch: float) -> None:
    r = _rz(yaw)
    neck = (0.0, 0.0, _NECK_Z)
    _moment(total, nao.NECK[0], r, neck, nao.NECK[1])
    _moment(total, nao.HEAD[0], _post_y(r, pitch), neck, nao.HEAD[1])


def center_of_mass_list(angles: Sequence[float]) -> Vec:
    """:func:`center_of_mass` on a plain list of 26 floats."""
    m, c = nao.TORSO
    total = [m * c[0], m * c[1], m * c[2]]
    _head_moment(total, angles[nao.HEAD_YAW], angles[nao.HEAD_PITCH])
    for side in (nao.LEFT, nao.RIGHT):
        leg = nao.LEG_START[side]
        arm = nao.ARM_START[side]
        _leg_moment(total, side, angles[leg:leg + 6])
        _arm_moment(total, side, angles[arm:arm + 5])
    inv = 1.0 / nao.TOTAL_MASS
    return (total[0] * inv, total[1] * inv, total[2] * inv)


def center_of_mass(angles: np.ndarray | Sequence[float]) -> np.ndarray:
    """The robot's centre of mass (m, torso frame) for all 26 joint angles."""
    return np.array(center_of_mass_list([float(v) for v in angles]))
