"""Parameter files of the motion engine, strictly validated.

Each file is one JSON object with every key of its schema (a frozen msgspec Struct): an
unknown key, a missing key, a value of the wrong type or out of range is a
:class:`MotionParameterError` naming the file and the key. Values are SI units (m, s,
rad, frames of 10 ms where a name says so), as in the Nao Devils report (appendix C),
whose parameter names the walking and controller files keep (camelCase). Overrides (a
partial object, e.g. from the robot's stack parameters) are merged key by key and
validated the same way.

Files (``params/``):

* ``walking.json``: :class:`WalkingParams` (report C.1 walkingParams.cfg, plus a few
  engine keys marked below),
* ``zmp_ip_controller.json``: :class:`ZmpControllerParams` (report C.2),
* ``kick.json``: :class:`KickParams`,
* ``special_actions.json``: read by ``special_actions.load_special_actions``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import msgspec
from msgspec import Struct

from robot_agent.framework import ParameterError, merge_overrides

PARAMS_DIR = Path(__file__).resolve().parent / "params"
WALKING_FILE = PARAMS_DIR / "walking.json"
CONTROLLER_FILE = PARAMS_DIR / "zmp_ip_controller.json"
KICK_FILE = PARAMS_DIR / "kick.json"
SPECIAL_ACTIONS_FILE = PARAMS_DIR / "special_actions.json"
MOTION_TICK_S = 0.01  # the motion cycle (100 Hz)

T = TypeVar("T")


class MotionParameterError(ParameterError):
    """A motion parameter file or override that does not validate (names file and key)."""


def _check(condition: bool, key: str, requirement: str) -> None:
    if not condition:
        raise ValueError(f"`{key}` must be {requirement}")


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


# --------------------------------------------------------------------------- walking
class WalkingParams(Struct, frozen=True, forbid_unknown_fields=True, rename="camel"):
    """walkingParams (report appendix C.1). SI units; frames are 10 ms motion ticks."""

    foot_pitch: float  # rad, swing foot toes-up angle, largest in the middle of single support
    x_offset: float  # m, feet shifted forward against the planned CoM (constant)
    step_height: float  # m, largest swing foot lift
    sensor_control_ratio: float  # 0..1, share of the measured ZMP/CoM error fed to the observer
    double_support_ratio: float  # share of a step in double support
    crouching_down_phase_length: float  # s, special action -> walk posture transition
    starting_phase_length: float  # s, first double support (ZMP onto the first support foot)
    stopping_phase_length: float  # s, last double support (ZMP back between the feet)
    arm_factor: float  # rad/m, ShoulderPitch change per m of the opposite foot's x
    arms1: float  # rad, ShoulderRoll of both arms during the walk (left; right mirrored)
    zmp_smooth_phase: int  # frames, sensor feedback faded in after start / out before stop
    max_speed_x_forward: float  # m/s
    max_speed_x_back: float  # m/s (a magnitude)
    max_speed_y_left: float  # m/s
    max_speed_y_right: float  # m/s (a magnitude)
    max_speed_r: float  # rad/s
    max_speed_x_forward_omni: float  # m/s, forward limit while also walking sideways/turning
    step_duration: float  # s, two single + two double support phases (a left and a right step)
    foot_y_distance: float  # m, lateral distance of the feet (also the smallest one)
    stop_pos_threshold_x: float  # m, CoM within this of the ZMP to be stable to stop
    stop_pos_threshold_y: float  # m
    stop_speed_threshold_x: float  # m/s, CoM speed below this to be stable to stop
    stop_speed_threshold_y: float  # m/s
    zmp_left: tuple[float, float]  # m, single support ZMP in the left foot frame
    zmp_right: tuple[float, float]  # m, single support ZMP in the right foot frame
    out_filter_order: int  # joint output moving average over order + 1 frames (0: off)
    tilt_controller_params: tuple[float, float, float]  # GyroTilt PID on pitch: kp, ki, kd
    roll_controller_params: tuple[float, float, float]  # GyroTilt PID on roll: kp, ki, kd
    sensor_delay: int  # frames between a target ZMP and its FSR measurement
    hal_sensor_delay: int  # frames between commanded and measured joint angles
    max_foot_speed: float  # m/s, fastest a foot target may move relative to the torso
    fall_down_angle: float  # rad, body roll/tilt beyond which all motion stops
    polygon_left: tuple[float, float, float, float]  # m, y of the 4 ZMP control points, left foot
    polygon_right: tuple[float, float, float, float]  # m, right foot
    offset_left: tuple[float, float, float, float, float, float]  # rad, added to left leg joints
    offset_right: tuple[float, float, float, float, float, float]  # rad, right leg (the first,
    # HipYawPitch, is one motor with the left one: it must equal offsetLeft's first)
    walk_request_filter_len: int  # moving average over this many requests (1: off)
    acc_x_alpha: float  # 0..1, share of the accelerometer ZMP in the measured ZMP (x)
    max_acc_x: float  # m/s^2
    acc_delay_x: int  # frames: acceleration limited to max_acc for at most this long
    max_acc_y: float  # m/s^2
    acc_delay_y: int  # frames
    max_acc_r: float  # rad/s^2
    acc_delay_r: int  # frames
    speed_apply_delay: int  # frames: after a speed change, further changes wait this long
    leg_joint_hardness: float  # 0..1, leg joint stiffness
    height_polygon: tuple[float, float, float, float, float]  # x step_height: swing z polygon
    stand_roll_factor: float  # share of the lateral CoM shift in single support done by roll
    # --- engine keys (not in the report) ---
    swing_progress_polygon: tuple[float, float, float, float, float, float, float, float, float]
    # ^ share of the way (x, y, yaw) at the 9 swing B-spline control points, 0 .. 1
    arm_shoulder_pitch: float  # rad, ShoulderPitch with the feet side by side
    arm_elbow_yaw: float  # rad, left ElbowYaw (right mirrored)
    arm_elbow_roll: float  # rad, left ElbowRoll (right mirrored)
    arm_joint_hardness: float  # 0..1
    ankle_joint_hardness: float  # 0..1, AnklePitch and AnkleRoll (the later Nao Devils code
    # sets legJointHardness per joint): ankles that give way keep the support sole flat
    zmp_foot_margin: float  # m, ZMP control points stay this far inside the foot outline
    walk_to_tolerance_xy: float  # m, walk target reached
    walk_to_tolerance_r: float  # rad
    heading_control_gain: float  # 1/s, turn rate added per rad of heading behind the plan
    # (measured by the gyro's yaw rate while walking at a speed; 0: off)
    heading_control_max: float  # rad/s, largest turn rate the heading control adds
    step_adaptation_gain: float  # share of the measured capture point's sideways deviation
    # from the plan by which the landing feet move (sensor feedback; 0: off)
    step_adaptation_forward_gain: float  # the same forward
    step_adaptation_deadband: float  # m, capture point deviations up to this are walking noise
    rephase_hold_ticks: int  # most ticks a single support waits for the body to rock back
    # from outwards over its support foot (sensor feedback; 0: off)
    rephase_swing_tick: int  # the swing tick (1 = first of the single support) that waits
    rephase_deviation: float  # m, outwards capture point deviation beyond the deadband
    # from which it waits
    step_adaptation_inward: float  # m, how much closer than footYDistance an adapted landing
    # may come beside its support foot (sensor feedback; 0: off)
    ankle_strategy_gain: float  # share of the capture point's sideways deviation beyond the
    # deadband by which the reference ZMP of the single support moves towards it, within
    # the support foot (sensor feedback; 0: off)

    def __post_init__(self) -> None:
        for name in self.__struct_fields__:
            value = getattr(self, name)
            values = value if isinstance(value, tuple) else (value,)
            _check(_finite(*[float(v) for v in values]), camel_key(name), "finite")
        _check(0.0 <= self.foot_pitch <= 0.5, "footPitch", "in [0, 0.5] rad")
        _check(abs(self.x_offset) <= 0.05, "xOffset", "in [-0.05, 0.05] m")
        _check(0.0 < self.step_height <= 0.06, "stepHeight", "in (0, 0.06] m")
        _check(0.0 <= self.sensor_control_ratio <= 1.0, "sensorControlRatio", "in [0, 1]")
        _check(0.0 < self.double_support_ratio < 1.0, "doubleSupportRatio", "in (0, 1)")
        for key in ("crouching_down_phase_length", "starting_phase_length",
                    "stopping_phase_length"):
            _check(0.02 <= getattr(self, key) <= 5.0, camel_key(key), "in [0.02, 5] s")
        _check(self.zmp_smooth_phase >= 0, "zmpSmoothPhase", ">= 0 frames")
        for key in ("max_speed_x_forward", "max_speed_x_back", "max_speed_y_left",
                    "max_speed_y_right", "max_speed_x_forward_omni"):
            _check(0.0 < getattr(self, key) <= 1.0, camel_key(key), "in (0, 1] m/s")
        _check(self.max_speed_x_forward_omni <= self.max_speed_x_forward,
               "maxSpeedXForwardOmni", "<= maxSpeedXForward")
        _check(0.0 < self.max_speed_r <= 4.0, "maxSpeedR", "in (0, 4] rad/s")
        _check(0.1 <= self.step_duration <= 4.0, "stepDuration", "in [0.1, 4] s")
        _check(0.08 <= self.foot_y_distance <= 0.2, "footYDistance", "in [0.08, 0.2] m")
        for key in ("stop_pos_threshold_x", "stop_pos_threshold_y", "stop_speed_threshold_x",
                    "stop_speed_threshold_y", "max_foot_speed", "max_acc_x", "max_acc_y",
                    "max_acc_r", "walk_to_tolerance_xy", "walk_to_tolerance_r"):
            _check(getattr(self, key) > 0.0, camel_key(key), "> 0")
        _check(self.out_filter_order >= 0, "outFilterOrder", ">= 0")
        _check(0 <= self.sensor_delay <= 10, "sensorDelay", "in [0, 10] frames")
        _check(0 <= self.hal_sensor_delay <= 10, "halSensorDelay", "in [0, 10] frames")
        _check(0.0 < self.fall_down_angle < math.pi / 2.0, "fallDownAngle", "in (0, pi/2) rad")
        _check(self.walk_request_filter_len >= 1, "walkRequestFilterLen", ">= 1")
        _check(0.0 <= self.acc_x_alpha <= 1.0, "accXAlpha", "in [0, 1]")
        for key in ("acc_delay_x", "acc_delay_y", "acc_delay_r"):
            _check(getattr(self, key) >= 1, camel_key(key), ">= 1 frame")
        _check(self.speed_apply_delay >= 0, "speedApplyDelay", ">= 0 frames")
        _check(0.0 <= self.leg_joint_hardness <= 1.0, "legJointHardness", "in [0, 1]")
        _check(0.0 <= self.arm_joint_hardness <= 1.0, "armJointHardness", "in [0, 1]")
        _check(0.0 <= self.ankle_joint_hardness <= 1.0, "ankleJointHardness", "in [0, 1]")
        _check(self.height_polygon[0] == 0.0, "heightPolygon",
               "starting with 0 (the foot leaves and reaches the floor)")
        _check(all(0.0 <= v <= 2.0 for v in self.height_polygon), "heightPolygon",
               "in [0, 2] (times stepHeight)")
        _check(0.0 <= self.stand_roll_factor <= 1.0, "standRollFactor", "in [0, 1]")
        progress = self.swing_progress_polygon
        _check(progress[0] == 0.0 and progress[-1] == 1.0, "swingProgressPolygon",
               "from 0 to 1")
        _check(all(b >= a for a, b in zip(progress, progress[1:])), "swingProgressPolygon",
               "non-decreasing")
        _check(all(v == 1.0 for v in progress[5:]), "swingProgressPolygon",
               "1 from the 6th point on (the foot reaches its x/y target before the single "
               "support ends)")
        _check(0.0 <= self.zmp_foot_margin <= 0.03, "zmpFootMargin", "in [0, 0.03] m")
        _check(0.0 <= self.heading_control_gain <= 2.0, "headingControlGain", "in [0, 2] 1/s")
        _check(0.0 <= self.heading_control_max <= 0.5, "headingControlMax", "in [0, 0.5] rad/s")
        _check(0.0 <= self.step_adaptation_gain <= 2.0, "stepAdaptationGain", "in [0, 2]")
        _check(0.0 <= self.step_adaptation_forward_gain <= 2.0, "stepAdaptationForwardGain",
               "in [0, 2]")
        _check(0.0 <= self.step_adaptation_deadband <= 0.1, "stepAdaptationDeadband",
               "in [0, 0.1] m")
        _check(0 <= self.rephase_hold_ticks <= 50, "rephaseHoldTicks", "in [0, 50] frames")
        single_support_ticks = self.single_support_ticks(MOTION_TICK_S)
        _check(1 <= self.rephase_swing_tick < single_support_ticks, "rephaseSwingTick",
               f"in [1, {single_support_ticks}) (the single support's ticks of 10 ms)")
        _check(0.0 <= self.rephase_deviation <= 0.1, "rephaseDeviation", "in [0, 0.1] m")
        _check(0.0 <= self.step_adaptation_inward <= 0.03
               and self.foot_y_distance - self.step_adaptation_inward >= 0.08,
               "stepAdaptationInward", "in [0, 0.03] m, with footYDistance less it at least "
               "0.08 m (the foot centres are 78 mm apart when the inner edges touch)")
        _check(0.0 <= self.ankle_strategy_gain <= 2.0, "ankleStrategyGain", "in [0, 2]")
        for key in ("polygon_left", "polygon_right"):
            _check(all(abs(v) <= 0.03 for v in getattr(self, key)), camel_key(key),
                   "within 0.03 m")
        for key in ("zmp_left", "zmp_right"):
            x, y = getattr(self, key)
            _check(-0.03 <= x <= 0.06 and abs(y) <= 0.03, camel_key(key),
                   "inside the foot (x in [-0.03, 0.06], |y| <= 0.03 m)")
        for key in ("offset_left", "offset_right"):
            _check(all(abs(v) <= 0.2 for v in getattr(self, key)), camel_key(key),
                   "within 0.2 rad")
        _check(self.offset_right[0] == self.offset_left[0], "offsetRight",
               "starting with offsetLeft's first value (HipYawPitch is one motor)")

    # Derived timing (ticks of dt).
    def step_ticks(self, dt: float) -> int:
        """Ticks of one step (half of stepDuration)."""
        return max(2, round(self.step_duration / 2.0 / dt))

    def double_support_ticks(self, dt: float) -> int:
        return max(1, min(self.step_ticks(dt) - 1,
                          round(self.double_support_ratio * self.step_ticks(dt))))

    def single_support_ticks(self, dt: float) -> int:
        return self.step_ticks(dt) - self.double_support_ticks(dt)


# --------------------------------------------------------------------------- ZMP/IP controller
class ZmpControllerParams(Struct, frozen=True, forbid_unknown_fields=True,
                          rename={"ql": "Ql", "ro": "RO", "r": "R", "qx": "Qx", "qe": "Qe",
                                  "n": "N"}):
    """The ZMP/IP controller (report appendix C.2, NaoNG.m)."""

    g: float  # m/s^2
    zh: float  # m, CoM height over the ground
    dt: float  # s, one frame
    r: float  # weight of the input (ZMP rate) increment
    qx: float  # weight of the CoM position increment
    qe: float  # weight of the ZMP tracking error
    n: int  # preview length in frames
    ql: tuple[float, float, float]  # observer process weights (CoM, CoM speed, ZMP)
    ro: tuple[float, float]  # observer measurement weights (CoM, ZMP)

    def __post_init__(self) -> None:
        for name in self.__struct_fields__:
            value = getattr(self, name)
            values = value if isinstance(value, tuple) else (value,)
            _check(_finite(*[float(v) for v in values]), _CONTROLLER_NAMES[name], "finite")
        _check(9.0 < self.g < 10.5, "g", "in (9, 10.5) m/s^2")
        _check(0.1 <= self.zh <= 0.4, "zh", "in [0.1, 0.4] m")
        _check(abs(self.dt - MOTION_TICK_S) < 1e-9, "dt", "0.01 s (the motion tick)")
        _check(self.r > 0.0, "R", "> 0")
        _check(self.qx >= 0.0, "Qx", ">= 0")
        _check(self.qe > 0.0, "Qe", "> 0")
        _check(20 <= self.n <= 300, "N", "in [20, 300] frames")
        _check(all(v >= 0.0 for v in self.ql) and any(v > 0.0 for v in self.ql), "Ql",
               ">= 0 and not all 0")
        _check(all(v > 0.0 for v in self.ro), "RO", "> 0")


_CONTROLLER_NAMES = {"g": "g", "zh": "zh", "dt": "dt", "r": "R", "qx": "Qx", "qe": "Qe",
                     "n": "N", "ql": "Ql", "ro": "RO"}


# --------------------------------------------------------------------------- kick
class KickParams(Struct, frozen=True, forbid_unknown_fields=True, rename="camel"):
    """The dynamic kick (phases lean, prepare, execute, prepare back, lean back)."""

    lean_duration: float  # s, CoM onto the standing foot
    prepare_duration: float  # s, kicking foot to the point before the ball
    prepare_back_duration: float  # s, back to the pose after lean
    lean_back_duration: float  # s, back to standing on both feet
    lean_roll_front: float  # rad, extra body roll towards the standing foot, front kick
    lean_roll_side: float  # rad, side kick
    com_offset_y: float  # m, CoM target inwards of the standing foot's ankle (lean)
    com_offset_x: float  # m, CoM target forward of the standing foot's ankle
    com_height_drop: float  # m, CoM lowered while standing on one leg (reach)
    lift_height: float  # m, kicking sole above the floor while preparing
    strike_height: float  # m, kicking sole above the floor when it hits the ball
    back_swing_height: float  # m, kicking sole above the floor at the back-swing
    back_swing_pitch: float  # rad, kicking foot's toes down at the back-swing
    prepare_distance: float  # m, foot contact point to ball centre before the strike
    side_prepare_distance: float  # m, the same for side kicks
    follow_through: float  # m, strike continues this far past the ball centre
    foot_contact_front: float  # m, front kick: contact point ahead of the ankle
    foot_contact_side: float  # m, side kick: contact point inwards of the ankle
    foot_contact_side_ahead: float  # m, side kick: contact point ahead of the ankle
    front_contact_shift_max: float  # m, front kick: contact moved sideways on the toes at most
    strike_lean_back: float  # rad, front kick: torso leaned back over the strike
    side_strike_roll: float  # rad, side kick: torso rolled away from the ball's way
    ball_radius: float  # m
    front_angle_max: float  # rad, front kick directions 0 .. this
    side_angle_min: float  # rad, side kick directions this .. side_angle_max
    side_angle_max: float  # rad
    max_reach_x: float  # m, kicking ankle at most this far ahead of the standing ankle
    max_reach_y: float  # m, and at most this far sideways (kick side) or inwards
    max_reach_back: float  # m, and at most this far behind it (back-swing)
    min_foot_distance: float  # m, kicking ankle never closer than this to the standing one
    leg_joint_hardness: float  # 0..1
    default_strike_speed: float  # m/s, strike speed when none is requested
    max_strike_speed: float  # m/s
    strike_joint_speed: float  # rad/s, the swinging pitch joints' speed (front kick strike)
    strike_roll_speed: float  # rad/s, the swinging roll joints' speed (side kick strike)

    def __post_init__(self) -> None:
        for name in self.__struct_fields__:
            _check(math.isfinite(getattr(self, name)), camel_key(name), "finite")
        for key in ("lean_duration", "prepare_duration", "prepare_back_duration",
                    "lean_back_duration"):
            _check(0.05 <= getattr(self, key) <= 3.0, camel_key(key), "in [0.05, 3] s")
        _check(0.0 <= self.com_height_drop <= 0.05, "comHeightDrop", "in [0, 0.05] m")
        for key in ("lean_roll_front", "lean_roll_side"):
            _check(abs(getattr(self, key)) <= 0.3, camel_key(key), "within 0.3 rad")
        _check(abs(self.com_offset_y) <= 0.03 and abs(self.com_offset_x) <= 0.04,
               "comOffsetY/comOffsetX", "inside the foot (|y| <= 0.03, |x| <= 0.04 m)")
        _check(0.0 <= self.strike_height <= 0.08, "strikeHeight", "in [0, 0.08] m")
        _check(self.strike_height <= self.lift_height <= 0.1, "liftHeight",
               "in [strikeHeight, 0.1] m")
        _check(0.0 <= self.back_swing_height <= 0.15, "backSwingHeight", "in [0, 0.15] m")
        _check(0.0 <= self.back_swing_pitch <= 1.5, "backSwingPitch", "in [0, 1.5] rad")
        _check(0.0 <= self.max_reach_back <= 0.12, "maxReachBack", "in [0, 0.12] m")
        for key in ("prepare_distance", "side_prepare_distance"):
            _check(0.02 <= getattr(self, key) <= 0.2, camel_key(key), "in [0.02, 0.2] m")
        _check(0.0 <= self.follow_through <= 0.15, "followThrough", "in [0, 0.15] m")
        _check(0.0 <= self.foot_contact_front <= 0.1, "footContactFront", "in [0, 0.1] m")
        _check(0.0 <= self.foot_contact_side <= 0.05, "footContactSide", "in [0, 0.05] m")
        _check(0.0 <= self.foot_contact_side_ahead <= 0.1, "footContactSideAhead",
               "in [0, 0.1] m (the toes are 0.1 m ahead of the ankle)")
        _check(0.0 <= self.front_contact_shift_max <= 0.039, "frontContactShiftMax",
               "in [0, 0.039] m (the toe face's inner edge)")
        _check(0.0 <= self.strike_lean_back <= 0.3, "strikeLeanBack", "in [0, 0.3] rad")
        _check(0.0 <= self.side_strike_roll <= 0.2, "sideStrikeRoll", "in [0, 0.2] rad")
        _check(0.0 < self.ball_radius <= 0.1, "ballRadius", "in (0, 0.1] m")
        _check(0.0 <= self.front_angle_max < self.side_angle_min <= self.side_angle_max
               <= math.pi / 2.0, "frontAngleMax/sideAngleMin/sideAngleMax",
               "0 <= front max < side min <= side max <= pi/2")
        _check(0.0 < self.max_reach_x <= 0.2 and 0.0 < self.max_reach_y <= 0.25,
               "maxReachX/maxReachY", "in (0, 0.2] / (0, 0.25] m")
        _check(0.06 <= self.min_foot_distance <= 0.2, "minFootDistance", "in [0.06, 0.2] m")
        _check(0.0 <= self.leg_joint_hardness <= 1.0, "legJointHardness", "in [0, 1]")
        _check(0.0 < self.default_strike_speed <= self.max_strike_speed <= 5.0,
               "defaultStrikeSpeed/maxStrikeSpeed", "0 < default <= max <= 5 m/s")
        _check(0.5 <= self.strike_joint_speed <= 7.0, "strikeJointSpeed",
               "in [0.5, 7] rad/s (the pitch servos' top speed: 6.4 rad/s)")
        _check(0.5 <= self.strike_roll_speed <= 4.5, "strikeRollSpeed",
               "in [0.5, 4.5] rad/s (the roll servos' top speed: 4.2 rad/s)")


# --------------------------------------------------------------------------- loading
def camel_key(name: str) -> str:
    """The file's key of a parameter field (``ankle_p`` -> ``ankleP``)."""
    head, *rest = name.split("_")
    return head + "".join(part[:1].upper() + part[1:] for part in rest)


