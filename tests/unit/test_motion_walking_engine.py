"""Walking engine in a pure kinematic loop (the planned torso displacement integrated as
the kinematic world does): distances and speeds per direction, stopping, angle wrap,
joint limits, arm swing, GyroTilt, fall detection, foot speed limit, output filter,
sensor feedback and the strict walking parameter file."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from robot_agent.motion_engine import kinematics as kin
from robot_agent.motion_engine import nao_model as nao
from robot_agent.motion_engine import parameters as mp
from robot_agent.motion_engine import poses
from robot_agent.motion_engine.pattern_generator import SINGLE
from robot_agent.motion_engine.walking_engine import WalkingEngine, WalkSensors

DT = 0.01
PARAMS = mp.load_walking()


def _engine(**changes) -> WalkingEngine:
    return WalkingEngine(mp.replace(PARAMS, **changes) if changes else PARAMS)


def _walk(engine: WalkingEngine, speed, seconds: float, sensors=None):
    engine.request_speed(*speed)
    frames = [engine.tick(sensors or WalkSensors()) for _ in range(round(seconds / DT))]
    return frames


def _stop(engine: WalkingEngine, limit: int = 1000):
    engine.request_stand()
    frames = []
    for _ in range(limit):
        frames.append(engine.tick())
        if frames[-1].stable_to_stop:
            break
    return frames


def _integrate(frames, start=poses.ZERO):
    pose = start
    for f in frames:
        pose = poses.compose(pose, f.torso_delta)  # unwrapped heading
    return pose


@pytest.mark.parametrize("speed", [(0.3, 0.0, 0.0), (-0.15, 0.0, 0.0), (0.0, 0.15, 0.0),
                                   (0.0, -0.15, 0.0), (0.35, 0.0, 0.0)])
def test_straight_walks_cover_the_requested_distance_within_ten_percent(speed):
    engine = _engine()
    frames = _walk(engine, speed, 10.0)
    frames += _stop(engine)
    x, y, theta = _integrate(frames)
    expected = (speed[0] * 10.0, speed[1] * 10.0)
    distance = math.hypot(*expected)
    assert math.hypot(x - expected[0], y - expected[1]) <= 0.1 * distance
    assert abs(theta) < 1e-9


@pytest.mark.parametrize("speed", [(0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (0.0, 0.0, 1.2)])
def test_turning_covers_the_requested_angle_within_ten_percent(speed):
    engine = _engine()
    frames = _walk(engine, speed, 10.0) + _stop(engine)
    x, y, theta = _integrate(frames)
    assert theta == pytest.approx(speed[2] * 10.0, rel=0.1)
    assert math.hypot(x, y) < 0.05  # turning on the spot


def _steady_speed(speed) -> np.ndarray:
    """The mean planned motion per tick (robot frame, m/s, m/s, rad/s) over ten gait
    cycles once a walk at ``speed`` is up to speed."""
    frames = _walk(_engine(), speed, 8.0)
    cycle = round(PARAMS.step_duration / DT)
    steady = frames[300:300 + 10 * cycle]
    return np.mean([f.torso_delta for f in steady], axis=0) / DT


@pytest.mark.parametrize("speed", [(0.3, 0.0, 0.0), (0.0, 0.15, 0.0), (0.0, 0.0, 1.0),
                                   (0.15, 0.1, 0.5), (0.2, -0.05, -0.8), (-0.1, 0.1, 0.0)])
def test_steady_state_speed_in_the_robot_frame_is_the_request(speed):
    """Omni-directional: the mean planned motion per tick, robot frame, over whole gait
    cycles once the walk is up to speed."""
    mean = _steady_speed(speed)
    for got, wanted in zip(mean, speed):
        assert got == pytest.approx(wanted, abs=0.1 * max(abs(v) for v in speed) + 1e-3)


@pytest.mark.parametrize("speed", [(0.1, 0.05, 0.5), (0.1, -0.05, -0.5), (0.2, 0.0, 0.5),
                                   (0.15, 0.05, -0.3), (0.2, 0.0, -1.0)])
def test_turning_walk_moves_at_the_request_on_every_axis(speed):
    """The body's yaw lags the step reference while turning; the plan makes up for it, so
    that each component is within 10 % of its own request (the crab while turning shows
    as a sideways speed of its own: 0.014 m/s at 0.2 m/s and 0.5 rad/s uncorrected)."""
    mean = _steady_speed(speed)
    for got, wanted in zip(mean, speed):
        assert got == pytest.approx(wanted, abs=0.1 * abs(wanted) + 0.005)


def test_stop_within_one_step_where_the_after_preview_pose_said():
    engine = _engine()
    frames = _walk(engine, (0.3, 0.0, 0.3), 5.0)
    pose = _integrate(frames)
    predicted = poses.compose(pose, frames[-1].after_preview)
    steps = engine.pattern.steps
    stop = _stop(engine)
    assert stop[-1].stable_to_stop and stop[-1].standing
    assert engine.pattern.steps - steps <= 1
    final = _integrate(stop, pose)
    assert math.hypot(final[0] - predicted[0], final[1] - predicted[1]) < 0.01
    assert abs(poses.wrap(final[2] - predicted[2])) < 0.01
    # Committed: the preview, the step under way and the closing step; nothing more.
    bound = engine.controller.preview_length + 3 * PARAMS.step_ticks(DT) + round(
        PARAMS.stopping_phase_length / DT) + 50
    assert len(stop) <= bound


def test_standing_is_stable_to_stop_and_walking_is_not():
    engine = _engine()
    assert engine.tick().stable_to_stop
    frames = _walk(engine, (0.2, 0.0, 0.0), 3.0)
    assert not any(f.stable_to_stop for f in frames[110:])
    assert any(f.phase == SINGLE for f in frames)


def test_heading_wraps_at_plus_minus_pi_without_jumps():
    engine = _engine()
    frames = _walk(engine, (0.1, 0.0, 1.2), 12.0) + _stop(engine)
    assert all(-math.pi <= f.odometry[2] < math.pi for f in frames)
    assert max(abs(f.torso_delta[2]) for f in frames) < 0.05
    assert max(math.hypot(f.torso_delta[0], f.torso_delta[1]) for f in frames) < 0.01
    total = sum(f.torso_delta[2] for f in frames)
    assert total > 2.0 * math.pi  # more than one turn
    assert frames[-1].odometry[2] == pytest.approx(poses.wrap(total), abs=1e-9)
    odometry = _integrate(frames)
    assert frames[-1].odometry[:2] == pytest.approx(odometry[:2], abs=1e-9)


@pytest.mark.parametrize("speed", [(0.35, 0.0, 0.0), (-0.15, 0.0, 0.0), (0.0, 0.15, 0.0),
                                   (0.0, -0.15, 0.0), (0.0, 0.0, 1.2), (0.2, 0.15, 1.2),
                                   (0.2, -0.15, -1.2)])
def test_joint_angles_stay_within_limits_and_the_ik_reaches_every_target(speed):
    engine = _engine()
    frames = _walk(engine, speed, 6.0) + _stop(engine)
    for f in frames:
        assert f.reachable
        assert np.all(np.isfinite(f.joints))
        assert np.all(f.joints >= nao.JOINT_MIN - 1e-12) and np.all(f.joints <= nao.JOINT_MAX + 1e-12)
        assert f.joints[nao.L_LEG] == f.joints[nao.R_LEG]  # one HipYawPitch motor


def test_the_planned_feet_are_where_the_joint_angles_put_them():
    """The commanded angles, through forward kinematics, put the support sole where the
    plan has it relative to the planned CoM (eq. 2.3)."""
    engine = _engine(out_filter_order=0)
    engine.request_speed(0.2, 0.05, 0.3)
    checked = 0
    for tick in range(400):
        f = engine.tick()
        if tick < 150 or f.phase != SINGLE:
            continue
        checked += 1
        sample = engine.pattern.current
        side = sample.support
        foot = sample.left if side == nao.LEFT else sample.right
        q = f.joints[nao.LEG_START[side]:nao.LEG_START[side] + 6] - np.array(
            PARAMS.offset_left if side == nao.LEFT else PARAMS.offset_right)
        rot, ankle = kin.leg_forward(side, q)
        com_local = kin.center_of_mass(f.joints)
        yaw = engine.pose[2]
        c, s = math.cos(yaw), math.sin(yaw)
        rel = ankle - com_local  # torso frame (upright, no GyroTilt input)
        world = (f.com[0] + c * rel[0] - s * rel[1], f.com[1] + s * rel[0] + c * rel[1])
        assert world == pytest.approx(foot[:2], abs=0.004)  # R_local lags a tick
        assert rot[:, 2] == pytest.approx([0.0, 0.0, 1.0], abs=1e-6)  # flat on the floor
    assert checked > 100


def test_arms_swing_with_the_opposite_foot():
    engine = _engine()
    frames = _walk(engine, (0.3, 0.0, 0.0), 6.0)[200:]
    left = np.array([f.joints[nao.L_ARM] for f in frames])
    right = np.array([f.joints[nao.R_ARM] for f in frames])
    assert np.corrcoef(left, right)[0, 1] < -0.99
    assert np.ptp(left) > 0.05
    # Forward with the opposite foot: the left arm is ahead (smaller pitch) when the right
    # foot is ahead of the left.
    x_gap = []
    for f in frames:
        lf = kin.leg_forward(nao.LEFT, f.joints[nao.L_LEG:nao.L_LEG + 6])[1][0]
        rf = kin.leg_forward(nao.RIGHT, f.joints[nao.R_LEG:nao.R_LEG + 6])[1][0]
        x_gap.append(rf - lf)
    assert np.corrcoef(left, x_gap)[0, 1] < -0.95
    assert np.ptp(left) == pytest.approx(PARAMS.arm_factor * np.ptp(x_gap) / 2.0, rel=0.1)
    assert np.all(np.array([f.joints[nao.L_ARM + 1] for f in frames]) == pytest.approx(PARAMS.arms1))


def test_gyro_tilt_pid_tilts_the_body_against_the_measured_rate():
    kp = 0.05
    a = _engine(tilt_controller_params=(kp, 0.0, 0.0), roll_controller_params=(kp, 0.0, 0.0),
                out_filter_order=0)
    b = _engine(tilt_controller_params=(kp, 0.0, 0.0), roll_controller_params=(kp, 0.0, 0.0),
                out_filter_order=0)
    for _ in range(40):  # the gyro rates are low-pass filtered first
        fa = a.tick(WalkSensors(gyro=(0.0, 1.0)))  # pitching forward at 1 rad/s
        fb = b.tick()
    pitch_a = sum(fa.joints[nao.L_LEG + i] for i in (2, 3, 4))
    pitch_b = sum(fb.joints[nao.L_LEG + i] for i in (2, 3, 4))
    assert pitch_a - pitch_b == pytest.approx(kp * 1.0, abs=2e-3)  # body tilted back by kp*rate
    c = _engine(roll_controller_params=(kp, 0.0, 0.0), out_filter_order=0)
    for _ in range(40):
        fc = c.tick(WalkSensors(gyro=(1.0, 0.0)))
    assert fc.joints[nao.L_LEG + 1] != pytest.approx(fb.joints[nao.L_LEG + 1], abs=1e-3)


def test_stiffness_per_joint_group_ankles_their_own():
    frame = _walk(_engine(leg_joint_hardness=0.8, ankle_joint_hardness=0.3,
                          arm_joint_hardness=0.4), (0.2, 0.0, 0.0), 0.5)[-1]
    for leg in nao.LEG_START:
        assert frame.stiffness[leg:leg + 4] == pytest.approx([0.8] * 4)  # HipYawPitch .. Knee
        assert frame.stiffness[leg + 4:leg + 6] == pytest.approx([0.3, 0.3])  # the ankles
    assert frame.stiffness[nao.L_ARM] == pytest.approx(0.4)


def test_fall_detection_stops_all_motion_until_reset():
    engine = _engine()
    _walk(engine, (0.3, 0.0, 0.0), 3.0)
    tilted = WalkSensors(body_angles=(0.0, PARAMS.fall_down_angle + 0.01))
    fallen = engine.tick(tilted)
    assert fallen.fallen and fallen.torso_delta == poses.ZERO
    assert np.all(fallen.stiffness == 0.0)
    held = fallen.joints.copy()
    for _ in range(50):
        f = engine.tick(WalkSensors(body_angles=(0.0, 0.0)))
        assert f.fallen and f.torso_delta == poses.ZERO
        assert f.joints == pytest.approx(held)
    engine.reset()
    assert engine.tick().stable_to_stop


def test_roll_beyond_the_fall_down_angle_also_counts():
    engine = _engine()
    assert not engine.tick(WalkSensors(body_angles=(PARAMS.fall_down_angle - 0.01, 0.0))).fallen
    assert engine.tick(WalkSensors(body_angles=(-PARAMS.fall_down_angle - 0.01, 0.0))).fallen


def test_foot_targets_move_at_most_max_foot_speed():
    limit = 0.15
    engine = _engine(max_foot_speed=limit)
    frames = _walk(engine, (0.3, 0.0, 0.0), 4.0)
    assert any(f.foot_speed_limited for f in frames)
    unlimited = _walk(_engine(), (0.3, 0.0, 0.0), 4.0)
    assert not any(f.foot_speed_limited for f in unlimited)
    previous = None
    for f in frames[110:]:
        feet = [kin.leg_forward(side, f.joints[nao.LEG_START[side]:nao.LEG_START[side] + 6])[1]
                for side in (nao.LEFT, nao.RIGHT)]
        if previous is not None:
            for a, b in zip(feet, previous):
                assert np.linalg.norm(a - b) <= limit * DT * 1.05 + 1e-6
        previous = feet


def test_output_filter_is_a_moving_average_of_the_order_plus_one_last_outputs():
    order = 2
    engine = _engine(out_filter_order=order)
    engine.request_speed(0.25, 0.0, 0.3)
    raw, out = [], []
    for _ in range(300):
        out.append(engine.tick().joints)
        raw.append(np.array(engine._joints))
    for k in range(order, len(raw)):
        assert out[k] == pytest.approx(np.mean(raw[k - order:k + 1], axis=0), abs=1e-12)
    unfiltered = _engine(out_filter_order=0)
    unfiltered.request_speed(0.25, 0.0, 0.3)
    for _ in range(50):
        frame = unfiltered.tick()
        assert frame.joints == pytest.approx(np.array(unfiltered._joints))


def test_x_offset_moves_the_feet_forward_against_the_body():
    a = _engine(x_offset=0.0, out_filter_order=0).tick()
    b = _engine(x_offset=0.01, out_filter_order=0).tick()
    for side in (nao.LEFT, nao.RIGHT):
        start = nao.LEG_START[side]
        # Feet relative to the CoM (eq. 2.3 keeps the CoM on its plan).
        pa = kin.leg_forward(side, a.joints[start:start + 6])[1] - kin.center_of_mass(a.joints)
        pb = kin.leg_forward(side, b.joints[start:start + 6])[1] - kin.center_of_mass(b.joints)
        assert pb[0] - pa[0] == pytest.approx(0.01, abs=5e-4)


def test_perfect_com_measurements_leave_the_walk_as_planned():
    def run(feedback: bool) -> np.ndarray:
        engine = _engine(sensor_control_ratio=1.0, zmp_smooth_phase=10, hal_sensor_delay=0)
        engine.request_speed(0.25, 0.05, 0.3)
        coms, last = [], None
        for _ in range(600):
            sensors = WalkSensors(joint_angles=last) if feedback and last is not None \
                else WalkSensors()
            coms.append(engine.tick(sensors).com)
            last = np.array(engine._joints)
        return np.array(coms)

    assert np.max(np.abs(run(True) - run(False))) < 0.002


def test_measured_zmp_is_the_force_weighted_centre_of_pressure():
    engine = _engine()
    sample = engine.pattern.current
    left = (10.0, 10.0, 10.0, 10.0)
    zmp = engine._measured_zmp(sample, left, (0.0, 0.0, 0.0, 0.0))
    expected = np.mean(nao.FSR_LEFT, axis=0) + np.array(sample.left[:2])
    assert zmp == pytest.approx(tuple(expected), abs=1e-12)
    both = engine._measured_zmp(sample, (10.0, 0, 0, 0), (0, 0, 0, 30.0))
    fl = np.array(nao.FSR_LEFT[0]) + sample.left[:2]
    rr = np.array(nao.FSR_RIGHT[3]) + sample.right[:2]
    assert both == pytest.approx(tuple((fl * 10 + rr * 30) / 40), abs=1e-12)
    assert engine._measured_zmp(sample, (0.1, 0, 0, 0), (0, 0, 0, 0.2)) is None  # in the air


def test_a_constant_zmp_error_moves_the_planned_com_smoothly():
    """Report fig. 2.4: a constant error of the measured ZMP (a slope, a steady push) is
    taken into the CoM trajectory smoothly, and it stops when the error goes away."""
    engine = _engine(sensor_control_ratio=1.0, zmp_smooth_phase=1, sensor_delay=0)
    for _ in range(50):
        engine.tick()
    base = engine.controller.com.copy()
    ys = []
    for k in range(300):
        sample = engine.pattern.current
        measured = engine.controller.zmp + np.array([0.0, 0.01]) if k < 150 else None
        engine.controller.step(engine.pattern.preview_zmp(),
                               None if measured is None else np.array(
                                   [engine.controller.com.copy(), measured]), 1.0)
        ys.append(engine.controller.com[1] - base[1])
        del sample
    ys = np.array(ys)
    assert abs(ys[149]) > 0.005  # the CoM moved by several mm ...
    assert np.max(np.abs(np.diff(ys))) < 0.002  # ... smoothly
    assert abs(ys[-1]) < 0.001  # and went back


def _heading_run(yaw_rate, seconds: float = 6.0, turn_radps: float = 0.0, **changes):
    """Walk at 0.2 m/s (turning at ``turn_radps``) with the gyro reporting ``yaw_rate``; the
    planned turn of the steps (rad/s of the planned body yaw over the last second)."""
    engine = _engine(**changes)
    frames = _walk(engine, (0.2, 0.0, turn_radps), seconds, WalkSensors(yaw_rate=yaw_rate))
    yaw = sum(f.torso_delta[2] for f in frames[-100:])
    return engine, yaw / 1.0


def test_heading_control_turns_against_a_measured_drift():
    # The gyro says the robot turns left at 0.05 rad/s: the steps turn right.
    engine, turn = _heading_run(0.05)
    assert engine.pattern.heading_correction < 0.0
    assert turn < -0.02
    # Without the gyro, or with the gain at 0, the steps do not turn.
    _, turn = _heading_run(None)
    assert turn == pytest.approx(0.0, abs=1e-9)
    _, turn = _heading_run(0.05, heading_control_gain=0.0)
    assert turn == pytest.approx(0.0, abs=1e-9)


def test_heading_control_slows_a_turn_that_the_gyro_sees_too_fast():
    # Asked 0.5 rad/s, the feet slip and the gyro reads 0.55: the steps turn less.
    engine, turn = _heading_run(0.55, turn_radps=0.5)
    assert engine.pattern.heading_correction < 0.0
    assert turn < 0.5 - 0.02
    _, turn = _heading_run(0.5, turn_radps=0.5)  # the gyro agrees with the plan
    assert turn == pytest.approx(0.5, abs=0.01)


def test_heading_control_is_bounded_and_reset_when_standing():
    engine, turn = _heading_run(-0.5, seconds=8.0)
    assert engine.pattern.heading_correction == pytest.approx(PARAMS.heading_control_max)
    assert turn == pytest.approx(PARAMS.heading_control_max, rel=0.05)
    _stop(engine)
    engine.tick(WalkSensors(yaw_rate=-0.5))
    assert engine.pattern.heading_correction == 0.0


def test_walking_again_after_a_stop_continues_the_odometry():
    engine = _engine()
    first = _walk(engine, (0.2, 0.0, 0.5), 3.0) + _stop(engine)
    second = _walk(engine, (0.2, 0.0, -0.5), 3.0) + _stop(engine)
    assert max(math.hypot(f.torso_delta[0], f.torso_delta[1]) for f in second) < 0.005
    pose = _integrate(first + second)
    assert second[-1].odometry[:2] == pytest.approx(pose[:2], abs=1e-9)
    assert engine.pose[:2] != pytest.approx(pose[:2], abs=0.05)  # the engine frame was reset


# --------------------------------------------------------------------------- parameter file
REPORT_KEYS = (
    "footPitch", "xOffset", "stepHeight", "sensorControlRatio", "doubleSupportRatio",
    "crouchingDownPhaseLength", "startingPhaseLength", "stoppingPhaseLength", "armFactor",
    "arms1", "zmpSmoothPhase", "maxSpeedXForward", "maxSpeedXBack", "maxSpeedYLeft",
    "maxSpeedYRight", "maxSpeedR", "maxSpeedXForwardOmni", "stepDuration", "footYDistance",
    "stopPosThresholdX", "stopPosThresholdY", "stopSpeedThresholdX", "stopSpeedThresholdY",
    "zmpLeft", "zmpRight", "outFilterOrder", "tiltControllerParams", "rollControllerParams",
    "sensorDelay", "halSensorDelay", "maxFootSpeed", "fallDownAngle", "polygonLeft",
    "polygonRight", "offsetLeft", "offsetRight", "walkRequestFilterLen", "accXAlpha",
    "maxAccX", "accDelayX", "maxAccY", "accDelayY", "maxAccR", "accDelayR", "speedApplyDelay",
    "legJointHardness", "heightPolygon", "standRollFactor")


def test_the_walking_file_has_every_parameter_of_the_report():
    keys = json.loads(mp.WALKING_FILE.read_text())
    assert set(REPORT_KEYS) <= set(keys)


@pytest.mark.parametrize("change, message", [
    ({"stepHieght": 0.02}, "unknown field `stepHieght`"),
    ({"sensorControlRatio": 1.5}, "`sensorControlRatio` must be in [0, 1]"),
    ({"doubleSupportRatio": 1.0}, "`doubleSupportRatio`"),
    ({"polygonLeft": [0.0, 0.0, 0.0]}, "polygonLeft"),
    ({"heightPolygon": [0.1, 0.5, 1.0, 1.0, 1.0]}, "`heightPolygon`"),
    ({"maxSpeedXForwardOmni": 0.5}, "`maxSpeedXForwardOmni` must be <= maxSpeedXForward"),
    ({"offsetRight": [0.01, 0, 0, 0, 0, 0]}, "`offsetRight`"),
    ({"fallDownAngle": "steep"}, "fallDownAngle"),
    ({"stepDuration": -1.0}, "`stepDuration` must be"),
    ({"rephaseHoldTicks": -1}, "`rephaseHoldTicks` must be in [0, 50]"),
    ({"rephaseSwingTick": 30}, "`rephaseSwingTick` must be in [1, 23) (the single support"),
    ({"ankleStrategyGain": -0.5}, "`ankleStrategyGain` must be in [0, 2]"),
    ({"stepAdaptationInward": 0.025}, "`stepAdaptationInward` must be in [0, 0.03] m, with"),
])
def test_walking_file_is_strict_and_errors_name_file_and_key(tmp_path, change, message):
    data = json.loads(mp.WALKING_FILE.read_text())
    data.update(change)
    path = tmp_path / "walking.json"
    path.write_text(json.dumps(data))
    with pytest.raises(mp.MotionParameterError) as error:
        mp.load_walking(path)
    assert str(path) in str(error.value) and message in str(error.value)


def test_a_missing_walking_key_is_rejected(tmp_path):
    data = json.loads(mp.WALKING_FILE.read_text())
    del data["armFactor"]
    path = tmp_path / "walking.json"
    path.write_text(json.dumps(data))
    with pytest.raises(mp.MotionParameterError, match="missing required field `armFactor`"):
        mp.load_walking(path)


def test_overrides_are_validated_like_the_file():
    assert mp.load_walking(overrides={"stepHeight": 0.03}).step_height == 0.03
    with pytest.raises(mp.MotionParameterError, match="overrides.*unknown field `foo`"):
        mp.load_walking(overrides={"foo": 1})
    with pytest.raises(mp.MotionParameterError, match="`stepDuration` must be finite"):
        mp.load_walking(overrides={"stepDuration": float("nan")})


UPRIGHT = WalkSensors(gyro=(0.0, 0.0), body_angles=(0.0, 0.0))
LEANING_LEFT = WalkSensors(gyro=(-0.3, 0.0), body_angles=(-0.15, 0.0))  # tipping to the left


def _landings(engine: WalkingEngine, sensors_at, seconds: float):
    """The swing targets of the single supports walked at 0.2 m/s (walking-engine frame),
    ``sensors_at(frame number)`` giving each tick's readings."""
    engine.request_speed(0.2, 0.0, 0.0)
    ends = {}
    for i in range(round(seconds / DT)):
        engine.tick(sensors_at(i))
        s = engine.pattern.current
        if s.phase == SINGLE:
            ends[s.step] = (s.support, s.swing_end)
    return ends


