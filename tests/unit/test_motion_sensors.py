"""The motion engine's robot model against the simulated Nao (world_sim.nao_model): same
joints, axes, link lengths, masses and FSRs; sensor conversion, the inertial filter and
the sensor-reading provider."""

from __future__ import annotations

import math

import numpy as np
import pytest

from match_runtime.config import MatchConfig
from match_runtime.messages import SensorFrame, Vec3
from robot_agent.framework import Inputs, ModuleContext
from robot_agent.motion_engine import kinematics as kin
from robot_agent.motion_engine import nao_model as nao
from robot_agent.motion_engine.provider import (
    DortmundWalkSensorProvider,
    MotionSensorData,
    motion_sensor_data,
)
from robot_agent.motion_engine.walking_engine import (
    InertialFilter,
    SensorAdapter,
    body_angles_from_accelerometer,
    walk_sensors,
)
from robot_agent.representations import BallModel, FallDownState, MotionRequest

sim = pytest.importorskip("world_sim.nao_model")
RNG = np.random.default_rng(5)


def test_joint_names_fsr_order_and_masses_match_the_simulated_nao():
    assert nao.SENSOR_JOINT_NAMES == sim.JOINT_NAMES
    assert nao.FSR_LEFT == pytest.approx(np.array(sim.FSR_LEFT_MM) / 1000.0)
    assert nao.FSR_RIGHT == pytest.approx(np.array(sim.FSR_RIGHT_MM) / 1000.0)
    assert nao.TOTAL_MASS == pytest.approx(sim.TOTAL_MASS_KG, abs=1e-3)
    for spec in sim.NAO_JOINTS:
        index = nao.JOINT_INDEX[spec.name]
        assert (nao.JOINT_MIN[index], nao.JOINT_MAX[index]) == pytest.approx(
            (spec.lower_rad, spec.upper_rad), abs=2e-4), spec.name


def _axis_rotation(axis, angle) -> np.ndarray:
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * k @ k


def _sim_chain(q: dict[str, float]):
    """Link frames (rotation, origin in m, torso frame) of the simulated Nao's joint specs."""
    frames = {"Torso": (np.eye(3), np.zeros(3))}
    for spec in sim.NAO_JOINTS:
        rot, pos = frames[spec.parent]
        origin = pos + rot @ (np.array(spec.origin_mm) / 1000.0)
        frames[spec.child] = (rot @ _axis_rotation(spec.axis, q.get(spec.name, 0.0)), origin)
    return frames


def test_leg_forward_kinematics_is_the_simulated_nao_chain():
    for _ in range(100):
        q = RNG.uniform(nao.JOINT_MIN, nao.JOINT_MAX)
        q[nao.R_LEG] = q[nao.L_LEG]
        frames = _sim_chain({name: q[nao.JOINT_INDEX[name]] for name in sim.JOINT_NAMES})
        for side, link in ((nao.LEFT, "LFoot"), (nao.RIGHT, "RFoot")):
            start = nao.LEG_START[side]
            rot, ankle = kin.leg_forward(side, q[start:start + 6])
            assert ankle == pytest.approx(frames[link][1], abs=1e-9)
            assert rot == pytest.approx(frames[link][0], abs=1e-9)


def test_center_of_mass_is_the_simulated_nao_s():
    for _ in range(50):
        q = RNG.uniform(nao.JOINT_MIN, nao.JOINT_MAX)
        q[nao.R_LEG] = q[nao.L_LEG]
        q[nao.JOINT_INDEX["LHand"]] = q[nao.JOINT_INDEX["RHand"]] = 0.0
        frames = _sim_chain({name: q[nao.JOINT_INDEX[name]] for name in sim.JOINT_NAMES})
        total = np.zeros(3)
        for link in sim.NAO_LINKS:
            rot, pos = frames[link.name]
            total += link.mass_kg * (pos + rot @ (np.array(link.com_mm) / 1000.0))
        assert kin.center_of_mass(q) == pytest.approx(total / sim.TOTAL_MASS_KG, abs=2e-4)


def test_joint_arrays_convert_between_the_two_orders():
    q = RNG.uniform(nao.JOINT_MIN, nao.JOINT_MAX)
    wire = nao.to_names(q, nao.SENSOR_JOINT_NAMES)
    assert len(wire) == 24
    back = nao.from_names(wire, nao.SENSOR_JOINT_NAMES)
    hands = [nao.JOINT_INDEX["LHand"], nao.JOINT_INDEX["RHand"]]
    assert np.delete(back, hands) == pytest.approx(np.delete(q, hands))
    assert back[hands] == pytest.approx([0.0, 0.0])


