"""Kick and stand-up on the articulated Nao in DART: laying a Nao down, the bench's frames,
and (slow) kicks of a real ball and the selector's stand-up choice.

Slow ones: ``pytest -m slow tests/unit/test_motion_kick_standup_dynamic.py``. The slow
kick tests run on the world's default servos (the DC motors) and assert the issue's 3 m for
front kicks (measured 3.5..4.0 m for these balls; 20 seeded kicks: see ``kick_standup_bench``).
A robot the referee puts back on its feet stays up and plays no stand-up. The stand-up
from the back gets the robot on its feet (``measure_standup``: 10, 9, 10, 10 of 10 for
seeds 0 to 3, with the balance feedback on its rise); the one from the front rolls it onto
its back, and the one from the back then stands it up (10, 9, 10, 10 of 10 for seeds 0 to 3).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from match_runtime.messages import Pose2D
from robot_agent.motion_engine import kick_standup_bench as bench
from robot_agent.motion_engine.motion_selector import (
    SPECIAL,
    STAND_UP_BACK,
    STAND_UP_FRONT,
    MotionCommand,
)

dynamic = pytest.importorskip("world_sim.dynamic_robot")
from world_sim.physics import PhysicsWorld  # noqa: E402


@pytest.mark.parametrize("face_down", [True, False])
@pytest.mark.parametrize("yaw", [0.0, 2.0, -math.pi])
def test_a_nao_laid_down_lies_on_its_front_or_back_at_rest(face_down, yaw):
    world = dynamic.DynamicWorld([(1, 1)], dynamic.DynamicParams(substep_s=0.002))
    robot = world.robot((1, 1))
    world.reset_lying((1, 1), Pose2D(300.0, -200.0, yaw), face_down)
    rotation = robot.torso_rotation()
    assert rotation[2, 0] == pytest.approx(-1.0 if face_down else 1.0)  # front down / up
    assert rotation[:2, 2] == pytest.approx([math.cos(yaw), math.sin(yaw)], abs=1e-9)  # head
    assert robot.fallen
    position = robot.skeleton.getPositions()[3:6]
    assert position[:2] == pytest.approx([0.3, -0.2])
    assert robot._lowest_point_z() == pytest.approx(robot.params.stand_clearance_m, abs=1e-9)
    height = robot.torso_height_m()
    for _ in range(30):
        world.step(0.01)
    assert abs(robot.torso_height_m() - height) < 0.03  # it settles, it does not drop
    assert robot.fallen and robot.torso_tilt_rad() > 1.2


def test_laying_down_needs_the_dynamic_fidelity():
    with pytest.raises(ValueError):
        PhysicsWorld([(1, 1)]).lay_robot_down(1, 1, Pose2D(0.0, 0.0, 0.0), True)


def test_the_bench_reads_tilt_sign_and_the_feet_frame():
    trial = bench._Trial()
    trial.stand_up_straight(0.3)
    x, y, heading = trial.robot_frame()
    pose = trial.robot.pose()
    assert math.hypot(x - pose.x_mm / 1000.0, y - pose.y_mm / 1000.0) < 0.01
    assert abs(math.remainder(heading - pose.theta_rad, 2.0 * math.pi)) < 0.02
    trial.physics.set_ball(pose.x_mm + 150.0, pose.y_mm + 50.0)
    assert trial.ball_robot() == pytest.approx((0.15, 0.05), abs=0.01)
    for face_down, sign in ((True, 1.0), (False, -1.0)):
        trial.physics.lay_robot_down(*bench.KEY, Pose2D(0.0, 0.0, 1.0), face_down)
        assert sign * trial.body_angles()[1] > 1.4  # tilt > 0: on its front


@pytest.mark.slow
@pytest.mark.parametrize("ball, direction_deg", [
    ((0.16, -0.05), -10.0), ((0.16, 0.055), 17.0),
    ((0.16, -0.058), -22.0),  # outward, the ball at the inside of the foot: struck further in
])
def test_a_front_kick_sends_the_ball_3_m_along_the_requested_direction(ball, direction_deg):
    result = bench.kick_trial(ball, math.radians(direction_deg))
    assert not result["fell"]
    assert result["distance_m"] > 3.0  # the torso upright in the strike: about 2.5 m
    assert result["angle_error_deg"] < 5.0


@pytest.mark.slow
def test_a_side_kick_sends_the_ball_across():
    result = bench.kick_trial((0.155, -0.055), math.radians(67.0))
    assert not result["fell"]
    assert result["distance_m"] > 0.4  # measured 0.63 m
    assert result["angle_error_deg"] < 8.0


@pytest.mark.slow
@pytest.mark.parametrize("face_down, action", [(True, STAND_UP_FRONT), (False, STAND_UP_BACK)])
def test_a_lying_nao_gets_the_stand_up_for_its_side(face_down, action):
    trial = bench._Trial()
    trial.stand_up_straight(0.3)
    trial.physics.lay_robot_down(*bench.KEY, Pose2D(0.0, 0.0, 0.5), face_down)
    played = set()
    for _ in range(200):
        frame = trial.tick(MotionCommand())
        if frame.motion == SPECIAL:
            played.add(frame.special)
    assert played == {action}


@pytest.mark.slow
def test_the_benchmark_reports_every_figure():
    figures = bench.measure_kick_and_standup(seed=3, kicks=1, standups=1)
    for key in ("kick_distance_m_mean", "kick_angle_error_deg_mean", "kick_falls",
                "side_kick_distance_m_mean", "side_kick_angle_error_deg_mean",
                "standup_success_front", "standup_success_back"):
        assert key in figures
    assert figures["kicks"] == figures["side_kicks"] == 1
    assert 0.0 <= figures["standup_success_front"] <= 1.0
    assert 0.0 <= figures["standup_success_back"] <= 1.0
    assert figures["kick_distance_m_mean"] > 3.0


@pytest.mark.slow
def test_the_kick_benchmark_alone_gives_the_same_kicks():
    figures = bench.measure_kick(seed=3, kicks=1)
    assert not any(key.startswith("standup") for key in figures)
    assert figures["kicks"] == figures["side_kicks"] == 1
    assert figures["kick_falls"] == figures["side_kick_falls"] == 0
    assert figures["kick_distance_m_mean"] > 3.0  # measured 3.56 m
    assert figures["side_kick_distance_m_mean"] > 0.4


@pytest.mark.parametrize("face_down", [True, False])
def test_a_fallen_robot_put_back_on_its_feet_stays_up_without_a_stand_up(face_down):
    result = bench.referee_trial(face_down)
    assert result["fallen_before"]
    assert not result["played_stand_up"]
    assert result["stayed_up"]


@pytest.mark.slow
def test_the_stand_up_from_the_back_sits_the_robot_up():
    trace = bench.standup_trace(False, 0.3, 2.0)
    playing = np.array([name == STAND_UP_BACK for name in trace["special"]])
    assert playing.any()
    sitting = playing & (trace["tilt_rad"] < 0.35) & (trace["height_m"] < 0.2)
    assert sitting.sum() >= 20  # torso upright on the ground for 0.2 s


@pytest.mark.slow
@pytest.mark.parametrize("yaw, offset_mm", [
    (1.2, (30.0, -40.0)), (-2.6, (-20.0, 10.0)),
    (0.3, (0.0, 0.0))])
def test_the_stand_up_from_the_back_gets_the_robot_on_its_feet(yaw, offset_mm):
    assert bench.standup_trial(False, yaw, offset_mm)


@pytest.mark.slow
def test_the_stand_up_from_the_back_squats_on_flat_feet_before_it_rises():
    trace = bench.standup_trace(False, 0.3, 6.5)
    squatting = (trace["tilt_rad"] < 0.3) & (trace["height_m"] > 0.14) & (trace["height_m"] < 0.22)
    assert squatting.sum() >= 50  # 0.5 s in the straddled squat on its feet


@pytest.mark.slow
def test_the_stand_up_from_the_front_rolls_the_robot_onto_its_back():
    trace = bench.standup_trace(True, -2.0, 4.0)
    playing_front = np.array([name == STAND_UP_FRONT for name in trace["special"]])
    playing_back = np.array([name == STAND_UP_BACK for name in trace["special"]])
    assert playing_front[:round(2.0 / bench.TICK_S)].any()
    first_back = int(np.argmax(playing_back))
    assert playing_back.any() and not playing_front[first_back:].any()  # then the back one
    assert np.all(trace["tilt_rad"][first_back - 20:first_back] > 1.3)  # lying on its back


@pytest.mark.slow
@pytest.mark.parametrize("yaw, offset_mm", [(0.86, (-23.0, -45.9)), (-3.04, (31.3, 41.3))])
def test_the_stand_up_from_the_front_gets_the_robot_on_its_feet(yaw, offset_mm):
    assert bench.standup_trial(True, yaw, offset_mm)