@pytest.mark.parametrize("gain", [0.0, 1.0])
def test_step_adaptation_moves_the_landings_towards_a_measured_lean(gain):
    def sensors_at(i):
        return LEANING_LEFT if 250 <= i < 275 else UPRIGHT

    changes = {"step_adaptation_gain": gain, "step_adaptation_deadband": 0.02}
    calm = _landings(_engine(**changes), lambda i: UPRIGHT, 4.0)
    pushed = _landings(_engine(**changes), sensors_at, 4.0)
    left_shift = [pushed[k][1][1] - calm[k][1][1] for k in calm
                  if k in pushed and calm[k][0] == nao.RIGHT]
    assert left_shift
    if gain == 0.0:
        assert max(map(abs, left_shift)) < 1e-9
    else:
        assert max(left_shift) > 0.03  # the left foot lands further left


def _single_support_ticks(engine: WalkingEngine, sensors_at, seconds: float):
    """Ticks of each single support (step number -> (support, ticks)) walked at 0.2 m/s."""
    engine.request_speed(0.2, 0.0, 0.0)
    ticks: dict[int, list] = {}
    for i in range(round(seconds / DT)):
        frame = engine.tick(sensors_at(i))
        if frame.phase == SINGLE:
            ticks.setdefault(frame.step, [frame.support, 0])[1] += 1
    return ticks