def read_json(path: Path | str) -> Any:
    """The decoded JSON of a parameter file (errors name the file)."""
    path = Path(path)
    try:
        return msgspec.json.decode(path.read_bytes())
    except OSError as error:
        raise MotionParameterError(f"{path}: cannot read ({error.strerror})") from None
    except msgspec.DecodeError as error:
        raise MotionParameterError(f"{path}: not valid JSON ({error})") from None


def convert(kind: type[T], data: Any, source: str) -> T:
    """``data`` as ``kind``, strictly; errors name the source and the key."""
    if not isinstance(data, Mapping):
        raise MotionParameterError(f"{source}: {kind.__name__}: expected an object, "
                                   f"got {type(data).__name__}")
    try:
        return msgspec.convert(data, kind, strict=True)
    except msgspec.ValidationError as error:
        raise MotionParameterError(f"{source}: {kind.__name__}: {error}") from None


def load(kind: type[T], path: Path | str, overrides: Mapping[str, Any] | None = None,
         override_source: str = "overrides") -> T:
    """The parameter file ``path`` (complete, strict) with ``overrides`` merged in."""
    value = convert(kind, read_json(path), str(path))
    if overrides:
        if not isinstance(overrides, Mapping):
            raise MotionParameterError(f"{override_source}: {kind.__name__}: expected an "
                                       f"object, got {type(overrides).__name__}")
        merged = merge_overrides(msgspec.to_builtins(value), overrides)
        value = convert(kind, merged, f"{override_source} (over {path})")
    return value


def replace(value: T, **changes: Any) -> T:
    """A copy of a parameter struct with some fields changed, validated again."""
    kind = type(value)
    merged = msgspec.to_builtins(value)
    encode = {name: _encoded_name(kind, name) for name in changes}
    for name, new in changes.items():
        merged[encode[name]] = new
    return convert(kind, merged, "replace")


def _encoded_name(kind: type, name: str) -> str:
    info = msgspec.structs.fields(kind)
    for field in info:
        if field.name == name:
            return field.encode_name
    raise MotionParameterError(f"{kind.__name__}: no parameter {name!r}")


def load_walking(path: Path | str = WALKING_FILE,
                 overrides: Mapping[str, Any] | None = None) -> WalkingParams:
    return load(WalkingParams, path, overrides)


def load_controller(path: Path | str = CONTROLLER_FILE,
                    overrides: Mapping[str, Any] | None = None) -> ZmpControllerParams:
    return load(ZmpControllerParams, path, overrides)


def load_kick(path: Path | str = KICK_FILE,
              overrides: Mapping[str, Any] | None = None) -> KickParams:
    return load(KickParams, path, overrides)
