"""Sensor readings of the world (world_sim.sensors): the kinematic synthesis and its noise."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from match_runtime import codec
from match_runtime.messages import MotionOutput, Pose2D, SensorFrame
from world_sim.dynamic_robot import SensorNoise
from world_sim.nao_model import FSR_LEFT_MM, JOINT_INDEX, JOINT_NAMES, NAO_JOINTS, STAND_POSE
from world_sim.physics import PhysicsParams, PhysicsWorld
from world_sim.sensors import (FSR_LAYOUTS, KinematicSensorModel, RobotSensorReadings, SensorParams, fsr_split,
                               left_share)

TICK = 0.01
KEY = (1, 1)
G = 9.81
STAND = [STAND_POSE[name] for name in JOINT_NAMES]
NOISY = SensorParams(
    joint_angle=SensorNoise(std=0.002, bias=0.004),
    accelerometer=SensorNoise(std=0.05, bias=(0.02, -0.03, 0.04)),
    gyro=SensorNoise(std=0.01, bias=-0.005),
    fsr=SensorNoise(std=0.02, bias=0.01),
)


def kinematic(robots=(KEY,), seed: int = 0, sensors: SensorParams | None = None, **params) -> PhysicsWorld:
    world = PhysicsWorld(list(robots), PhysicsParams(sensors=sensors or SensorParams(), **params), seed=seed)
    for index, key in enumerate(robots):
        world.set_robot_pose(*key, Pose2D(-2000.0 + 1000.0 * index, 1000.0, 0.0))
    world.set_ball(3000.0, -2000.0)
    return world


def walk(dx_mm: float = 0.0, dy_mm: float = 0.0, dtheta: float = 0.0, head_yaw: float = 0.0,
         joints=None, head_pitch: float = 0.0) -> MotionOutput:
    return MotionOutput(Pose2D(dx_mm, dy_mm, dtheta), None, head_yaw, joints, head_pitch)


def run(world: PhysicsWorld, ticks: int, motion: MotionOutput | None = None, each_tick=None) -> None:
    for _ in range(ticks):
        if motion is not None:
            world.command_motion(*KEY, motion)
        world.step(TICK)
        if each_tick is not None:
            each_tick()


def flat(readings: RobotSensorReadings) -> np.ndarray:
    return np.concatenate([readings.joint_angles_rad, readings.accelerometer_mps2, readings.gyro_radps,
                           readings.fsr_left_kg, readings.fsr_right_kg])


# --------------------------------------------------------------------------- noise
def test_sensor_noise_statistics_over_10000_samples():
    world = kinematic(sensors=NOISY, seed=3)
    run(world, 30, walk())
    truth = flat(world.sensor_truth(*KEY))
    n = 10_000
    errors = np.array([flat(world.sensors(*KEY)) for _ in range(n)]) - truth  # state unchanged in between
    joints, acc, gyro, fsr = errors[:, :24], errors[:, 24:27], errors[:, 27:30], errors[:, 30:]
    for name, e, bias, std in (("joint", joints, np.full(24, 0.004), 0.002),
                               ("acc", acc, np.array([0.02, -0.03, 0.04]), 0.05),
                               ("gyro", gyro, np.full(3, -0.005), 0.01),
                               ("fsr", fsr, np.full(8, 0.01), 0.02)):
        np.testing.assert_allclose(e.mean(axis=0), bias, rtol=0.10, err_msg=f"{name} mean")
        np.testing.assert_allclose(e.std(axis=0), std, rtol=0.10, err_msg=f"{name} std")


def test_noise_is_seeded_and_per_robot():
    def readings(seed):
        world = kinematic(robots=(KEY, (1, 2)), seed=seed, sensors=NOISY)
        run(world, 5, walk(2.0))
        return [flat(world.sensors(*key)) for key in world.robot_keys()]

    first, again, other = readings(11), readings(11), readings(12)
    np.testing.assert_array_equal(first[0], again[0])
    np.testing.assert_array_equal(first[1], again[1])
    assert not np.array_equal(first[0], other[0])
    assert not np.array_equal(first[0], first[1])


def test_per_robot_bias_is_drawn_once():
    params = SensorParams(gyro=SensorNoise(std=0.0, bias_spread=0.01))
    world = kinematic(robots=(KEY, (1, 2)), sensors=params, seed=5)
    run(world, 5)
    a1, a2 = world.sensors(*KEY).gyro_radps, world.sensors(*KEY).gyro_radps
    assert a1 == a2  # a constant offset
    assert not np.allclose(a1, world.sensors(1, 2).gyro_radps)
    assert np.abs(a1).max() > 0


def test_encoder_quantization_and_fsr_clipping():
    quantum = 2 * math.pi / 4096
    params = SensorParams(joint_angle=SensorNoise(std=0.001), joint_encoder_resolution_rad=quantum,
                          fsr=SensorNoise(std=1.0))
    world = kinematic(sensors=params)
    run(world, 3)
    readings = world.sensors(*KEY)
    steps = np.array(readings.joint_angles_rad) / quantum
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    assert min(readings.fsr_left_kg + readings.fsr_right_kg) >= 0.0


@pytest.mark.parametrize("bad", [
    dict(accelerometer=SensorNoise(bias=(0.1, 0.2))),  # 2 values for 3 axes
    dict(fsr=SensorNoise(bias=(0.1,) * 7)),
    dict(gyro=SensorNoise(std=math.inf)),
    dict(joint_encoder_resolution_rad=-0.1),
    dict(gait_period_s=0.0),
    dict(double_support_ratio=1.0),
    dict(com_height_m=0.0),
    dict(cop_mm=(0.0,)),
    dict(walk_speed_threshold_mmps=-1.0),
])
def test_sensor_params_are_validated(bad):
    with pytest.raises(ValueError):
        SensorParams(**bad)


def test_negative_std_is_rejected():
    with pytest.raises(ValueError):
        SensorNoise(std=-0.1)


# --------------------------------------------------------------------------- joint angles
def test_joint_angles_follow_the_commanded_targets_clamped_to_the_limits():
    world = kinematic(sensors=SensorParams(joint_angle=SensorNoise(std=0.0)))
    run(world, 1)
    assert world.sensors(*KEY).joint_angles_rad == pytest.approx(STAND)  # before any command: the stand
    targets = list(STAND)
    targets[JOINT_INDEX["LShoulderPitch"]] = 0.7
    targets[JOINT_INDEX["HeadPitch"]] = 3.0  # beyond the limit
    run(world, 1, walk(head_yaw=1.0, joints=targets))
    angles = world.sensors(*KEY).joint_angles_rad
    assert angles[JOINT_INDEX["LShoulderPitch"]] == pytest.approx(0.7)
    assert angles[JOINT_INDEX["HeadPitch"]] == pytest.approx(NAO_JOINTS[JOINT_INDEX["HeadPitch"]].upper_rad)
    assert angles[JOINT_INDEX["HeadYaw"]] == pytest.approx(STAND_POSE["HeadYaw"])  # the targets win
    run(world, 3)  # no command: held
    assert world.sensors(*KEY).joint_angles_rad == pytest.approx(angles)
    run(world, 1, walk(head_yaw=0.8, head_pitch=-0.3))  # no targets: stand pose plus the head angles
    angles = world.sensors(*KEY).joint_angles_rad
    assert angles[JOINT_INDEX["HeadYaw"]] == pytest.approx(0.8)
    assert angles[JOINT_INDEX["HeadPitch"]] == pytest.approx(-0.3)
    assert angles[JOINT_INDEX["LShoulderPitch"]] == pytest.approx(STAND_POSE["LShoulderPitch"])


# --------------------------------------------------------------------------- IMU
def test_imu_reads_gravity_and_the_planar_acceleration_of_the_body():
    world = kinematic(sensors=SensorParams(accelerometer=SensorNoise(), gyro=SensorNoise()))
    world.set_robot_pose(*KEY, Pose2D(0.0, 0.0, math.pi / 2))  # facing +y
    run(world, 5)
    assert world.sensors(*KEY).accelerometer_mps2 == pytest.approx((0.0, 0.0, G))
    assert world.sensors(*KEY).gyro_radps == pytest.approx((0.0, 0.0, 0.0))
    tau = world.params.sensors.acceleration_time_constant_s
    run(world, 1, walk(2.0))  # from 0 to 0.2 m/s forward in one tick: low-passed
    ax, ay, az = world.sensors(*KEY).accelerometer_mps2
    assert ax == pytest.approx(0.2 * -math.expm1(-TICK / tau) / TICK, rel=0.05)
    assert ay == pytest.approx(0.0, abs=0.1) and az == G
    speed_change = ax * TICK
    for _ in range(60):  # at constant speed the reading fades; over time it adds up to 0.2 m/s
        run(world, 1, walk(2.0))
        speed_change += world.sensors(*KEY).accelerometer_mps2[0] * TICK
    assert speed_change == pytest.approx(0.2, rel=0.02)
    assert world.sensors(*KEY).accelerometer_mps2 == pytest.approx((0.0, 0.0, G), abs=0.05)
    run(world, 5, walk(0.0, 0.0, 0.005))  # turning at 0.5 rad/s
    assert world.sensors(*KEY).gyro_radps == pytest.approx((0.0, 0.0, 0.5), abs=1e-3)


def test_a_fallen_robot_reads_gravity_lying_and_nothing_on_its_feet():
    world = kinematic(robots=(KEY, (1, 2)), sensors=SensorParams(accelerometer=SensorNoise(), fsr=SensorNoise()))
    world.set_robot_pose(*KEY, Pose2D(0.0, 0.0, 0.0))
    world.set_robot_pose(1, 2, Pose2D(2000.0, 0.0, math.pi / 2))
    world.push_robot(*KEY, 2 * world.params.fall_impulse_ns, 0.0)  # forward: on its front
    world.push_robot(1, 2, 2 * world.params.fall_impulse_ns, 0.0)  # +x is its right: on its right side
    run(world, 1)
    front = world.sensors(*KEY)
    assert front.accelerometer_mps2 == pytest.approx((-G, 0.0, 0.0), abs=1e-9)
    assert front.fsr_total_kg == 0.0
    assert world.sensors(1, 2).accelerometer_mps2 == pytest.approx((0.0, G, 0.0), abs=1e-9)
    run(world, round(world.params.standup_duration_s / TICK) + 1)
    assert not world.is_fallen(*KEY)
    assert world.sensors(*KEY).accelerometer_mps2[2] == pytest.approx(G, abs=0.5)


# --------------------------------------------------------------------------- FSR
def test_fsr_sum_is_the_robot_weight_split_equally_when_standing():
    world = kinematic(sensors=SensorParams(fsr=SensorNoise()))
    run(world, 10, walk())
    readings = world.sensors(*KEY)
    assert readings.fsr_total_kg == pytest.approx(world.params.robot_mass_kg)
    assert sum(readings.fsr_left_kg) == pytest.approx(sum(readings.fsr_right_kg))
    noisy = kinematic(seed=2)
    run(noisy, 10, walk())
    assert noisy.sensors(*KEY).fsr_total_kg == pytest.approx(noisy.params.robot_mass_kg, rel=0.05)


def test_fsr_weight_moves_between_the_feet_with_the_gait_clock():
    params = SensorParams(fsr=SensorNoise())
    world = kinematic(sensors=params)
    left, totals = [], []

    def record():
        readings = world.sensors(*KEY)
        left.append(sum(readings.fsr_left_kg) / readings.fsr_total_kg)
        totals.append(readings.fsr_total_kg)

    run(world, 80, walk(2.0), record)  # 0.8 s: two gait periods of 0.4 s
    assert totals == pytest.approx([world.params.robot_mass_kg] * 80)
    per_period = round(params.gait_period_s / TICK)
    assert left[per_period // 4 - 1] == pytest.approx(1.0)  # single support on the left
    assert left[3 * per_period // 4 - 1] == pytest.approx(0.0)  # and on the right
    assert left[per_period - 1] == pytest.approx(0.5)  # double support
    assert left[:per_period] == pytest.approx(left[per_period:2 * per_period])  # periodic
    single = sum(1 for share in left if share in (0.0, 1.0)) / len(left)
    assert single == pytest.approx(1.0 - params.double_support_ratio, abs=0.08)
    run(world, 1, walk())  # stopping: both feet again
    assert sum(world.sensors(*KEY).fsr_left_kg) == pytest.approx(world.params.robot_mass_kg / 2)


def test_fsr_centre_of_pressure_moves_forward_when_braking():
    world = kinematic(sensors=SensorParams(fsr=SensorNoise()))
    run(world, 30, walk(2.0), lambda: world.sensors(*KEY))  # read every tick, as the server does
    run(world, 1, walk())  # stop: decelerating, the ZMP moves to the toes
    readings = world.sensors(*KEY)
    front = readings.fsr_left_kg[0] + readings.fsr_left_kg[1] + readings.fsr_right_kg[0] + readings.fsr_right_kg[1]
    assert front == pytest.approx(readings.fsr_total_kg)  # clamped to the front row


def test_fsr_split_and_left_share():
    layout = FSR_LAYOUTS[0]
    for x, y in FSR_LEFT_MM[:3]:
        values = fsr_split(2.0, x, y, layout)
        assert sum(values) == pytest.approx(2.0)
    assert fsr_split(1.0, 1000.0, 1000.0, layout) == pytest.approx((1.0, 0.0, 0.0, 0.0))  # clamped front-left
    assert fsr_split(1.0, -1000.0, -1000.0, layout) == pytest.approx((0.0, 0.0, 0.0, 1.0))
    assert left_share(0.0, 0.2) == pytest.approx(0.5)
    assert left_share(0.25, 0.2) == 1.0 and left_share(0.75, 0.2) == 0.0
    assert 0.5 < left_share(0.02, 0.2) < 1.0  # handing over


def test_acceleration_is_the_low_passed_velocity_change_since_the_last_reading():
    world = kinematic(sensors=SensorParams(accelerometer=SensorNoise()))
    tau = world.params.sensors.acceleration_time_constant_s
    run(world, 5, walk(2.0))  # not read: 0 -> 0.2 m/s over 5 ticks
    expected = 0.2 * -math.expm1(-5 * TICK / tau) / (5 * TICK)
    assert world.sensors(*KEY).accelerometer_mps2[0] == pytest.approx(expected, rel=0.05)
    assert world.sensors(*KEY).accelerometer_mps2[0] == pytest.approx(expected, rel=0.05)  # same tick


def test_a_velocity_that_jumps_every_tick_reads_as_little_acceleration():
    """The odometry slip's per-tick velocity noise is no jerk of the torso."""
    rng = np.random.default_rng(4)
    model = KinematicSensorModel(SensorParams(accelerometer=SensorNoise()), rng, mass_kg=5.0)
    readings = []
    for tick in range(1, 500):
        model.observe(tick * TICK, 0.2 + rng.normal(0.0, 0.02), rng.normal(0.0, 0.02), 0.0, 0.0, None)
        readings.append(model.truth().accelerometer_mps2[:2])
    raw_rms = math.sqrt(2.0) * 0.02 / TICK  # 2.8 m/s^2: what the raw tick difference would read
    assert np.sqrt(np.mean(np.square(readings[50:]))) < 0.25 * raw_rms