@pytest.mark.parametrize("hold_ticks", [0, 6])
def test_rephasing_waits_while_the_body_leans_out_over_the_support_foot(hold_ticks):
    changes = {"rephase_hold_ticks": hold_ticks, "rephase_swing_tick": 10,
               "rephase_deviation": 0.01, "step_adaptation_deadband": 0.02}
    calm = _single_support_ticks(_engine(**changes), lambda i: UPRIGHT, 3.0)
    pushed = _single_support_ticks(_engine(**changes),
                                   lambda i: LEANING_LEFT if i >= 150 else UPRIGHT, 3.0)
    ss = PARAMS.single_support_ticks(DT)
    assert {ticks for _, ticks in list(calm.values())[1:-1]} == {ss}
    late = [(support, ticks) for step, (support, ticks) in pushed.items()
            if calm[step][1] == ss and step > max(pushed) - 6 and step < max(pushed)]
    assert {support for support, _ in late} == {nao.LEFT, nao.RIGHT}
    for support, ticks in late:
        # Leaning left is outwards over the left foot only: the right foot hovers there.
        waited = hold_ticks if support == nao.LEFT else 0
        assert ticks == ss + waited


def _references(engine: WalkingEngine, sensors_at, seconds: float):
    """Per tick of a 0.2 m/s walk: the plan samples of the controller's preview rows (this
    tick's first) and the reference ZMP rows it was given, ``sensors_at(frame number)``
    giving each tick's readings."""
    given = []
    step = engine.controller.step

    def recording_step(preview, *args):
        samples = engine.pattern.preview_samples()
        given.append((samples, np.array(preview)))
        return step(preview, *args)

    engine.controller.step = recording_step
    engine.request_speed(0.2, 0.0, 0.0)
    for i in range(round(seconds / DT)):
        engine.tick(sensors_at(i))
    return given


