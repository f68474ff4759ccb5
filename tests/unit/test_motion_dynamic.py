"""The walking engine on the articulated Nao in DART (world_sim.dynamic_robot): a first
check of the default parameters, not the issue's acceptance benchmark. Slow (about a
minute each): ``pytest -m slow tests/unit/test_motion_dynamic.py``."""

from __future__ import annotations

import math

import pytest

from match_runtime.messages import Pose2D
from robot_agent.motion_engine import nao_model as nao
from robot_agent.motion_engine.walking_engine import WalkingEngine

dynamic = pytest.importorskip("world_sim.dynamic_robot")

pytestmark = pytest.mark.slow


def _walk(speed, seconds: float):
    engine = WalkingEngine()
    world = dynamic.DynamicWorld([(1, 1)], dynamic.DynamicParams(substep_s=0.002))
    key = world.robot_keys()[0]
    stand = engine.stand_joints()
    names = nao.SENSOR_JOINT_NAMES
    world.reset_standing(key, Pose2D(0.0, 0.0, 0.0), dict(zip(names, nao.to_names(stand, names))))
    robot = world.robot(key)
    engine.request_speed(*speed)
    track, heading, last = [], 0.0, 0.0
    for tick in range(round(seconds / 0.01)):
        frame = engine.tick()
        world.set_targets(key, dict(zip(names, nao.to_names(frame.joints, names))))
        world.step(0.01)
        pose = robot.pose()
        heading += math.remainder(pose.theta_rad - last, 2.0 * math.pi)
        last = pose.theta_rad
        track.append((tick * 0.01, pose.x_mm / 1000.0, pose.y_mm / 1000.0, heading))
        if robot.fallen:
            return track, True
    return track, False


def _steady(track, start: float):
    """Speed (m/s) and turn rate (rad/s) from ``start`` s to the end."""
    rows = [r for r in track if r[0] >= start]
    (t0, x0, y0, h0), (t1, x1, y1, h1) = rows[0], rows[-1]
    return math.hypot(x1 - x0, y1 - y0) / (t1 - t0), (h1 - h0) / (t1 - t0)


def test_stands_still():
    track, fell = _walk((0.0, 0.0, 0.0), 3.0)
    assert not fell
    assert math.hypot(track[-1][1], track[-1][2]) < 0.005


@pytest.mark.parametrize("speed, seconds", [((0.3, 0.0, 0.0), 20.0), ((0.0, 0.15, 0.0), 12.0)])
def test_walks_without_falling_at_the_requested_speed(speed, seconds):
    track, fell = _walk(speed, seconds)
    assert not fell
    measured, _ = _steady(track, 5.0)
    assert measured == pytest.approx(math.hypot(speed[0], speed[1]), rel=0.1)
