"""Dynamic kick (report 2.2): lean, prepare, execute, prepare back, lean back.

The only input is the kick target (a point relative to the robot); the ball position is
read once, at the start of the prepare phase, so the kick adapts to the ball model up to
that moment. Kicks start and end in the walking engine's standing posture.

* lean: the CoM moves over the standing foot (``comOffsetX``/``comOffsetY`` from its ankle,
  lowered by ``comHeightDrop`` for reach) and the body rolls towards it
  (``leanRollFront``/``leanRollSide``: front and side kicks lean differently);
* prepare: the kicking foot backs off the ball just above the floor, lifts
  (``liftHeight``) and goes to the back-swing: its contact point ``prepareDistance``
  (side kicks ``sidePrepareDistance``) behind the ball along the kick direction (moved into the reach box), the sole at
  ``backSwingHeight``, toes down by ``backSwingPitch``, hip extended and knee flexed;
* execute: a swing in joint space, not a Cartesian line (through the IK, the joint speed
  limits cap a straight line at about 1 m/s at the ball). The swinging joints (front
  kicks HipPitch, KneePitch, AnklePitch at ``strikeJointSpeed``; side kicks HipRoll and
  AnkleRoll at ``strikeRollSpeed``) each move at that speed, started so that they all
  reach the contact pose (the contact point on the ball centre, the sole at
  ``strikeHeight``) on the same tick, and keep going for the follow-through
  (``followThrough`` at the strike speed) so the lagging servos are still at full speed
  at the ball; the other joints move linearly. The torso leans over the strike, front
  kicks back (``strikeLeanBack``), side kicks away from the ball's way
  (``sideStrikeRoll``), the standing leg's pitch (roll) joints speeding up into the
  ball: on the DC-motor servos, whose torque falls to nothing at the no-load speed, the
  swinging joints cannot go faster, but a torso turning the same way as the leg adds its
  speed about the hip to the foot's (when the values were chosen,
  ``kick_standup_bench.measure_kick`` on the DC-motor Nao gave front kicks upright 2.7 m,
  leaning back 0.2 rad 3.7 m, 0.25 rad falling now and then; side kicks upright 0.53 m,
  rolled 0.05 rad 0.68 m, 0.1 rad falling in 2 of 20; docs/benchmarks.md has today's). A
  requested strike speed below the swing's top speed slows the joints;
* prepare back: the foot rises to the lift height, returns above its start and is put
  down where it was;
* lean back: CoM and roll back to standing on both feet.

Direction: the angle from the ball to the target, robot frame. Front kicks (the kicking
foot on the ball's side, toes first) take 0 .. ``frontAngleMax`` (25 deg) to either side,
side kicks (the inner side of the foot, the right foot kicking to the left and vice
versa) ``sideAngleMin`` .. ``sideAngleMax`` (65 .. 90 deg); other directions are moved to
the nearest of these ranges (reported in ``KickPlan.direction``).

The kicking foot stays in a box around the standing foot (``maxReachX`` ahead,
``maxReachBack`` behind, ``maxReachY``, ``minFootDistance``); where that takes a front
kick's contact pose off the ball (an outward kick of a ball at the inside of the foot), the
foot touches it further in on its flat toe face, which pushes it along its normal all the
same (up to ``frontContactShiftMax``; ``KickPlan.contact_point``). The same
closed-form IK as the walk places both legs (the standing leg chooses the HipYawPitch). Geometry is static (slow lean, no ZMP dynamics):
report 2.2 notes a fast kick cannot be stabilised reactively anyway.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robot_agent.motion_engine import kinematics as kin
from robot_agent.motion_engine import nao_model as nao
from robot_agent.motion_engine.parameters import (
    KICK_FILE,
    KickParams,
    WalkingParams,
    load_kick,
)

LEAN, PREPARE, EXECUTE, PREPARE_BACK, LEAN_BACK, DONE = (
    "lean", "prepare", "execute", "prepare_back", "lean_back", "done")
PHASES = (LEAN, PREPARE, EXECUTE, PREPARE_BACK, LEAN_BACK)
# The servos lag their targets (DART: about 20 ms, and saturated at their top speed during
# a strike): the strike's end pose is held this long so the foot arrives there.
EXECUTE_HOLD_S = 0.08
_TORSO_YAW_STEPS = 4
# The follow-through at most this many ticks: the servos lag about 2, and a slow swing
# going on long would fold the leg at its joint limits.
FOLLOW_TICKS_MAX = 6
BACK_SWING_HEIGHT_MAX_M = 0.15  # the highest back-swing (the knee's way, see _plan)
CONTACT_CORRECTIONS = 2  # contact poses re-solved for the contact point's miss at most
_JOINT_MIN = nao.JOINT_MIN.tolist()
_JOINT_MAX = nao.JOINT_MAX.tolist()


def _smooth(u: float) -> float:
    u = 0.0 if u < 0.0 else 1.0 if u > 1.0 else u
    return u * u * (3.0 - 2.0 * u)


def _lerp(a: float, b: float, u: float) -> float:
    return a + (b - a) * u


def _swing_joints(kind: str, kicking: int) -> np.ndarray:
    """The kicking leg's joints that swing at full speed: front kicks HipPitch, KneePitch
    and AnklePitch (forwards), side kicks HipRoll and AnkleRoll (sideways)."""
    start = nao.LEG_START[kicking]
    return np.array([start + 2, start + 3, start + 4] if kind == "front"
                    else [start + 1, start + 5])


def _contact_ticks(back: np.ndarray, hit: np.ndarray, step: float, swing: np.ndarray) -> int:
    """Ticks of the swing: the swinging joint with the longest way at ``step`` rad/tick."""
    return max(2, math.ceil(float(np.max(np.abs(hit[swing] - back[swing]))) / step - 1e-9))


def _stance_joints(kind: str, kicking: int) -> np.ndarray:
    """The standing leg's joints that lean the torso in the strike: front kicks the pitch
    joints (back), side kicks HipRoll and AnkleRoll (away from the ball's way)."""
    start = nao.LEG_START[1 - kicking]
    return np.array([start + 2, start + 3, start + 4] if kind == "front"
                    else [start + 1, start + 5])


def _swing(back: np.ndarray, hit: np.ndarray, step: float, swing: np.ndarray,
           contact_ticks: int, tick: int, stance: np.ndarray | None = None) -> np.ndarray:
    """The strike's joints at ``tick``: the ``swing`` joints ``step`` rad/tick each,
    started so that they reach ``hit`` together at ``contact_ticks`` and going on the same
    way after it (within the joint limits); the ``stance`` joints back -> hit speeding up
    (quadratic in time: twice the mean speed at the ball), then held; the others linear
    back -> hit."""
    u = min(1.0, tick / contact_ticks)
    joints = back + (hit - back) * u
    if stance is not None and len(stance):
        joints[stance] = back[stance] + (hit[stance] - back[stance]) * (u * u)
    way = hit[swing] - back[swing]
    left = np.minimum(np.abs(way), step * (contact_ticks - tick))  # negative: past it
    joints[swing] = np.clip(hit[swing] - np.sign(way) * left, nao.JOINT_MIN[swing],
                            nao.JOINT_MAX[swing])
    return joints


@dataclass(frozen=True)
class KickPlan:
    """The kick as planned at the start of the prepare phase (robot frame, m, rad)."""

    kind: str  # "front" or "side"
    kicking_side: int  # nao_model.LEFT / RIGHT
    direction: float  # kick direction used (after moving it into the allowed ranges)
    requested_direction: float  # ball -> target
    ball: tuple[float, float]
    foot_yaw: float
    prepare_ankle: tuple[float, float]  # kicking ankle at the back-swing
    back_swing_height: float  # its sole above the floor
    end_foot: tuple[float, float, float, float, float]  # kicking sole after the follow-
    # through: x, y, z, yaw, pitch
    strike_speed: float  # m/s of the contact point at the ball (at most the leg's top speed)
    joint_step: float  # rad per tick of the swinging pitch joints
    contact_ticks: int  # strike ticks from the back-swing to the contact pose
    strike_ticks: int  # the strike itself; then the end pose is held
    execute_ticks: int  # strike and hold
    clipped: bool  # the reach box moved the contact pose off the ball
    contact_point: tuple[float, float]  # on the kicking foot (from its ankle, foot frame)
    # The strike's joint poses (26 angles each): back-swing, contact point at the ball
    # centre.
    back_joints: tuple[float, ...]
    contact_joints: tuple[float, ...]


@dataclass(frozen=True)
class KickFrame:
    joints: np.ndarray
    stiffness: np.ndarray
    phase: str
    done: bool
    contact: bool  # the contact point reaches the ball on this tick
    plan: KickPlan | None
    reachable: bool
    com: tuple[float, float]  # robot frame


def kick_direction(params: KickParams, angle: float) -> tuple[str, float]:
    """The kick kind and the direction moved into the allowed ranges."""
    a = abs(math.remainder(angle, 2.0 * math.pi))
    sign = 1.0 if math.remainder(angle, 2.0 * math.pi) >= 0.0 else -1.0
    front, side_min, side_max = params.front_angle_max, params.side_angle_min, params.side_angle_max
    if a <= front:
        return "front", sign * a
    if a >= side_min:
        return "side", sign * min(a, side_max)
    if a - front <= side_min - a:
        return "front", sign * front
    return "side", sign * side_min


class KickEngine:
    """Plays one kick at a time; ``start`` then ``tick`` every 10 ms until ``done``."""

    def __init__(self, walking: WalkingParams, stand_joints: np.ndarray,
                 stand_feet: tuple[tuple[float, float], tuple[float, float]], zh: float,
                 params: KickParams | None = None, dt: float = 0.01) -> None:
        """``stand_feet``: the standing ankles' ground points (robot frame); ``zh``: the
        standing CoM height; ``stand_joints``: the walk's standing posture."""
        self.params = params if params is not None else load_kick(KICK_FILE)
        self.walking = walking
        self.dt = dt
        self.zh = zh
        self.stand_joints = np.array(stand_joints, dtype=float)
        self.stand_feet = stand_feet
        self._joints = self.stand_joints.tolist()
        self.phase = DONE
        self.plan: KickPlan | None = None

    # ----------------------------------------------------------------------- control
    def start(self, target: tuple[float, float], strike_speed: float | None = None,
              ball: tuple[float, float] | None = None) -> None:
        """Begin a kick towards ``target`` (robot frame, m); ``strike_speed`` m/s; ``ball``:
        the ball now, if known, to lean onto the right foot (the plan reads it again)."""
        p = self.params
        self.target = (float(target[0]), float(target[1]))
        speed = p.default_strike_speed if strike_speed is None or strike_speed <= 0.0 \
            else strike_speed
        self.strike_speed = min(speed, p.max_strike_speed)
        self.phase = LEAN
        self._tick = 0
        self.plan = None
        self._joints = self.stand_joints.tolist()
        # The standing foot is chosen now; the plan at prepare confirms it (or the ball moved).
        self.kicking_side = self._kind_and_side(self._ball_or_default(ball))[2]

    @property
    def active(self) -> bool:
        return self.phase != DONE

    def _ticks(self, seconds: float) -> int:
        return max(1, round(seconds / self.dt))

    # ----------------------------------------------------------------------- planning
    def _ball_or_default(self, ball: tuple[float, float] | None) -> tuple[float, float]:
        """The ball, or without one a ball before the foot on the target's side."""
        if ball is not None:
            return (float(ball[0]), float(ball[1]))
        return (0.15, 0.05 if self.target[1] >= 0.0 else -0.05)

    def _kind_and_side(self, ball: tuple[float, float]) -> tuple[str, float, int, float]:
        """Kick kind, direction, kicking foot and requested direction for this ball."""
        dx, dy = self.target[0] - ball[0], self.target[1] - ball[1]
        requested = math.atan2(dy, dx) if math.hypot(dx, dy) > 1e-6 else 0.0
        kind, direction = kick_direction(self.params, requested)
        if kind == "front":
            kicking = nao.LEFT if ball[1] >= 0.0 else nao.RIGHT
        else:
            kicking = nao.RIGHT if direction > 0.0 else nao.LEFT
        return kind, direction, kicking, requested

    def _plan(self, ball: tuple[float, float]) -> KickPlan:
        p = self.params
        kind, direction, kicking, requested = self._kind_and_side(ball)
        if kind == "front":
            yaw = direction
        else:
            sign = 1.0 if kicking == nao.LEFT else -1.0  # inner side is -sign y
            yaw = direction + sign * math.pi / 2.0
        contact = self._contact(kind, kicking)
        c, s = math.cos(yaw), math.sin(yaw)
        cx, cy = c * contact[0] - s * contact[1], s * contact[0] + c * contact[1]
        ux, uy = math.cos(direction), math.sin(direction)
        standing = self.stand_feet[1 - kicking]

        def along(distance: float) -> tuple[float, float]:
            return (ball[0] + ux * distance - cx, ball[1] + uy * distance - cy)

        # The back-swing lies back along the kick's line, moved into the reach box (the
        # swing is no line anyway; the foot's yaw sets the direction).
        contact_c, clipped = self._reach(kicking, standing, along(0.0))
        if kind == "front" and clipped:
            # The flat toe face pushes the ball along its normal wherever it touches it: the
            # contact moves sideways on the toes by what the reach box took off the ankle.
            lateral = (along(0.0)[1] - contact_c[1]) / c
            shift = p.front_contact_shift_max
            contact = (contact[0], min(max(lateral, -shift), shift))
            cx, cy = c * contact[0] - s * contact[1], s * contact[0] + c * contact[1]
            contact_c, clipped = self._reach(kicking, standing, along(0.0))
        back_distance = p.prepare_distance if kind == "front" else p.side_prepare_distance
        prepare_c = self._reach(kicking, standing, along(-back_distance))[0]
        # The strike is a joint-space swing (hip flexing, knee extending), not a Cartesian
        # line: the IK's straight line is capped by the joint speeds far below what the leg
        # reaches swinging freely. Each pitch joint of the kicking leg moves at the strike
        # joint speed and starts so that all reach the contact pose together, at full speed
        # (the servos lag: they still are at the ball), and go on for the follow-through;
        # the other joints move linearly over the same time.
        saved = self._joints
        strike_lean = (-p.strike_lean_back, 0.0) if kind == "front" else (
            0.0, math.copysign(p.side_strike_roll, direction))
        hit = self._lean_pose(kind, (*contact_c, p.strike_height, yaw, 0.0), kicking,
                              *strike_lean)
        # Joints at their limits (a foot turned inwards: AnkleRoll) leave the contact point
        # off the ball: the ankle's target moves by the miss.
        for _ in range(CONTACT_CORRECTIONS):
            point = self._contact_point(hit, contact, kicking)
            miss = (ball[0] - standing[0] - point[0], ball[1] - standing[1] - point[1])
            if math.hypot(*miss) < 1e-3:
                break
            contact_c, clipped = self._reach(kicking, standing, (contact_c[0] + miss[0],
                                                                 contact_c[1] + miss[1]))
            hit = self._lean_pose(kind, (*contact_c, p.strike_height, yaw, 0.0), kicking,
                                  *strike_lean)
        knee = nao.LEG_START[kicking] + 3
        # A front kick's knee extends into the ball: where the contact pose needs the knee
        # bent (a foot turned inwards), the back-swing goes higher (more knee) for that.
        back_height = p.back_swing_height
        while True:
            back = self._lean_pose(kind, (*prepare_c, back_height, yaw, p.back_swing_pitch),
                                   kicking)
            if kind != "front" or back[knee] > hit[knee] \
                    or back_height >= BACK_SWING_HEIGHT_MAX_M:
                break
            back_height = min(back_height + 0.01, BACK_SWING_HEIGHT_MAX_M)
        self._joints = saved
        swing = _swing_joints(kind, kicking)
        step = (p.strike_joint_speed if kind == "front" else p.strike_roll_speed) * self.dt
        top_speed = self._contact_speed(back, hit, step, direction, kind, kicking, contact)
        if self.strike_speed < top_speed:  # a softer kick: slower joints
            step *= self.strike_speed / top_speed
        speed = min(self.strike_speed, top_speed)
        contact_ticks = _contact_ticks(back, hit, step, swing)
        follow_ticks = min(FOLLOW_TICKS_MAX, max(2, round(p.follow_through / speed / self.dt)))
        strike = contact_ticks + follow_ticks
        end = _swing(back, hit, step, swing, contact_ticks, strike,
                     _stance_joints(kind, kicking))
        hold = self._ticks(EXECUTE_HOLD_S)
        return KickPlan(kind, kicking, direction, requested, ball, yaw, prepare_c, back_height,
                        self._sole(end, kicking), speed, step, contact_ticks, strike,
                        strike + hold, clipped, contact, tuple(back.tolist()),
                        tuple(hit.tolist()))

    def _lean_pose(self, kind: str, foot: tuple[float, float, float, float, float],
                   kicking: int, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
        """The joints with the lean complete, the body pitched by ``pitch`` and rolled by
        ``roll`` more and the kicking foot at ``foot``."""
        com, height, lean_roll, weight = self._lean(kind, kicking, 1.0)
        for _ in range(2):  # the CoM estimate from the pose itself
            joints, _ = self._solve(com, height, lean_roll + roll, foot, kicking, weight, pitch)
        return np.array(joints)

    def _contact_speed(self, back: np.ndarray, hit: np.ndarray, step: float,
                       direction: float, kind: str, kicking: int,
                       contact: tuple[float, float]) -> float:
        """m/s of the contact point along the kick direction over the last tick before the
        contact pose, the joints swinging from ``back`` to ``hit`` at ``step`` rad/tick."""
        swing = _swing_joints(kind, kicking)
        ticks = _contact_ticks(back, hit, step, swing)
        a = self._contact_point(_swing(back, hit, step, swing, ticks, ticks - 1,
                                       _stance_joints(kind, kicking)), contact, kicking)
        b = self._contact_point(hit, contact, kicking)
        return float((b[0] - a[0]) * math.cos(direction)
                     + (b[1] - a[1]) * math.sin(direction)) / self.dt

    @staticmethod
    def _kicking_foot(joints: np.ndarray, kicking: int) -> tuple[np.ndarray, np.ndarray]:
        """The kicking foot's rotation and ankle seen from the standing ankle (its foot's
        frame, m)."""
        rot, ankle = kin.leg_forward(kicking, joints[nao.LEG_START[kicking]:
                                                     nao.LEG_START[kicking] + 6])
        standing = 1 - kicking
        s_rot, s_ankle = kin.leg_forward(standing, joints[nao.LEG_START[standing]:
                                                          nao.LEG_START[standing] + 6])
        return s_rot.T @ rot, s_rot.T @ (ankle - s_ankle)

    def _contact_point(self, joints: np.ndarray, contact: tuple[float, float],
                       kicking: int) -> np.ndarray:
        """The contact point, at the ball centre's height when the sole is at the strike
        height, seen from the standing ankle (its foot's frame, m)."""
        rot, ankle = self._kicking_foot(joints, kicking)
        p = self.params
        up = p.ball_radius - p.strike_height - nao.FOOT_HEIGHT  # from the ankle
        return ankle + rot @ np.array([*contact, up])

    def _sole(self, joints: np.ndarray, kicking: int) -> tuple[float, float, float, float,
                                                                float]:
        """The kicking sole as (x, y, z, yaw, pitch), robot frame, for ``joints``."""
        rot, ankle = self._kicking_foot(joints, kicking)
        standing = self.stand_feet[1 - kicking]
        return (standing[0] + float(ankle[0]), standing[1] + float(ankle[1]), float(ankle[2]),
                math.atan2(rot[1, 0], rot[0, 0]), -math.asin(min(1.0, max(-1.0, rot[2, 0]))))

    def _reach(self, kicking: int, standing: tuple[float, float],
               ankle: tuple[float, float]) -> tuple[tuple[float, float], bool]:
        p = self.params
        sign = 1.0 if kicking == nao.LEFT else -1.0
        x = min(max(ankle[0], standing[0] - p.max_reach_back), standing[0] + p.max_reach_x)
        lateral = sign * (ankle[1] - standing[1])
        lateral = min(max(lateral, p.min_foot_distance), p.max_reach_y)
        out = (x, standing[1] + sign * lateral)
        clipped = abs(out[0] - ankle[0]) > 1e-9 or abs(out[1] - ankle[1]) > 1e-9
        return out, clipped

    # ----------------------------------------------------------------------- one tick
    def tick(self, ball: tuple[float, float] | None = None) -> KickFrame:
        """Advance one tick. ``ball``: the ball (robot frame, m), read at prepare start."""
        p = self.params
        if self.phase == DONE:
            return self._frame(self.stand_joints.tolist(), (0.0, 0.0), False, True)
        self._tick += 1
        phase_ticks = {LEAN: self._ticks(p.lean_duration),
                       PREPARE: self._ticks(p.prepare_duration),
                       PREPARE_BACK: self._ticks(p.prepare_back_duration),
                       LEAN_BACK: self._ticks(p.lean_back_duration)}
        if self.phase == EXECUTE and self.plan is not None:
            phase_ticks[EXECUTE] = self.plan.execute_ticks
        if self._tick > phase_ticks[self.phase]:
            index = PHASES.index(self.phase) + 1
            if index >= len(PHASES):
                self.phase = DONE
                self._joints = self.stand_joints.tolist()
                return self._frame(self._joints, (0.0, 0.0), False, True)
            self.phase = PHASES[index]
            self._tick = 1
            if self.phase == PREPARE:
                self.plan = self._plan(self._ball_or_default(ball))
                self.kicking_side = self.plan.kicking_side
            phase_ticks[EXECUTE] = self.plan.execute_ticks if self.plan else 1
        u = self._tick / phase_ticks[self.phase]
        return self._pose(u)

    def _lean(self, kind: str, kicking: int, lean: float) -> tuple[tuple[float, float], float,
                                                                   float, float]:
        """CoM (robot frame), CoM height, body roll and the left leg's IK weight for a
        share ``lean`` of the lean onto the standing foot."""
        p = self.params
        standing = 1 - kicking
        stand_s = self.stand_feet[standing]
        inward = -1.0 if standing == nao.LEFT else 1.0  # towards the kicking foot
        com_lean = (stand_s[0] + p.com_offset_x, stand_s[1] + inward * p.com_offset_y)
        roll_lean = (p.lean_roll_side if kind == "side" else p.lean_roll_front) * (
            -1.0 if standing == nao.LEFT else 1.0)
        weight = 0.5 + (0.5 if standing == nao.LEFT else -0.5) * lean
        return ((com_lean[0] * lean, com_lean[1] * lean), self.zh - p.com_height_drop * lean,
                roll_lean * lean, weight)

    def _pose(self, u: float) -> KickFrame:
        p = self.params
        kicking = self.kicking_side
        stand_k = self.stand_feet[kicking]
        lean = 1.0
        if self.phase == LEAN:
            lean = _smooth(u)
        elif self.phase == LEAN_BACK:
            lean = 1.0 - _smooth(u)
        kind = self.plan.kind if self.plan is not None else "front"
        com, height, roll, weight = self._lean(kind, kicking, lean)
        foot = (stand_k[0], stand_k[1], 0.0, 0.0, 0.0)  # kicking sole x, y, z, yaw, pitch
        contact = False
        plan = self.plan
        if plan is not None and self.phase == EXECUTE:
            joints = _swing(np.array(plan.back_joints), np.array(plan.contact_joints),
                            plan.joint_step, _swing_joints(plan.kind, kicking),
                            plan.contact_ticks, min(self._tick, plan.strike_ticks),
                            _stance_joints(plan.kind, kicking)).tolist()
            contact = self._tick == plan.contact_ticks
            self._joints = joints
            return self._frame(joints, com, contact, False, True)
        if plan is not None and self.phase in (PREPARE, PREPARE_BACK):
            if self.phase == PREPARE:
                # Around the ball, which may touch the toes: back before sideways (front
                # kicks), sideways before forwards (side kicks); just off the floor at
                # first (a leg lifting its foot pushes the toes forward), then up.
                first, second = _smooth(u / 0.4), _smooth((u - 0.35) / 0.5)
                move_x, move_y = (second, first) if plan.prepare_ankle[0] > stand_k[0] \
                    else (first, second)
                back = _smooth((u - 0.6) / 0.4)
                z = p.lift_height * (0.3 * _smooth(u / 0.15) + 0.7 * _smooth((u - 0.2) / 0.3)) \
                    if u < 0.6 else _lerp(p.lift_height, plan.back_swing_height, back)
                foot = (_lerp(stand_k[0], plan.prepare_ankle[0], move_x),
                        _lerp(stand_k[1], plan.prepare_ankle[1], move_y), z,
                        plan.foot_yaw * move_y, p.back_swing_pitch * back)
            else:  # prepare back: up to the lift height and flat, back, then down
                end_x, end_y, end_z, end_yaw, end_pitch = plan.end_foot
                up, move = _smooth(u / 0.3), _smooth((u - 0.3) / 0.5)
                z = _lerp(end_z, p.lift_height, up) * (1.0 - _smooth((u - 0.7) / 0.3))
                foot = (_lerp(end_x, stand_k[0], move), _lerp(end_y, stand_k[1], move), z,
                        end_yaw * (1.0 - move), end_pitch * (1.0 - up))
        joints, reachable = self._solve(com, height, roll, foot, kicking, weight)
        return self._frame(joints, com, contact, False, reachable)

    def _contact(self, kind: str, kicking: int) -> tuple[float, float]:
        """The contact point on the kicking foot (from its ankle, foot frame, m)."""
        if kind == "front":
            return (self.params.foot_contact_front, 0.0)
        sign = 1.0 if kicking == nao.LEFT else -1.0  # the inner side is at -sign y
        return (self.params.foot_contact_side_ahead, -sign * self.params.foot_contact_side)

    def _solve(self, com: tuple[float, float], height: float, roll: float,
               foot: tuple[float, float, float, float, float], kicking: int,
               left_weight: float, body_pitch: float = 0.0) -> tuple[list[float], bool]:
        cl = kin.center_of_mass_list(self._joints)

        def targets(torso_yaw: float):
            body = kin.rpy_tuple(roll, body_pitch, torso_yaw)
            torso = (com[0] - (body[0] * cl[0] + body[1] * cl[1] + body[2] * cl[2]),
                     com[1] - (body[3] * cl[0] + body[4] * cl[1] + body[5] * cl[2]),
                     height - (body[6] * cl[0] + body[7] * cl[1] + body[8] * cl[2]))
            out = []
            for side in (nao.LEFT, nao.RIGHT):
                if side == kicking:
                    x, y, z, yaw, pitch = foot
                else:
                    x, y = self.stand_feet[side]
                    z = yaw = pitch = 0.0
                rot_w = kin.rpy_tuple(0.0, pitch, yaw)
                d = (x - torso[0], y - torso[1], z + nao.FOOT_HEIGHT - torso[2])
                out.append((kin._mtm(body, rot_w), kin._mtv(body, d)))
            return out

        def hip_yaw_pitch_gap(torso_yaw: float) -> float:
            (rl, pl), (rr, pr) = targets(torso_yaw)
            return float(kin.leg_inverse(nao.LEFT, rl, pl)[0][0]
                         - kin.leg_inverse(nao.RIGHT, rr, pr)[0][0])

        # One HipYawPitch motor turns both feet against the torso: a yawed kicking foot (or
        # a torso both rolled and pitched) needs the torso turned (about half the foot's
        # yaw) until both legs ask for the same HipYawPitch (secant steps).
        torso_yaw = foot[3] / 2.0
        if abs(foot[3]) > 1e-6 or abs(body_pitch) > 1e-6:
            a, b = torso_yaw, torso_yaw + 0.05
            ga, gb = hip_yaw_pitch_gap(a), hip_yaw_pitch_gap(b)
            for _ in range(_TORSO_YAW_STEPS):
                if abs(gb - ga) < 1e-9:
                    break
                a, b, ga = b, b - gb * (b - a) / (gb - ga), gb
                gb = hip_yaw_pitch_gap(b)
            torso_yaw = b
        targets_lr = targets(torso_yaw)
        ql, qr, reachable = kin.legs_inverse_tuples(targets_lr[0], targets_lr[1], left_weight)
        joints = list(self.stand_joints.tolist())
        joints[nao.L_LEG:nao.L_LEG + 6] = ql
        joints[nao.R_LEG:nao.R_LEG + 6] = qr
        joints[nao.R_LEG] = joints[nao.L_LEG]
        for i, (value, low, high) in enumerate(zip(joints, _JOINT_MIN, _JOINT_MAX)):
            joints[i] = low if value < low else high if value > high else value
        self._joints = joints
        return joints, reachable

    def _frame(self, joints: list[float], com: tuple[float, float], contact: bool, done: bool,
               reachable: bool = True) -> KickFrame:
        stiffness = np.full(nao.NUM_JOINTS, self.walking.arm_joint_hardness)
        stiffness[nao.L_LEG:nao.L_LEG + 6] = self.params.leg_joint_hardness
        stiffness[nao.R_LEG:nao.R_LEG + 6] = self.params.leg_joint_hardness
        stiffness[nao.HEAD_YAW] = stiffness[nao.HEAD_PITCH] = 0.8
        return KickFrame(np.array(joints), stiffness, self.phase, done, contact, self.plan,
                         reachable, com)
