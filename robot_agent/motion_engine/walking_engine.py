"""The Dortmund-style walking engine: one call per 10 ms motion tick.

Pipeline of a tick (report 2.1, figure 2.1):

1. fall check: body roll or tilt beyond ``fallDownAngle`` stops all motion (joints held,
   stiffness 0, plan reset) until :meth:`WalkingEngine.reset`;
2. pattern generator: the request -> footsteps -> this tick's plan sample and the
   reference ZMP of the preview (walking-engine frame, reset to the robot's pose when a
   walk starts);
3. ZMP/IP controller: the CoM for this tick, with the observer fed by the CoM measured
   through forward kinematics of the measured joint angles and the ZMP measured by the
   FSRs (both put into the walking-engine frame by the planned foot poses, report eq.
   2.7/2.8), times ``sensorControlRatio`` faded in over ``zmpSmoothPhase`` frames;
4. swing leg B-spline for the lifted foot; feet in the robot frame by eq. 2.3,
   P_robot = P_global - R_ref + R_local (R_local: the CoM in the torso frame from the
   last commanded angles), body yaw the mean of the feet, roll/tilt from the GyroTilt PID
   (gyro rates in, damping) and ``standRollFactor``; feet shifted by ``xOffset``; foot
   targets move at most ``maxFootSpeed`` relative to the torso;
5. closed-form IK with the shared HipYawPitch (mixed by the support share), leg offsets,
   arm swing from the opposite foot's x relative to the middle of the feet (``armFactor``;
   ``arms1`` the ShoulderRoll), joint limits, a moving-average
   output filter (``outFilterOrder``), stiffness (``legJointHardness``, the ankles
   ``ankleJointHardness``);
6. the planned body motion: the CoM's ground point and the body yaw, as a displacement in
   the robot frame over this tick (``torso_delta``, what drives the kinematic world body),
   its integral (odometry), and the after-preview pose relative to the robot now;
7. heading control (speed requests, ``headingControlGain``): the gyro's yaw rate minus
   the planned turn, integrated, corrects the turn of the steps planned from now on;
8. step adaptation (``stepAdaptationGain``, ``stepAdaptationForwardGain``, off by
   default): the capture point's deviation, from the body lean and its rate, moves this
   step's landing and the later ones (right after 2, before the controller); re-phasing
   (``rephaseHoldTicks``, off by default): while that deviation points outwards over the
   support foot, the single support waits for the body to rock back (the plan holds); the
   ankle strategy (``ankleStrategyGain``, off by default) moves the reference ZMP of the
   single supports in the preview the controller of 3 sees towards the same deviation,
   each within its support foot.

Units: SI inside (m, rad, s); robot frame x forward, y left.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from robot_agent.motion_engine import kinematics as kin
from robot_agent.motion_engine import nao_model as nao
from robot_agent.motion_engine import poses
from robot_agent.motion_engine import zmp_reference as zref
from robot_agent.motion_engine.parameters import (
    WALKING_FILE,
    WalkingParams,
    ZmpControllerParams,
    load_walking,
)
from robot_agent.motion_engine.pattern_generator import (
    DOUBLE,
    SINGLE,
    STAND,
    PatternGenerator,
    PlanSample,
    Speed,
    WalkRequest,
)
from robot_agent.motion_engine.poses import Pose
from robot_agent.motion_engine.swing_leg import SwingTrajectory
from robot_agent.motion_engine.zmp_controller import ZmpIpController

HEAD_STIFFNESS = 0.8
_JOINT_MIN = nao.JOINT_MIN.tolist()
_JOINT_MAX = nao.JOINT_MAX.tolist()
_ANTI_WINDUP = 0.2  # rad, bound of the GyroTilt PID integral
HEADING_START_STEPS = 2  # heading control integrates from the step after these
ADAPT_UNTIL = 0.9  # share of the single support in which step adaptation moves the landing
ADAPT_MIN_M = 0.002  # smaller landing changes are not worth re-planning the queue
LEAN_MEAN_S = 1.0  # time constant of the walk's own mean lean, which step adaptation ignores
GYRO_FILTER = 0.3  # first-order low-pass of the gyro rates into the GyroTilt PID (per tick)


@dataclass(frozen=True)
class WalkSensors:
    """What the walking engine may read from the robot (all optional).

    gyro: (roll rate, tilt rate) rad/s; body_angles: (roll, tilt) rad;
    joint_angles: 26 measured angles (nao_model.JOINT_NAMES order);
    fsr_left / fsr_right: 4 forces (kg-force) at nao_model.FSR_LEFT / FSR_RIGHT;
    acceleration: (x, y, z) m/s^2 in the torso frame; yaw_rate: the gyro's z rate.
    """

    gyro: tuple[float, float] | None = None
    body_angles: tuple[float, float] | None = None
    joint_angles: np.ndarray | None = None
    fsr_left: tuple[float, float, float, float] | None = None
    fsr_right: tuple[float, float, float, float] | None = None
    acceleration: tuple[float, float, float] | None = None
    yaw_rate: float | None = None  # gyro z, rad/s (heading control)


NO_SENSORS = WalkSensors()


class SensorAdapter:
    """Turns each tick's readings into WalkSensors, with an :class:`InertialFilter` for
    the body angles (``adapter(joint_angles, joint_names, accelerometer, gyro, fsr_left,
    fsr_right)``, arguments as :func:`walk_sensors`)."""

    def __init__(self, dt: float = 0.01) -> None:
        self.inertial = InertialFilter(dt)

    def __call__(self, joint_angles=None, joint_names=None, accelerometer=None, gyro=None,
                 fsr_left=None, fsr_right=None) -> WalkSensors:
        angles = self.inertial.update(accelerometer, gyro)
        return walk_sensors(joint_angles, joint_names, accelerometer, gyro, fsr_left,
                            fsr_right, body_angles=angles)
MIN_FSR_TOTAL = 0.5  # kg-force on both feet together below which the robot is not standing


def body_angles_from_accelerometer(acceleration: tuple[float, float, float]
                                   ) -> tuple[float, float]:
    """(roll, tilt) of the torso from the measured gravity (torso frame, +g up at rest):
    quasi-static, good enough to tell upright from fallen. Tilt > 0: leaning forward."""
    ax, ay, az = acceleration
    return (math.atan2(ay, az), math.atan2(-ax, math.hypot(ay, az)))


class InertialFilter:
    """Body roll and tilt from gyro and accelerometer: a complementary filter.

    The gyro rates are integrated (fast, drifting), the angles of the measured gravity
    correct them with ``time_constant`` (slow, but disturbed by every foot impact: taken
    alone they would report a fall on a normal step). Accelerometer readings far from 1 g
    (more than 30 % off) are not used.
    """

    def __init__(self, dt: float = 0.01, time_constant: float = 0.5) -> None:
        self.dt = dt
        self.rate = min(1.0, dt / time_constant)
        self.angles: tuple[float, float] | None = None

    def update(self, accelerometer, gyro) -> tuple[float, float] | None:
        acc = None if accelerometer is None else tuple(float(v) for v in accelerometer)
        if self.angles is None:
            if acc is None:
                return None
            self.angles = body_angles_from_accelerometer(acc)  # type: ignore[arg-type]
            return self.angles
        roll, tilt = self.angles
        if gyro is not None:
            gx, gy, gz = (float(v) for v in gyro)
            # Euler angle rates (roll about x, then tilt about y) from the body rates.
            c = math.cos(tilt)
            roll += (gx + (gy * math.sin(roll) + gz * math.cos(roll)) * math.tan(tilt)
                     if abs(c) > 1e-3 else gx) * self.dt
            tilt += (gy * math.cos(roll) - gz * math.sin(roll)) * self.dt
        if acc is not None:
            g = math.sqrt(acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2])
            if 0.7 * 9.81 < g < 1.3 * 9.81 or gyro is None:
                measured_roll, measured_tilt = body_angles_from_accelerometer(acc)  # type: ignore[arg-type]
                roll += self.rate * math.remainder(measured_roll - roll, 2.0 * math.pi)
                tilt += self.rate * (measured_tilt - tilt)
        self.angles = (roll, tilt)
        return self.angles


def walk_sensors(joint_angles=None, joint_names=None, accelerometer=None, gyro=None,
                 fsr_left=None, fsr_right=None,
                 body_angles: tuple[float, float] | None = None) -> WalkSensors:
    """WalkSensors from SensorFrame-style readings: joint angles in ``joint_names`` order
    (e.g. world_sim's 24 joints), accelerometer m/s^2 and gyro rad/s as (x, y, z) in the
    torso frame, FSRs in kg-force (front-left, front-right, rear-left, rear-right). Empty
    or missing readings are left out. ``body_angles``: (roll, tilt) from an
    :class:`InertialFilter` (use one: the raw accelerometer is no fall detector)."""
    joints = None
    if joint_angles is not None and len(joint_angles) and joint_names is not None:
        joints = nao.from_names(joint_angles, joint_names)
    acc = tuple(float(v) for v in accelerometer) if accelerometer is not None else None
    return WalkSensors(
        gyro=(float(gyro[0]), float(gyro[1])) if gyro is not None else None,
        yaw_rate=float(gyro[2]) if gyro is not None and len(gyro) > 2 else None,
        body_angles=body_angles,
        joint_angles=joints,
        fsr_left=tuple(fsr_left) if fsr_left is not None and len(fsr_left) == 4 else None,  # type: ignore[arg-type]
        fsr_right=tuple(fsr_right) if fsr_right is not None and len(fsr_right) == 4 else None,  # type: ignore[arg-type]
        acceleration=acc)  # type: ignore[arg-type]


@dataclass(frozen=True)
class WalkFrame:
    """The walking engine's output for one tick (SI units)."""

    joints: np.ndarray  # 26 target angles (rad)
    stiffness: np.ndarray  # 26 values 0 .. 1
    torso_delta: Pose  # planned body displacement over this tick, robot frame
    odometry: Pose  # integral of torso_delta (heading wrapped)
    speed: Speed  # the executing step's planned speed (robot frame)
    standing: bool  # no step executing or planned
    stable_to_stop: bool  # standing and the CoM at rest: another motion may take over
    after_preview: Pose  # where the robot will be when a new request takes effect
    fallen: bool
    reachable: bool  # the IK met both foot targets
    foot_speed_limited: bool
    phase: int  # pattern_generator.STAND / DOUBLE / SINGLE
    support: int  # SINGLE: support side
    com: tuple[float, float]  # planned CoM, walking-engine frame
    zmp_ref: tuple[float, float]  # reference ZMP, walking-engine frame
    zmp: tuple[float, float]  # controller's ZMP, walking-engine frame
    step: int


class WalkingEngine:
    """See the module doc. ``tick`` once per 10 ms with the latest request."""

    def __init__(self, params: WalkingParams | None = None,
                 controller: ZmpIpController | None = None,
                 controller_params: ZmpControllerParams | None = None) -> None:
        self.params = params if params is not None else load_walking(WALKING_FILE)
        if controller is None:
            controller = ZmpIpController(controller_params)
        self.controller = controller
        self.dt = controller.params.dt
        self.zh = controller.params.zh
        self.g = controller.params.g
        self.pattern = PatternGenerator(self.params, controller.preview_length, self.dt)
        self.swing = SwingTrajectory(self.params, self.pattern.ss_ticks)
        self._filter: deque[list[float]] = deque(maxlen=self.params.out_filter_order + 1)
        self.reset()

    # ----------------------------------------------------------------------- state
    def reset(self) -> None:
        """Stand in the walking posture at the origin of a fresh walking-engine frame."""
        p = self.params
        self.pattern = PatternGenerator(p, self.controller.preview_length, self.dt)
        rest = self.pattern.rest_pose()
        self.controller.reset((rest[0], rest[1]))
        self.fallen = False
        self.odometry: Pose = poses.ZERO
        self._fade = 0.0
        self._tilt = [0.0, 0.0, 0.0]  # integral, last rate, output (pitch)
        self._roll = [0.0, 0.0, 0.0]
        self._feet_t: list[tuple[float, float, float]] | None = None
        self._com_local: tuple[float, float, float] = (0.0, 0.0, -0.05)
        self._joints = self._stand_posture()
        self._filter.clear()
        self._pose = self._robot_pose((rest[0], rest[1]), rest[2])
        self._request = WalkRequest()
        self._heading_error = 0.0
        self._adapted_phase = STAND
        self._adapted_field = (0.0, 0.0)
        self._lean_mean_robot = (0.0, 0.0)
        self._held_ticks = 0  # ticks the executing single support waited (re-phasing)
        self._deviation_robot = (0.0, 0.0)  # capture point beyond the deadband, robot frame

    def _stand_posture(self) -> np.ndarray:
        """Joint angles standing on the rest feet with the CoM at zh (fixed point of the
        CoM model), also setting R_local."""
        left, right = self.pattern.feet
        rest = self.pattern.rest_pose()
        joints: list[float] = [0.0] * nao.NUM_JOINTS
        for _ in range(12):
            joints, _, _ = self._solve(rest[:2], rest[2], (0.0, 0.0),
                                          (left[0], left[1], 0.0, left[2], 0.0),
                                          (right[0], right[1], 0.0, right[2], 0.0), 0.5)
            self._com_local = kin.center_of_mass_list(joints)
        self._feet_t = None
        self._stand = np.array(joints)
        return joints

    def stand_joints(self) -> np.ndarray:
        """The walk's standing posture (what other motions hand over to)."""
        return self._stand.copy()

    def _robot_pose(self, com: tuple[float, float], yaw: float) -> Pose:
        return (com[0], com[1], yaw)

    # ----------------------------------------------------------------------- requests
    def request_stand(self) -> None:
        self._request = WalkRequest("stand")
        self.pattern.set_request(self._request)

    def request_speed(self, vx: float, vy: float, vr: float) -> None:
        """Walk at (m/s, m/s, rad/s) in the robot frame (clipped to the limits)."""
        self._request = WalkRequest("speed", (vx, vy, vr))
        self.pattern.set_request(self._request)

    def request_target(self, target_robot: Pose) -> None:
        """Walk to a pose given relative to the robot now (m, m, rad)."""
        target = poses.compose(self._pose, target_robot)
        self._request = WalkRequest("target", target=target)
        self.pattern.set_request(self._request)

    def target_robot(self) -> Pose | None:
        """The walk target relative to the robot now (None without one)."""
        target = self.pattern.request.target
        if self.pattern.request.kind != "target" or target is None:
            return None
        return poses.relative(self._pose, target)

    @property
    def pose(self) -> Pose:
        """The robot's planned pose (CoM ground point, body yaw) in the walking-engine frame."""
        return self._pose

    # ----------------------------------------------------------------------- one tick
    def tick(self, sensors: WalkSensors = NO_SENSORS, head: tuple[float, float] = (0.0, 0.0),
             ) -> WalkFrame:
        p = self.params
        if not self.fallen and sensors.body_angles is not None:
            roll, tilt = sensors.body_angles
            if max(abs(roll), abs(tilt)) > p.fall_down_angle:
                self._fall()
        if self.fallen:
            return self._fallen_frame(head)

        if self.pattern.will_start():
            self._rebase()
        sample = self._adapt_step(self.pattern.tick(), sensors)
        walking = sample.phase != STAND or not self.pattern.is_standing()
        self._heading_control(sample, sensors.yaw_rate, walking)
        fade_step = 1.0 / max(p.zmp_smooth_phase, 1)
        self._fade = min(1.0, self._fade + fade_step) if walking else max(0.0,
                                                                           self._fade - fade_step)
        ratio = p.sensor_control_ratio * self._fade
        measurement = self._measure(sample, sensors) if ratio > 0.0 else None
        state = self.controller.step(self._ankle_strategy(sample), measurement, ratio,
                                     p.sensor_delay, p.hal_sensor_delay)
        com = (float(state[0, 0]), float(state[0, 1]))

        left, right = self._feet(sample)
        yaw = left[3] + poses.wrap(right[3] - left[3]) / 2.0
        tilt_corr, roll_corr = self._gyro_tilt(sensors.gyro)
        roll_corr += self._stand_roll(sample, com, yaw)
        joints, reachable, _ = self._solve(com, yaw, (roll_corr, tilt_corr), left, right,
                                           sample.left_weight, head)
        limited = self._foot_speed_limited
        self._joints = joints
        self._com_local = kin.center_of_mass_list(joints)
        out = self._output_filter(joints)

        pose = self._robot_pose(com, yaw)
        delta = poses.relative(self._pose, pose)
        self._pose = pose
        self.odometry = poses.wrapped(poses.compose(self.odometry, delta))
        standing = self.pattern.is_standing()
        frame = WalkFrame(
            joints=out, stiffness=self._stiffness(), torso_delta=delta,
            odometry=self.odometry, speed=sample.speed, standing=standing,
            stable_to_stop=standing and self._at_rest(state, sample),
            after_preview=poses.relative(pose, self.pattern.after_preview_pose()),
            fallen=False, reachable=reachable, foot_speed_limited=limited,
            phase=sample.phase, support=sample.support, com=com, zmp_ref=sample.zmp,
            zmp=(float(state[2, 0]), float(state[2, 1])), step=sample.step)
        return frame

    # ----------------------------------------------------------------------- pieces
    def _rebase(self) -> None:
        """A walk starts: the robot's pose becomes the walking-engine frame's origin."""
        transform = poses.inverse(self._pose)
        self.pattern.rebase(transform)
        c, s = math.cos(transform[2]), math.sin(transform[2])
        self.controller.transform(np.array([[c, -s], [s, c]]), np.array(transform[:2]))
        self._pose = poses.compose(transform, self._pose)

    def _heading_control(self, sample: PlanSample, yaw_rate: float | None,
                         walking: bool) -> None:
        """Heading control while walking at a speed: the gyro's yaw rate against the
        step's planned turn, integrated, turned into a correction of the steps still to be
        planned (so it acts a preview later). Feet slip in yaw, so without it a straight
        walk drifts and a turn goes too fast (on the DART Nao: 0.54 rad/s for 0.5 asked
        while also walking, 61.6 deg/s for 60 on the spot)."""
        p = self.params
        if (yaw_rate is None or p.heading_control_gain == 0.0 or not walking
                or self._request.kind != "speed"):
            self._heading_error = 0.0
            self.pattern.heading_correction = 0.0
            return
        if sample.step <= HEADING_START_STEPS:
            return  # the body only starts turning: its lag is no slip to correct
        self._heading_error += (yaw_rate - sample.speed[2]) * self.dt
        limit = p.heading_control_max
        correction = -p.heading_control_gain * self._heading_error
        self.pattern.heading_correction = min(max(correction, -limit), limit)

    def _adapt_step(self, sample: PlanSample, sensors: WalkSensors) -> PlanSample:
        """Step adaptation (sensor feedback, ``stepAdaptationGain``): from a landing until
        shortly before the next, the capture point's deviation from the plan, measured by the
        body's lean and its rate (the robot tipping over its support foot as a whole,
        which the joint angles do not see: x_cp - x_plan = zh (lean + rate / omega),
        omega = sqrt(g / zh), less the walk's own mean lean, averaged over LEAN_MEAN_S
        while within the deadband), beyond ``stepAdaptationDeadband`` and times the gain
        (sideways ``stepAdaptationGain``, forward ``stepAdaptationForwardGain``),
        moves this step's landing and all planned after it (the pattern generator keeps
        them feasible and re-plans the reference ZMP with them). Returns the sample to
        execute now."""
        p = self.params
        if sample.phase != SINGLE and self._adapted_phase == SINGLE:
            self._adapted_field = (0.0, 0.0)  # the foot landed: the next landing adapts anew
        self._adapted_phase = sample.phase
        if sample.phase != SINGLE:
            self._held_ticks = 0
        self._deviation_robot = (0.0, 0.0)
        if (p.step_adaptation_gain == p.step_adaptation_forward_gain == p.ankle_strategy_gain
                == 0.0 and p.rephase_hold_ticks == 0
                or sample.phase == STAND
                or sensors.body_angles is None or sensors.gyro is None):
            return sample
        roll, tilt = sensors.body_angles
        roll_rate, tilt_rate = self._roll[1], self._tilt[1]  # low-passed (foot impacts)
        omega = math.sqrt(self.g / self.zh)
        lean_robot = (self.zh * (tilt + tilt_rate / omega), -self.zh * (roll + roll_rate / omega))
        mean = self._lean_mean_robot
        deviation_robot = (lean_robot[0] - mean[0], lean_robot[1] - mean[1])
        band = p.step_adaptation_deadband
        if max(abs(deviation_robot[0]), abs(deviation_robot[1])) < band:
            rate = self.dt / LEAN_MEAN_S  # the walk's own lean, learnt while undisturbed
            self._lean_mean_robot = (mean[0] + rate * deviation_robot[0],
                                     mean[1] + rate * deviation_robot[1])
        self._deviation_robot = (math.copysign(max(0.0, abs(deviation_robot[0]) - band),
                                               deviation_robot[0]),
                                 math.copysign(max(0.0, abs(deviation_robot[1]) - band),
                                               deviation_robot[1]))
        self._rephase(sample, self._deviation_robot[1])
        if p.step_adaptation_gain == p.step_adaptation_forward_gain == 0.0:
            return sample
        if sample.phase == SINGLE and sample.swing_tick > ADAPT_UNTIL * self.pattern.ss_ticks:
            return sample
        wanted_robot = [gain * d for gain, d in
                        zip((p.step_adaptation_forward_gain, p.step_adaptation_gain),
                            self._deviation_robot)]
        c, s = math.cos(self._pose[2]), math.sin(self._pose[2])
        applied = self._adapted_field
        applied_robot = (c * applied[0] + s * applied[1], -s * applied[0] + c * applied[1])
        # The landing only moves further out: a lean that eases within the step (the
        # robot rocking back) does not take the catching step back.
        for axis in (0, 1):
            if abs(wanted_robot[axis]) <= abs(applied_robot[axis]):
                wanted_robot[axis] = applied_robot[axis]
        wx, wy = wanted_robot
        wanted_field = (c * wx - s * wy, s * wx + c * wy)
        increment = (wanted_field[0] - applied[0], wanted_field[1] - applied[1])
        if math.hypot(*increment) < ADAPT_MIN_M:
            return sample
        self.pattern.shift_landings(increment)
        self._adapted_field = wanted_field
        return self.pattern.current

    def _rephase(self, sample: PlanSample, deviation_y_robot: float) -> None:
        """Re-phasing (sensor feedback, ``rephaseHoldTicks``): a body pushed outwards over
        its support foot rocks back later than the plan changes support; a plan that
        goes on lands the swing foot and lifts the foot the robot still stands on, and the
        side-to-side rocking and the plan drift half a step apart. So while the capture
        point's sideways deviation beyond the deadband (``deviation_y_robot``, m, from
        :meth:`_adapt_step`) points outwards over the support foot by more than
        ``rephaseDeviation``, the single support waits at swing tick ``rephaseSwingTick``
        (the swing foot hovers, every queued step comes later), at most
        ``rephaseHoldTicks`` ticks per single support."""
        p = self.params
        if (p.rephase_hold_ticks == 0 or sample.phase != SINGLE
                or sample.swing_tick != p.rephase_swing_tick
                or self._held_ticks >= p.rephase_hold_ticks):
            return
        outwards = deviation_y_robot if sample.support == nao.LEFT else -deviation_y_robot
        if outwards > p.rephase_deviation:
            self._held_ticks += 1
            self.pattern.hold()

    def _ankle_strategy(self, sample: PlanSample) -> np.ndarray:
        """The preview's reference ZMP, with the ankle strategy (``ankleStrategyGain``,
        sensor feedback): while the robot is in single support, the preview's single
        support rows (the rest of this one and the coming ones) move along their support
        foot's lateral axis by the capture point's sideways deviation (robot frame, times
        the gain), each kept inside its foot less ``zmpFootMargin``; double supports stay
        as planned. The preview controller then itself plans the CoM against the foot's
        edge (the plan's ZMP, not its CoM state, moves), and the coming steps give way as
        their landings do."""
        preview = self.pattern.preview_zmp()
        p = self.params
        shift = p.ankle_strategy_gain * self._deviation_robot[1]
        if shift == 0.0 or sample.phase != SINGLE:
            return preview
        out = preview.copy()
        for i, row in enumerate(self.pattern.preview_samples()):
            if row.phase != SINGLE:
                continue  # double support: between the feet as planned
            foot = row.left if row.support == nao.LEFT else row.right
            _, _, y0, y1 = zref.foot_box(row.support, p.zmp_foot_margin)
            c, s = math.cos(foot[2]), math.sin(foot[2])
            fx, fy = zref.to_foot(foot, (out[i, 0], out[i, 1]))
            fy = min(max(fy + shift, min(fy, y0)), max(fy, y1))
            out[i] = (foot[0] + c * fx - s * fy, foot[1] + s * fx + c * fy)
        return out

    def _feet(self, sample: PlanSample) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Left and right soles (x, y, z, yaw, toes-up pitch) for this tick."""
        left = (sample.left[0], sample.left[1], 0.0, sample.left[2], 0.0)
        right = (sample.right[0], sample.right[1], 0.0, sample.right[2], 0.0)
        if sample.phase == SINGLE and sample.swing_end is not None:
            start = sample.right if sample.support == nao.LEFT else sample.left
            swing = self.swing.at(sample.swing_tick, start, sample.swing_end)
            if sample.support == nao.LEFT:
                right = swing
            else:
                left = swing
        return left, right

    def _solve(self, com: tuple[float, float], yaw: float, tilt: tuple[float, float],
               left: tuple[float, ...], right: tuple[float, ...], left_weight: float,
               head: tuple[float, float] = (0.0, 0.0),
               ) -> tuple[list[float], bool, list[tuple[float, float, float]]]:
        """Joint angles for the CoM target and the soles (x, y, z, yaw, toes-up pitch) by
        eq. 2.3, plus the ankle targets (torso frame). ``tilt``: (roll, tilt) of the body."""
        p = self.params
        roll, pitch = tilt
        body = kin.rpy_tuple(roll, pitch, yaw)
        cl = self._com_local
        # Torso origin in the walking-engine frame: the CoM target minus R_local.
        bx = body[0] * cl[0] + body[1] * cl[1] + body[2] * cl[2]
        by = body[3] * cl[0] + body[4] * cl[1] + body[5] * cl[2]
        bz = body[6] * cl[0] + body[7] * cl[1] + body[8] * cl[2]
        torso = (com[0] - bx, com[1] - by, self.zh - bz)
        targets = []
        feet_t = []
        for side, foot in ((nao.LEFT, left), (nao.RIGHT, right)):
            x, y, z, foot_yaw, toes_up = foot
            rot_w = kin.rpy_tuple(0.0, -toes_up, foot_yaw)
            ankle_w = (x + rot_w[2] * nao.FOOT_HEIGHT, y + rot_w[5] * nao.FOOT_HEIGHT,
                       z + rot_w[8] * nao.FOOT_HEIGHT)
            d = (ankle_w[0] - torso[0], ankle_w[1] - torso[1], ankle_w[2] - torso[2])
            pos = kin._mtv(body, d)
            pos = (pos[0] + p.x_offset, pos[1], pos[2])
            feet_t.append(pos)
            targets.append((kin._mtm(body, rot_w), pos))
        targets = self._limit_foot_speed(targets)
        ql, qr, reachable = kin.legs_inverse_tuples(targets[0], targets[1], left_weight)
        # Arms swing with the opposite foot: its x relative to the middle of the feet (so
        # that the body's own sway back and forth does not move both arms alike).
        lx = (targets[0][1][0] - targets[1][1][0]) / 2.0
        rx = -lx
        ol, orr = p.offset_left, p.offset_right
        joints = [
            head[0], head[1],
            p.arm_shoulder_pitch - p.arm_factor * rx, p.arms1, p.arm_elbow_yaw,
            p.arm_elbow_roll, 0.0, 0.0,
            ql[0] + ol[0], ql[1] + ol[1], ql[2] + ol[2], ql[3] + ol[3], ql[4] + ol[4],
            ql[5] + ol[5],
            ql[0] + ol[0], qr[1] + orr[1], qr[2] + orr[2], qr[3] + orr[3], qr[4] + orr[4],
            qr[5] + orr[5],
            p.arm_shoulder_pitch - p.arm_factor * lx, -p.arms1, -p.arm_elbow_yaw,
            -p.arm_elbow_roll, 0.0, 0.0,
        ]
        for i, (value, low, high) in enumerate(zip(joints, _JOINT_MIN, _JOINT_MAX)):
            if not value >= low:  # also NaN
                joints[i] = low if value == value else 0.0
            elif value > high:
                joints[i] = high
        return joints, reachable, [t[1] for t in targets]

    _foot_speed_limited = False

    def _limit_foot_speed(self, targets: list) -> list:
        """Foot targets (torso frame) move at most maxFootSpeed per second."""
        limit = self.params.max_foot_speed * self.dt
        previous = self._feet_t
        self._foot_speed_limited = False
        if previous is not None:
            out = []
            for (rot, pos), old in zip(targets, previous):
                d = (pos[0] - old[0], pos[1] - old[1], pos[2] - old[2])
                n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
                if n > limit:
                    f = limit / n
                    pos = (old[0] + d[0] * f, old[1] + d[1] * f, old[2] + d[2] * f)
                    self._foot_speed_limited = True
                out.append((rot, pos))
            targets = out
        self._feet_t = [t[1] for t in targets]
        return targets

    def _gyro_tilt(self, gyro: tuple[float, float] | None) -> tuple[float, float]:
        """GyroTilt PID: body tilt and roll corrections (rad) damping the measured rates."""
        if gyro is None:
            return self._tilt[2], self._roll[2]
        out = []
        for state, raw, (kp, ki, kd) in ((self._tilt, gyro[1], self.params.tilt_controller_params),
                                         (self._roll, gyro[0], self.params.roll_controller_params)):
            rate = state[1] + GYRO_FILTER * (raw - state[1])  # low-pass: gyro noise
            state[0] = min(max(state[0] + rate * self.dt, -_ANTI_WINDUP), _ANTI_WINDUP)
            derivative = (rate - state[1]) / self.dt
            state[1] = rate
            state[2] = -(kp * rate + ki * state[0] + kd * derivative)
            out.append(state[2])
        return out[0], out[1]

    def _stand_roll(self, sample: PlanSample, com: tuple[float, float], yaw: float) -> float:
        factor = self.params.stand_roll_factor
        if factor == 0.0 or sample.phase != SINGLE:
            return 0.0
        foot = sample.left if sample.support == nao.LEFT else sample.right
        c, s = math.cos(yaw), math.sin(yaw)
        dy = -s * (foot[0] - com[0]) + c * (foot[1] - com[1])
        return factor * math.atan2(dy, self.zh)

    def _stiffness(self) -> np.ndarray:
        p = self.params
        out = np.full(nao.NUM_JOINTS, p.arm_joint_hardness)
        for leg in (nao.L_LEG, nao.R_LEG):
            out[leg:leg + 4] = p.leg_joint_hardness
            out[leg + 4:leg + 6] = p.ankle_joint_hardness  # AnklePitch, AnkleRoll
        out[nao.HEAD_YAW] = out[nao.HEAD_PITCH] = HEAD_STIFFNESS
        return out

    def _output_filter(self, joints: list[float]) -> np.ndarray:
        self._filter.append(joints)
        if len(self._filter) == 1:
            return np.array(joints)
        n = len(self._filter)
        return np.array([sum(values) / n for values in zip(*self._filter)])

    def _at_rest(self, state: np.ndarray, sample: PlanSample) -> bool:
        p = self.params
        c, s = math.cos(self._pose[2]), math.sin(self._pose[2])
        vx, vy = state[1, 0], state[1, 1]
        dx, dy = state[0, 0] - sample.zmp[0], state[0, 1] - sample.zmp[1]
        return (abs(c * vx + s * vy) < p.stop_speed_threshold_x
                and abs(-s * vx + c * vy) < p.stop_speed_threshold_y
                and abs(c * dx + s * dy) < p.stop_pos_threshold_x
                and abs(-s * dx + c * dy) < p.stop_pos_threshold_y)

    # ----------------------------------------------------------------------- sensors
    def _measure(self, sample: PlanSample, sensors: WalkSensors) -> np.ndarray | None:
        """Measured CoM and ZMP in the walking-engine frame (rows CoM, ZMP; NaN: none)."""
        com = self._measured_com(sample, sensors.joint_angles)
        zmp = self._measured_zmp(sample, sensors.fsr_left, sensors.fsr_right)
        if com is not None and sensors.acceleration is not None and zmp is not None:
            alpha = self.params.acc_x_alpha
            if alpha > 0.0:
                c, s = math.cos(self._pose[2]), math.sin(self._pose[2])
                ax, ay = sensors.acceleration[0], sensors.acceleration[1]
                acc_w = (c * ax - s * ay, s * ax + c * ay)
                zmp = ((1.0 - alpha) * zmp[0] + alpha * (com[0] - self.zh / self.g * acc_w[0]),
                       zmp[1])
        if com is None and zmp is None:
            return None
        nan = (math.nan, math.nan)
        return np.array([com or nan, zmp or nan])

    def _measured_com(self, sample: PlanSample,
                      angles: np.ndarray | None) -> tuple[float, float] | None:
        """Eq. 2.7: the CoM by forward kinematics, placed by the planned support foot."""
        if angles is None:
            return None
        q = [float(v) for v in angles]
        com_t = kin.center_of_mass_list(q)
        side = sample.support if sample.phase == SINGLE else (
            nao.LEFT if sample.left_weight >= 0.5 else nao.RIGHT)
        leg = nao.LEG_START[side]
        rot, ankle = kin._leg_frames(side, q[leg:leg + 6])[-1]
        rel = kin._mtv(rot, (com_t[0] - ankle[0], com_t[1] - ankle[1], com_t[2] - ankle[2]))
        foot = sample.left if side == nao.LEFT else sample.right
        c, s = math.cos(foot[2]), math.sin(foot[2])
        return (foot[0] + c * rel[0] - s * rel[1], foot[1] + s * rel[0] + c * rel[1])

    def _measured_zmp(self, sample: PlanSample, left: tuple[float, ...] | None,
                      right: tuple[float, ...] | None) -> tuple[float, float] | None:
        """Eq. 2.8: the force-weighted CoPs of both feet, placed by the planned foot poses."""
        if left is None or right is None:
            return None
        total = 0.0
        x = y = 0.0
        for forces, points, foot in ((left, nao.FSR_LEFT, sample.left),
                                     (right, nao.FSR_RIGHT, sample.right)):
            c, s = math.cos(foot[2]), math.sin(foot[2])
            for f, (px, py) in zip(forces, points):
                f = max(0.0, float(f))
                total += f
                x += f * (foot[0] + c * px - s * py)
                y += f * (foot[1] + s * px + c * py)
        if total < MIN_FSR_TOTAL:  # the robot is not standing on its feet
            return None
        return (x / total, y / total)

    # ----------------------------------------------------------------------- falling
    def _fall(self) -> None:
        self.fallen = True
        self.pattern = PatternGenerator(self.params, self.controller.preview_length, self.dt)

    def _fallen_frame(self, head: tuple[float, float]) -> WalkFrame:
        joints = np.array(self._joints)
        joints[nao.HEAD_YAW], joints[nao.HEAD_PITCH] = head
        zero = (0.0, 0.0)
        return WalkFrame(joints=joints, stiffness=np.zeros(nao.NUM_JOINTS),
                         torso_delta=poses.ZERO, odometry=self.odometry, speed=(0.0, 0.0, 0.0),
                         standing=False, stable_to_stop=False, after_preview=poses.ZERO,
                         fallen=True, reachable=True, foot_speed_limited=False, phase=STAND,
                         support=-1, com=zero, zmp_ref=zero, zmp=zero, step=0)


__all__ = ["DOUBLE", "SINGLE", "STAND", "WalkFrame", "WalkSensors", "WalkingEngine"]
