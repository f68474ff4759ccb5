"""Dynamic fidelity: an articulated Nao standing, pushed, falling; its servos and sensors.

Default suite: short runs at 2 ms (plus one at 1 ms). ``slow``: the 60 s stands and the
pushes at 1 ms.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from match_runtime.messages import Pose2D
from world_sim.dynamic_bench import bench_dynamic
from world_sim.dynamic_robot import (KNOCK_OVER_IMPULSE_NS, SAFE_IMPULSE_NS, DynamicParams, DynamicWorld,
                                     NaoSensorParams, SensorNoise, _rotation_from_vector,
                                     _rotation_vector)
from world_sim.nao_model import (FOOT_HEIGHT, FSR_LEFT_MM, JOINT_INDEX, JOINT_NAMES, STAND_POSE, TOTAL_MASS_KG,
                                 pose_array)

KEY = (1, 1)
TICK = 0.01


def _world(substep_s: float = 0.002, **params) -> DynamicWorld:
    return DynamicWorld([KEY], DynamicParams(substep_s=substep_s, **params), seed=7)


def _run(world: DynamicWorld, seconds: float, each_tick=None) -> None:
    for _ in range(round(seconds / TICK)):
        world.step(TICK)
        if each_tick is not None:
            each_tick()


def _stand_for(seconds: float, substep_s: float) -> None:
    world = _world(substep_s)
    nao = world.robot(KEY)
    start_height = nao.torso_height_m()
    heights, fallen = [], []

    def record():
        heights.append(nao.torso_height_m())
        fallen.append(nao.fallen)
        world.set_targets(KEY, STAND_POSE)  # the motion cycle re-sends the stand every tick

    _run(world, seconds, record)
    assert not any(fallen)
    assert max(abs(h - start_height) for h in heights) < 0.02  # within 2 cm all the time
    assert nao.torso_tilt_rad() < 0.02
    assert np.abs(nao.joint_angles_true() - pose_array(STAND_POSE)).max() < 0.01


def test_standing_nao_stays_up_for_10_s_at_2_ms():
    _stand_for(10.0, 0.002)


def test_standing_nao_stays_up_for_3_s_at_1_ms():
    _stand_for(3.0, 0.001)


@pytest.mark.slow
@pytest.mark.parametrize("substep_s", [0.001, 0.002])
def test_standing_nao_stays_up_for_60_s(substep_s):
    _stand_for(60.0, substep_s)


def _push_and_watch(substep_s: float, impulse, seconds: float = 1.5):
    world = _world(substep_s)
    nao = world.robot(KEY)
    _run(world, 0.1)
    nao.push(impulse)
    fallen_at = None
    for tick in range(round(seconds / TICK)):
        world.step(TICK)
        if fallen_at is None and nao.fallen:
            fallen_at = (tick + 1) * TICK
    return world, nao, fallen_at


@pytest.mark.parametrize("direction_deg", [0, 90, 180, 270])
def test_documented_impulse_knocks_it_over_and_fallen_is_set_within_1_s(direction_deg):
    a = math.radians(direction_deg)
    impulse = (KNOCK_OVER_IMPULSE_NS * math.cos(a), KNOCK_OVER_IMPULSE_NS * math.sin(a), 0.0)
    world, nao, fallen_at = _push_and_watch(0.002, impulse)
    assert fallen_at is not None and fallen_at <= 1.0
    assert nao.torso_height_m() < 0.15  # lying on the ground
    assert world.robot_truths()[0].fallen
    # the accelerometer now sees gravity along the torso axis that points up
    acc = nao.truth().accelerometer_mps2
    assert np.linalg.norm(acc) == pytest.approx(9.81, abs=1.5)
    assert abs(acc[2]) < 3.0


@pytest.mark.parametrize("direction_deg", [0, 45, 90, 135, 180, 225, 270, 315])
def test_smaller_impulse_does_not_knock_it_over(direction_deg):
    a = math.radians(direction_deg)
    impulse = (SAFE_IMPULSE_NS * math.cos(a), SAFE_IMPULSE_NS * math.sin(a), 0.0)
    _, nao, fallen_at = _push_and_watch(0.002, impulse, seconds=2.0)
    assert fallen_at is None
    assert nao.torso_height_m() > 0.30


@pytest.mark.slow
@pytest.mark.parametrize("direction_deg", [0, 45, 90, 135, 180, 225, 270, 315])
def test_pushes_at_1_ms(direction_deg):
    a = math.radians(direction_deg)
    unit = (math.cos(a), math.sin(a), 0.0)
    _, _, fallen_at = _push_and_watch(0.001, [KNOCK_OVER_IMPULSE_NS * u for u in unit])
    assert fallen_at is not None and fallen_at <= 1.0
    _, _, fallen_at = _push_and_watch(0.001, [SAFE_IMPULSE_NS * u for u in unit], seconds=2.0)
    assert fallen_at is None


def test_reset_standing_after_a_fall_clears_fallen_and_places_the_robot():
    world, nao, fallen_at = _push_and_watch(0.002, (-KNOCK_OVER_IMPULSE_NS, 0.0, 0.0))
    assert fallen_at is not None
    world.reset_standing(KEY, Pose2D(1200.0, -800.0, 2.5))
    assert not nao.fallen
    _run(world, 1.0)
    assert not nao.fallen
    pose = nao.pose()
    assert (pose.x_mm, pose.y_mm, pose.theta_rad) == pytest.approx((1200.0, -800.0, 2.5), abs=5.0)
    assert pose.theta_rad == pytest.approx(2.5, abs=0.01)
    assert nao.torso_height_m() == pytest.approx(0.3146, abs=0.01)


def test_fsr_sum_is_the_robot_weight_when_standing():
    world = _world()
    _run(world, 0.5)
    truth = world.robot(KEY).truth()
    assert truth.fsr_total_kg == pytest.approx(TOTAL_MASS_KG, rel=0.10)
    # both feet carry about half, and every sensor carries some
    assert truth.fsr_left_kg.sum() == pytest.approx(TOTAL_MASS_KG / 2, rel=0.10)
    assert truth.fsr_right_kg.sum() == pytest.approx(TOTAL_MASS_KG / 2, rel=0.10)
    assert np.all(truth.fsr_left_kg > 0.1) and np.all(truth.fsr_right_kg > 0.1)
    noisy = world.sensors(KEY)
    assert noisy.fsr_total_kg == pytest.approx(TOTAL_MASS_KG, rel=0.10)


def test_fsr_follows_the_weight_to_one_foot():
    world = _world()
    nao = world.robot(KEY)
    # shift the torso over the left foot with the hip and ankle rolls (legs as a parallelogram);
    # the quick shift sets the robot rocking from foot to foot for about a second
    world.set_targets(KEY, {"LHipRoll": -0.12, "RHipRoll": -0.12, "LAnkleRoll": 0.12, "RAnkleRoll": 0.12})
    _run(world, 2.0)
    truth = nao.truth()
    assert not nao.fallen
    assert truth.fsr_left_kg.sum() > 1.3 * truth.fsr_right_kg.sum()
    assert truth.fsr_total_kg == pytest.approx(TOTAL_MASS_KG, rel=0.10)


def test_fsr_reads_the_mean_of_the_ticks_substeps():
    """A contact under the front-left sensor in one substep of two and none in the other
    (the foot in the air) reads half its force on that sensor alone."""
    world = _world()
    nao = world.robot(KEY)
    foot = nao.model.bodies["LFoot"].getWorldTransform().matrix()
    x_mm, y_mm = FSR_LEFT_MM[0]
    point = (foot @ np.array([x_mm / 1000.0, y_mm / 1000.0, -FOOT_HEIGHT / 1000.0, 1.0]))[:3]
    nao.add_foot_contacts(([(point.tolist(), 2.0 * 9.81)], []))
    nao.add_foot_contacts(([], []))
    nao.end_tick(TICK)
    truth = nao.truth()
    assert truth.fsr_left_kg == pytest.approx([1.0, 0.0, 0.0, 0.0], abs=1e-6)
    assert truth.fsr_right_kg == pytest.approx([0.0] * 4)
    nao.end_tick(TICK)  # no substep since: the sums start again from zero
    assert nao.truth().fsr_total_kg == 0.0


def test_imu_reads_gravity_up_and_no_rotation_when_standing():
    world = _world()
    _run(world, 0.5)
    truth = world.robot(KEY).truth()
    assert truth.accelerometer_mps2 == pytest.approx([0.0, 0.0, 9.81], abs=0.05)
    assert truth.gyro_radps == pytest.approx([0.0, 0.0, 0.0], abs=0.01)
    noisy = world.sensors(KEY)
    assert noisy.accelerometer_mps2[2] == pytest.approx(9.81, abs=0.5)


def test_gyro_sees_a_turn_in_the_torso_frame():
    world = _world()
    nao = world.robot(KEY)
    _run(world, 0.1)
    nao.push((0.0, SAFE_IMPULSE_NS, 0.0))  # sideways (+y): the robot rolls about its x axis first
    peak = np.zeros(3)
    for _ in range(20):
        world.step(TICK)
        gyro = nao.truth().gyro_radps
        peak = np.where(np.abs(gyro) > np.abs(peak), gyro, peak)
    assert abs(peak[0]) > 0.1 and abs(peak[0]) > 3 * abs(peak[1])


@pytest.mark.parametrize("vector", [(0.0, 0.0, 0.0), (1e-7, 0.0, 0.0), (0.1, -0.2, 0.3),
                                    (0.0, 0.0, math.pi - 1e-3), (0.0, 0.0, math.pi),
                                    (-2.0, 1.0, 0.5)])
def test_rotation_vector_inverts_the_rotation_matrix(vector):
    vector = np.array(vector)
    got = _rotation_vector(_rotation_from_vector(*vector))
    assert _rotation_from_vector(*got) == pytest.approx(_rotation_from_vector(*vector), abs=1e-9)
    if np.linalg.norm(vector) < math.pi - 1e-6:  # below a half turn the vector is unique
        assert got == pytest.approx(vector, abs=1e-7)


def test_gyro_is_the_mean_rate_of_the_tick_not_the_velocity_at_its_end():
    """The torso turned 0.01 rad about the vertical since the last tick and is at rest now:
    the gyro reads the tick's mean rate (1 rad/s about the world's z axis, in the torso
    frame), not the velocity at the end of the tick (0)."""
    world = _world()
    nao = world.robot(KEY)
    _run(world, 0.1)
    q = nao.skeleton.getPositions()
    before = _rotation_from_vector(*q[:3])
    turn = _rotation_from_vector(0.0, 0.0, 0.01)
    q[:3] = _rotation_vector(turn @ before)
    nao.skeleton.setPositions(q)
    nao.skeleton.setVelocities(np.zeros(len(q)))
    nao.end_tick(TICK)
    expected = before.T @ np.array([0.0, 0.0, 0.01 / TICK])
    assert nao.truth().gyro_radps == pytest.approx(expected, abs=1e-3)


NOISY = NaoSensorParams(
    joint_angle=SensorNoise(std=0.002, bias=0.001),
    accelerometer=SensorNoise(std=0.05, bias=(0.02, -0.03, 0.04)),
    gyro=SensorNoise(std=0.01, bias=-0.005),
    fsr=SensorNoise(std=0.02, bias=0.01),
)


def test_sensor_noise_statistics_over_10000_samples():
    world = DynamicWorld([KEY], DynamicParams(substep_s=0.002, sensors=NOISY), seed=3)
    nao = world.robot(KEY)
    _run(world, 0.3)
    truth = nao.truth()
    n = 10_000
    samples = [nao.sensors() for _ in range(n)]  # the state does not change in between
    checks = [
        ("joint", np.array([s.joint_angles_rad for s in samples]) - truth.joint_angles_rad,
         np.full(len(JOINT_NAMES), 0.001), 0.002),
        ("acc", np.array([s.accelerometer_mps2 for s in samples]) - truth.accelerometer_mps2,
         np.array([0.02, -0.03, 0.04]), 0.05),
        ("gyro", np.array([s.gyro_radps for s in samples]) - truth.gyro_radps, np.full(3, -0.005), 0.01),
        ("fsr", np.array([np.concatenate([s.fsr_left_kg, s.fsr_right_kg]) for s in samples])
         - np.concatenate([truth.fsr_left_kg, truth.fsr_right_kg]), np.full(8, 0.01), 0.02),
    ]
    for name, errors, bias, std in checks:
        assert errors.shape[0] == n
        np.testing.assert_allclose(errors.mean(axis=0), bias, rtol=0.10, err_msg=f"{name} mean")
        np.testing.assert_allclose(errors.std(axis=0), std, rtol=0.10, err_msg=f"{name} std")


def test_sensor_noise_is_seeded():
    def readings(seed):
        world = DynamicWorld([KEY, (1, 2)], DynamicParams(substep_s=0.002, sensors=NOISY), seed=seed)
        _run(world, 0.05)
        return [world.sensors(k).joint_angles_rad for k in world.robot_keys()]

    first, again, other = readings(11), readings(11), readings(12)
    np.testing.assert_array_equal(first[0], again[0])
    np.testing.assert_array_equal(first[1], again[1])
    assert not np.array_equal(first[0], other[0])
    assert not np.array_equal(first[0], first[1])  # each robot has its own generator


def test_per_robot_bias_spread_is_drawn_once():
    params = DynamicParams(substep_s=0.002, sensors=NaoSensorParams(gyro=SensorNoise(std=0.0, bias_spread=0.01)))
    world = DynamicWorld([KEY, (1, 2)], params, seed=5)
    _run(world, 0.1)
    a1, a2 = world.sensors(KEY).gyro_radps, world.sensors(KEY).gyro_radps
    b = world.sensors((1, 2)).gyro_radps
    np.testing.assert_array_equal(a1, a2)  # a constant offset
    assert not np.allclose(a1, b)


def test_encoder_quantization():
    params = DynamicParams(substep_s=0.002, sensors=NaoSensorParams(
        joint_angle=SensorNoise(std=0.0), joint_encoder_resolution_rad=2 * math.pi / 4096))
    world = DynamicWorld([KEY], params)
    _run(world, 0.05)
    steps = world.sensors(KEY).joint_angles_rad / (2 * math.pi / 4096)
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)


def test_targets_beyond_the_limits_are_clamped_and_limits_hold():
    world = _world()
    nao = world.robot(KEY)
    lower, upper = nao.model.lower_rad, nao.model.upper_rad
    # arms and head far beyond their limits (legs keep the stand)
    world.set_targets(KEY, {"HeadYaw": 5.0, "HeadPitch": -3.0, "LShoulderRoll": 4.0, "RShoulderRoll": -4.0,
                            "LElbowRoll": 2.0, "RElbowRoll": -2.0, "LWristYaw": 9.0})
    targets = nao.targets()
    assert targets["HeadYaw"] == pytest.approx(upper[JOINT_INDEX["HeadYaw"]])
    assert targets["HeadPitch"] == pytest.approx(lower[JOINT_INDEX["HeadPitch"]])
    worst = 0.0

    def check():
        nonlocal worst
        angles = nao.joint_angles_true()
        worst = max(worst, float(np.max(lower - angles)), float(np.max(angles - upper)))

    _run(world, 1.0, check)
    assert worst < 0.01
    assert nao.joint_angles_true()[JOINT_INDEX["HeadYaw"]] == pytest.approx(upper[JOINT_INDEX["HeadYaw"]], abs=0.01)


def test_joint_limits_hold_through_a_fall():
    world = _world()
    nao = world.robot(KEY)
    lower, upper = nao.model.lower_rad, nao.model.upper_rad
    worst = 0.0

    def check():
        nonlocal worst
        angles = nao.joint_angles_true()
        worst = max(worst, float(np.max(lower - angles)), float(np.max(angles - upper)))

    nao.set_stiffness(0.0)
    _run(world, 2.0, check)
    assert nao.torso_height_m() < 0.25  # a limp robot collapses
    assert worst < 0.02


@pytest.mark.parametrize("torque_model", ["rated", "dc_motor"])
def test_servo_speed_limit(torque_model):
    # weightless: no load, so the DC motor too runs up to (about) its no-load speed
    world = _world(gravity_mps2=0.0, servo_torque_model=torque_model)
    nao = world.robot(KEY)
    index = JOINT_INDEX["LShoulderPitch"]
    speed = nao.model.speed_radps[index]
    world.set_targets(KEY, {"LShoulderPitch": -1.5})  # 3 rad away: at most speed rad/s
    previous = nao.joint_angles_true()[index]
    fastest = 0.0
    for _ in range(80):  # 0.8 s: there, overshoot and settle
        world.step(TICK)
        angle = nao.joint_angles_true()[index]
        fastest = max(fastest, abs(angle - previous) / TICK)
        previous = angle
    assert fastest <= speed * 1.02
    assert fastest >= speed * 0.8  # it does move at about the servo's speed
    assert previous == pytest.approx(-1.5, abs=0.02)


def test_dc_motor_torque_falls_with_speed_and_brakes_with_stall_torque():
    world = _world(servo_torque_model="dc_motor")
    nao = world.robot(KEY)
    knee = JOINT_INDEX["LKneePitch"]
    dof = int(nao.model.dof_index[knee])
    stall, no_load = nao.model.stall_torque_nm[knee], nao.model.speed_radps[knee]
    assert stall == pytest.approx(7.78) and no_load == pytest.approx(6.40)
    velocities = np.zeros(nao.skeleton.getNumDofs())
    for speed, upper, lower in [(0.0, stall, -stall), (0.5 * no_load, 0.5 * stall, -stall),
                                (-0.25 * no_load, stall, -0.75 * stall), (1.2 * no_load, 0.0, -stall)]:
        velocities[dof] = speed
        nao.skeleton.setVelocities(velocities)
        nao.before_substep()
        assert nao.skeleton.getForceUpperLimit(dof) == pytest.approx(upper)
        assert nao.skeleton.getForceLowerLimit(dof) == pytest.approx(lower)
    assert np.isinf(nao.skeleton.getForceUpperLimit(0))  # the free root joint stays unbounded
    nao.set_stiffness(0.5)
    velocities[dof] = 0.0
    nao.skeleton.setVelocities(velocities)
    nao.before_substep()
    assert nao.skeleton.getForceUpperLimit(dof) == pytest.approx(0.5 * stall)
    with pytest.raises(ValueError, match="servo_torque_model"):
        DynamicParams(servo_torque_model="ideal")


@pytest.mark.parametrize("torque_model", ["rated", "dc_motor"])
def test_servo_torque_limit_gives_way(torque_model):
    world = _world(servo_torque_model=torque_model)
    nao = world.robot(KEY)
    _run(world, 0.2)
    nao.set_stiffness(0.02)  # 2 % of the torque: the knees cannot carry the robot
    _run(world, 1.5)
    assert nao.torso_height_m() < 0.26
    nao2 = _world().robot(KEY)
    assert np.all(nao2.stiffness == 1.0)


@pytest.mark.parametrize("torque_model", ["rated", "dc_motor"])
def test_per_joint_stiffness_scales_only_those_joints(torque_model):
    world = _world(servo_torque_model=torque_model)
    nao = world.robot(KEY)
    ankle, knee = JOINT_INDEX["LAnklePitch"], JOINT_INDEX["LKneePitch"]
    limit = nao.model.stall_torque_nm if torque_model == "dc_motor" else nao.model.torque_nm
    nao.set_stiffness({"LAnklePitch": 0.25, "RHipYawPitch": 0.5})
    stiffness = nao.stiffness
    assert stiffness[ankle] == 0.25 and stiffness[knee] == 1.0
    # one motor: the right HipYawPitch's value holds for both when the left one is not named
    assert stiffness[JOINT_INDEX["LHipYawPitch"]] == stiffness[JOINT_INDEX["RHipYawPitch"]] == 0.5
    nao.skeleton.setVelocities(np.zeros(nao.skeleton.getNumDofs()))
    nao.before_substep()
    dofs = nao.model.dof_index
    assert nao.skeleton.getForceUpperLimit(int(dofs[ankle])) == pytest.approx(0.25 * limit[ankle])
    assert nao.skeleton.getForceUpperLimit(int(dofs[knee])) == pytest.approx(limit[knee])
    values = np.full(len(JOINT_NAMES), 2.0)  # clipped to 1
    values[JOINT_INDEX["LHipYawPitch"]] = 0.3
    nao.set_stiffness(values)
    assert np.max(nao.stiffness) == 1.0 and nao.stiffness[JOINT_INDEX["RHipYawPitch"]] == 0.3
    with pytest.raises(ValueError, match="JOINT_NAMES"):
        nao.set_stiffness([1.0, 0.5])
    with pytest.raises(KeyError, match="Knee"):
        nao.set_stiffness({"Knee": 0.5})


def test_hip_yaw_pitch_pair_moves_as_one_motor():
    # weightless and lifted off the ground, so the feet do not hold the legs
    world = _world(gravity_mps2=0.0)
    nao = world.robot(KEY)
    positions = nao.skeleton.getPositions()
    positions[5] += 0.5
    nao.skeleton.setPositions(positions)
    left, right = JOINT_INDEX["LHipYawPitch"], JOINT_INDEX["RHipYawPitch"]
    world.set_targets(KEY, {"LHipYawPitch": -0.6, "RHipYawPitch": 0.2})  # one motor: the left one wins
    assert nao.targets()["RHipYawPitch"] == -0.6
    gap = 0.0

    def check():
        nonlocal gap
        angles = nao.joint_angles_true()
        gap = max(gap, abs(angles[left] - angles[right]))

    _run(world, 0.5, check)
    assert nao.joint_angles_true()[[left, right]] == pytest.approx([-0.6, -0.6], abs=0.01)
    world.set_targets(KEY, {"RHipYawPitch": 0.3})  # alone, the right one sets the pair
    _run(world, 0.5, check)
    assert nao.joint_angles_true()[[left, right]] == pytest.approx([0.3, 0.3], abs=0.01)
    assert gap < 0.01


def test_hip_yaw_pitch_pair_standing():
    world = _world()
    nao = world.robot(KEY)
    left, right = JOINT_INDEX["LHipYawPitch"], JOINT_INDEX["RHipYawPitch"]
    world.set_targets(KEY, {"LHipYawPitch": -0.2})
    _run(world, 1.0)
    assert not nao.fallen
    assert nao.joint_angles_true()[[left, right]] == pytest.approx([-0.2, -0.2], abs=0.01)


def test_unknown_joint_and_bad_tick_are_rejected():
    world = _world()
    with pytest.raises(KeyError):
        world.set_targets(KEY, {"LToe": 0.0})
    with pytest.raises(ValueError):
        world.step(0.003)
    with pytest.raises(KeyError):
        world.robot((2, 9))
    with pytest.raises(ValueError):
        DynamicParams(substep_s=0.002, servo_gain_per_s=600.0)


def test_robots_touching_are_reported():
    world = DynamicWorld([(1, 1), (2, 1)], DynamicParams(substep_s=0.002))
    world.reset_standing((1, 1), Pose2D(0.0, 0.0, 0.0))
    world.reset_standing((2, 1), Pose2D(190.0, 0.0, math.pi))  # face to face, almost touching
    world.push((1, 1), (1.5, 0.0, 0.0))
    seen = set()
    for _ in range(50):
        seen.update(world.step(TICK).robot_contacts)
    assert ((1, 1), (2, 1)) in seen
    truths = world.robot_truths()
    assert [(t.team, t.player) for t in truths] == [(1, 1), (2, 1)]


def test_bench_dynamic_returns_a_real_time_factor():
    rtf = bench_dynamic(1, 2, 0.1)
    assert rtf > 0


def test_robots_in_a_world_owned_by_the_caller_with_its_own_substep_loop():
    import dartpy as dart

    world = dart.simulation.World()
    world.setTimeStep(0.002)
    deactivation = world.getDeactivationOptions()
    deactivation.mEnabled = False
    world.setDeactivationOptions(deactivation)
    dynamic = DynamicWorld([KEY], DynamicParams(substep_s=0.002), world=world)  # adds the ground too
    assert dynamic.world is world
    for _ in range(50):
        for _ in range(5):
            dynamic.before_substep()
            world.step(False)
            dynamic.after_substep()
        dynamic.end_tick(TICK)
    nao = dynamic.robot(KEY)
    assert not nao.fallen
    assert nao.truth().fsr_total_kg == pytest.approx(TOTAL_MASS_KG, rel=0.10)
    contact = world.getLastCollisionResult().getContacts()[0]
    owners = {dynamic.shape_owner(contact.collisionObject1.getShape()),
              dynamic.shape_owner(contact.collisionObject2.getShape())}
    assert (KEY, "LFoot") in owners or (KEY, "RFoot") in owners
    with pytest.raises(ValueError):
        DynamicWorld([KEY], DynamicParams(substep_s=0.001), world=world)