def test_body_angles_from_gravity():
    assert body_angles_from_accelerometer((0.0, 0.0, 9.81)) == pytest.approx((0.0, 0.0))
    assert body_angles_from_accelerometer((-9.81, 0.0, 0.0))[1] == pytest.approx(math.pi / 2)
    assert body_angles_from_accelerometer((9.81, 0.0, 0.0))[1] == pytest.approx(-math.pi / 2)
    roll, _ = body_angles_from_accelerometer((0.0, 9.81 * math.sin(0.3), 9.81 * math.cos(0.3)))
    assert roll == pytest.approx(0.3)


def test_the_inertial_filter_ignores_impacts_and_follows_real_rotations():
    f = InertialFilter()
    f.update((0.0, 0.0, 9.81), (0.0, 0.0, 0.0))
    for _ in range(3):  # foot impacts: short sideways accelerations, no rotation
        angles = f.update((6.0, -6.0, 9.81), (0.0, 0.0, 0.0))
    assert max(abs(a) for a in angles) < 0.1
    g = InertialFilter()
    g.update((0.0, 0.0, 9.81), (0.0, 0.0, 0.0))
    tilt = 0.0
    for _ in range(60):  # falling forward at 2 rad/s for 0.6 s
        tilt += 0.02
        angles = g.update((-9.81 * math.sin(tilt), 0.0, 9.81 * math.cos(tilt)), (0.0, 2.0, 0.0))
    assert angles[1] == pytest.approx(1.2, abs=0.02)
    for _ in range(300):  # lying still on the front: gravity alone
        angles = g.update((-9.81, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert angles[1] == pytest.approx(math.pi / 2, abs=0.05)


def test_sensor_adapter_builds_walk_sensors():
    adapter = SensorAdapter()
    joints = nao.to_names(np.linspace(-0.1, 0.1, nao.NUM_JOINTS), nao.SENSOR_JOINT_NAMES)
    sensors = adapter(joints, nao.SENSOR_JOINT_NAMES, (0.0, 0.0, 9.81), (0.1, -0.2, 0.3),
                      (1.0, 1.0, 1.0, 1.0), (1.0, 1.0, 1.0, 1.0))
    assert sensors.gyro == (0.1, -0.2)
    assert sensors.body_angles == pytest.approx((0.0, 0.0))
    assert sensors.joint_angles[nao.JOINT_INDEX["RKneePitch"]] == pytest.approx(
        joints[nao.SENSOR_JOINT_NAMES.index("RKneePitch")])
    assert sensors.fsr_left == (1.0, 1.0, 1.0, 1.0)
    empty = walk_sensors()
    assert empty.joint_angles is None and empty.gyro is None and empty.body_angles is None


def _frame(acc=(0.0, 0.0, 9.81)) -> SensorFrame:
    return SensorFrame(tick=0, sim_time_ms=0, cognition=False, fallen=False, team_messages=[],
                       gc_packets=[], snapshot=None,
                       joint_angles_rad=[0.0] * 24, accelerometer_mps2=Vec3(*acc),
                       gyro_radps=Vec3(0.0, 0.0, 0.0), fsr_left_kg=[0.6] * 4,
                       fsr_right_kg=[0.6] * 4)


def test_the_sensor_provider_reads_motion_sensor_data_and_detects_a_fall():
    data = motion_sensor_data(_frame())
    assert data.accelerometer_mps2 == (0.0, 0.0, 9.81) and len(data.fsr_left_kg) == 4
    module = DortmundWalkSensorProvider.create(ModuleContext(team=1, player=2,
                                                             config=MatchConfig()))
    assert MotionSensorData in module.REQUIRES

    def tick(sensors: MotionSensorData):
        board = {MotionRequest: MotionRequest(), FallDownState: FallDownState(),
                 BallModel: BallModel(), MotionSensorData: sensors}
        return module.provide(Inputs(board, module.REQUIRES, "test"))

    for _ in range(20):
        _, _, state = tick(data)
    assert not state.fallen and len(state.joint_targets_rad) == 24
    lying = motion_sensor_data(_frame(acc=(-9.81, 0.0, 0.0)))
    for _ in range(200):
        _, _, state = tick(lying)
    assert state.fallen or state.motion in ("fallen", "special")
    empty = MotionSensorData()
    assert tick(empty)[2] is not None  # no readings: no feedback, still runs