@pytest.mark.parametrize("gain", [0.0, 2.0])
def test_ankle_strategy_moves_the_single_support_zmp_to_the_foot_edges_towards_a_lean(gain):
    def sensors_at(i):
        return LEANING_LEFT if i >= 250 else UPRIGHT

    changes = {"ankle_strategy_gain": gain, "step_adaptation_deadband": 0.02}
    calm = _references(_engine(**changes), lambda i: UPRIGHT, 3.0)
    pushed = _references(_engine(**changes), sensors_at, 3.0)
    # the edges towards the left less the margin, in each foot's own frame
    edge = {nao.LEFT: nao.FOOT_OUTER - PARAMS.zmp_foot_margin,
            nao.RIGHT: nao.FOOT_INNER - PARAMS.zmp_foot_margin}
    checked = 0
    for (samples, calm_rows), (_, pushed_rows) in list(zip(calm, pushed))[252:]:
        if samples[0].phase != SINGLE:
            continue
        checked += 1
        if gain == 0.0:
            np.testing.assert_array_equal(pushed_rows, calm_rows)
            continue
        for sample, calm_row, pushed_row in zip(samples, calm_rows, pushed_rows):
            if sample.phase != SINGLE:  # double support: as planned
                np.testing.assert_array_equal(pushed_row, calm_row)
                continue
            foot = sample.left if sample.support == nao.LEFT else sample.right
            c, s = math.cos(foot[2]), math.sin(foot[2])

            def lateral(row):
                return -s * (row[0] - foot[0]) + c * (row[1] - foot[1])

            assert lateral(pushed_row) == pytest.approx(edge[sample.support], abs=1e-9)
            assert lateral(calm_row) < edge[sample.support] - 0.02
    assert checked > 10