def test_model_alone():
    model = KinematicSensorModel(SensorParams(), np.random.default_rng(1), mass_kg=5.0)
    model.observe(0.01, 0.0, 0.0, 0.0, 0.0, None)
    assert model.truth().fsr_total_kg == pytest.approx(5.0)
    model.advance_gait(0.1, True)
    assert model.gait_phase == pytest.approx(0.25)
    assert sum(model.truth().fsr_left_kg) == pytest.approx(5.0)


# --------------------------------------------------------------------------- frame and determinism
def test_readings_fill_a_sensor_frame():
    world = kinematic()
    run(world, 2, walk(1.0))
    readings = world.sensors(*KEY)
    assert set(RobotSensorReadings.__dataclass_fields__) == {
        "joint_angles_rad", "accelerometer_mps2", "gyro_radps", "fsr_left_kg", "fsr_right_kg"}
    frame = SensorFrame(1, 10, False, False, [], [], None, **readings.frame_fields(), chest_button_presses=1)
    decoded = codec.SENSOR_FRAME.decode(codec.SENSOR_FRAME.encode(frame))
    assert decoded.joint_angles_rad == pytest.approx(readings.joint_angles_rad)
    assert msgspec.structs.astuple(decoded.accelerometer_mps2) == pytest.approx(readings.accelerometer_mps2)
    assert decoded.fsr_right_kg == pytest.approx(readings.fsr_right_kg)


def _scripted(seed: int) -> tuple:
    world = kinematic(robots=(KEY, (2, 1)), seed=seed, sensors=NOISY)
    trace = []
    for tick in range(200):
        world.command_motion(*KEY, walk(2.0 + math.sin(tick * 0.1), 0.3, 0.004, head_yaw=0.01 * tick))
        world.command_motion(2, 1, walk(-1.0, joints=STAND if tick % 2 else None))
        if tick == 77:
            world.push_robot(2, 1, 0.0, 3.0)
        world.step(TICK)
        trace.append((world.sensors(*KEY), world.sensors(2, 1), world.robot_truths()))
    return tuple(trace)


def test_kinematic_readings_are_deterministic():
    assert _scripted(9) == _scripted(9)
    assert _scripted(9) != _scripted(10)
