"""Camera matrix from sensors: same pixels as the renderer's model, tilt and height."""

import math

import numpy as np
import pytest

from robot_agent.hardware.camera import CameraImageParameters, CameraRenderer, CameraScene
from robot_agent.motion_engine.kinematics import legs_inverse
from robot_agent.vision.camera_matrix import (
    camera_model_from_sensors,
    torso_height_from_legs,
)

RENDERER = CameraRenderer(CameraImageParameters())


def _to_robot(scene, points_field):
    c, s = math.cos(scene.theta_rad), math.sin(scene.theta_rad)
    dx, dy = points_field[:, 0] - scene.x_mm, points_field[:, 1] - scene.y_mm
    return np.column_stack([c * dx + s * dy, -s * dx + c * dy, points_field[:, 2]])


@pytest.mark.parametrize("camera", ["top", "bottom"])
@pytest.mark.parametrize("yaw,pitch,roll,body_pitch", [(0.0, 0.1, 0.0, 0.0), (0.8, 0.3, 0.05, -0.04),
                                                       (-1.1, -0.2, -0.03, 0.08)])
def test_sensor_model_projects_field_points_to_the_rendered_pixels(camera, yaw, pitch, roll,
                                                                   body_pitch):
    scene = CameraScene(1200.0, -800.0, 2.2, head_yaw_rad=yaw, head_pitch_rad=pitch,
                        torso_height_mm=310.0, body_roll_rad=roll, body_pitch_rad=body_pitch)
    world = RENDERER.camera_model(scene, camera)
    robot = camera_model_from_sensors(camera, RENDERER.intrinsics, yaw, pitch, 310.0, roll,
                                      body_pitch)
    rng = np.random.default_rng(1)
    heading = scene.theta_rad + yaw
    distance = rng.uniform(300.0, 5000.0, 200)
    bearing = heading + rng.uniform(-0.5, 0.5, 200)
    points = np.column_stack([scene.x_mm + distance * np.cos(bearing),
                              scene.y_mm + distance * np.sin(bearing), rng.uniform(0, 800, 200)])
    expected, in_front = world.project_field_to_pixel(points)
    got, _ = robot.project_field_to_pixel(_to_robot(scene, points))
    assert in_front.sum() > 20
    assert np.allclose(got[in_front], expected[in_front], atol=1e-6)
    # Back-projection of those pixels lands on the robot-frame ground points.
    ground = points[in_front].copy()
    ground[:, 2] = 0.0
    pixels, _ = world.project_field_to_pixel(ground)
    back, valid = robot.back_project_pixel_to_ground(pixels)
    assert np.allclose(back[valid], _to_robot(scene, ground)[valid], atol=1e-3)


def test_torso_height_from_leg_kinematics_matches_the_ik_target():
    height_m = 0.26
    feet = [(np.eye(3), np.array([0.01, side * 0.05, -height_m + 0.04519])) for side in (1, -1)]
    left, right = legs_inverse(feet[0], feet[1])[:2]
    assert torso_height_from_legs(left, right) == pytest.approx(height_m * 1000.0, abs=0.5)
    # Leaning forward lowers the torso's origin over the soles.
    assert torso_height_from_legs(left, right, 0.0, 0.2) < height_m * 1000.0 - 2.0


def test_ground_covariance_grows_with_distance_mostly_in_range():
    from robot_agent.vision.camera_matrix import ground_covariance_robot_mm2

    camera = camera_model_from_sensors("top", RENDERER.intrinsics, 0.0, 0.2, 320.0)
    covariance = ground_covariance_robot_mm2(camera, np.array([[1000.0, 0.0], [3000.0, 0.0]]))
    near, far = covariance
    assert far[0] > 5.0 * near[0]  # range (x) variance grows about with distance^4
    assert far[0] > 10.0 * far[2]  # straight ahead, range is worse than bearing
    assert np.all(covariance[:, [0, 2]] > 0.0)
