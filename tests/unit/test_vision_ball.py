"""Ball detector: rendered balls found where they are, nothing else taken for a ball."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_agent.hardware.camera.renderer import CameraImageParameters, CameraRenderer
from robot_agent.hardware.camera.scene import CameraScene, RobotInScene
from robot_agent.vision.ball_detector import BallDetector, BallDetectorParameters, _kasa_fit
from robot_agent.vision.color_classifier import make_classifier
from robot_agent.vision.object_evaluation import classified_frame


@pytest.fixture(scope="module")
def renderer() -> CameraRenderer:
    return CameraRenderer()


def _balls(renderer, scene, camera="top", classifier="table", seed=0):
    frame = classified_frame(renderer, scene, camera, make_classifier(classifier),
                             np.random.default_rng(seed))
    return BallDetector().detect(frame.image_bgr, frame.camera, frame.grid, frame.classes).balls


@pytest.mark.parametrize("distance_mm, camera, pitch_rad", [
    (400.0, "bottom", 0.3), (1000.0, "bottom", 0.0), (2000.0, "top", 0.25), (3500.0, "top", 0.1)])
def test_ball_found_at_its_place(renderer, distance_mm, camera, pitch_rad):
    scene = CameraScene(0.0, 0.0, 0.0, head_pitch_rad=pitch_rad,
                        ball_field_mm=(distance_mm, 150.0, 50.0))
    balls = _balls(renderer, scene, camera)
    assert len(balls) == 1
    x, y = balls[0].position_robot_mm
    assert math.hypot(x - distance_mm, y - 150.0) < 0.02 * distance_mm + 10.0
    xx, xy, yy = balls[0].covariance_robot_mm2
    assert xx > 0.0 and yy > 0.0 and xx * yy - xy * xy > 0.0


def test_ball_frame_is_the_robot_frame(renderer):
    """The robot stands anywhere, turned: the percept is relative to it."""
    scene = CameraScene(-1200.0, 800.0, math.pi / 2, head_yaw_rad=0.3, head_pitch_rad=0.25,
                        ball_field_mm=(-1200.0 - 400.0, 800.0 + 1800.0, 50.0))
    balls = _balls(renderer, scene)
    assert len(balls) == 1
    x, y = balls[0].position_robot_mm
    assert math.hypot(x - 1800.0, y - 400.0) < 50.0  # field (-400, 1800) turned by -90 deg


def test_robots_lines_and_penalty_mark_are_not_balls(renderer):
    """White feet, legs, lines and the mark in view, no ball: nothing is reported."""
    robots = (RobotInScene(1500.0, 300.0, 0.5), RobotInScene(2600.0, -700.0, 2.0),
              RobotInScene(3600.0, 500.0, -1.0))
    for pitch, camera in ((0.2, "top"), (0.0, "top"), (0.1, "bottom")):
        scene = CameraScene(1800.0, 0.0, 0.0, head_pitch_rad=pitch, robots=robots)
        assert _balls(renderer, scene, camera) == ()


def test_darker_light_with_the_tableless_classifier():
    dark = CameraRenderer(CameraImageParameters(brightness_factor=0.7))
    scene = CameraScene(0.0, 0.0, 0.0, head_pitch_rad=0.25, ball_field_mm=(2000.0, -300.0, 50.0))
    balls = _balls(dark, scene, classifier="tableless")
    assert len(balls) == 1
    assert math.hypot(balls[0].position_robot_mm[0] - 2000.0,
                      balls[0].position_robot_mm[1] + 300.0) < 60.0


def test_noise_and_motion_blur():
    noisy = CameraRenderer(CameraImageParameters(noise_sigma_levels=6.0, motion_blur_px=3.0))
    scene = CameraScene(0.0, 0.0, 0.0, head_pitch_rad=0.2, ball_field_mm=(2500.0, 200.0, 50.0))
    balls = _balls(noisy, scene, seed=3)
    assert len(balls) == 1
    assert math.hypot(balls[0].position_robot_mm[0] - 2500.0,
                      balls[0].position_robot_mm[1] - 200.0) < 100.0


def test_ball_cut_by_the_image_border(renderer):
    """Rays leaving the image do not count against the circle."""
    scene = CameraScene(0.0, 0.0, 0.0, head_pitch_rad=0.25, ball_field_mm=(2000.0, 0.0, 50.0))
    frame = classified_frame(renderer, scene, "top", make_classifier("table"))
    pixel, _ = frame.camera.project_field_to_pixel(np.array([2000.0, 0.0, 50.0]))
    # Put the ball so that its centre lies 2 px inside the left image border.
    ground, _ = frame.camera.back_project_pixel_to_ground(np.array([2.0, pixel[1]]), 50.0)
    scene = CameraScene(0.0, 0.0, 0.0, head_pitch_rad=0.25,
                        ball_field_mm=(float(ground[0]), float(ground[1]), 50.0))
    balls = _balls(renderer, scene)
    assert len(balls) == 1
    assert math.hypot(balls[0].position_robot_mm[0] - ground[0],
                      balls[0].position_robot_mm[1] - ground[1]) < 80.0


def test_no_field_in_view_gives_nothing(renderer):
    scene = CameraScene(0.0, 0.0, 0.0, head_pitch_rad=-0.6, ball_field_mm=(2000.0, 0.0, 50.0))
    assert _balls(renderer, scene) == ()


def test_circle_fit_on_synthetic_edges():
    rng = np.random.default_rng(1)
    angles = np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False)
    points = np.column_stack([40.0 + 7.0 * np.cos(angles), 25.0 + 7.0 * np.sin(angles)])
    points += rng.normal(0.0, 0.1, points.shape)
    outlier = points.copy()
    outlier[3] += (30.0, 0.0)  # a ray that ran on along a line
    weights = np.ones((2, 16), bool)
    weights[1, 3] = False  # ... and left out
    centres, radii, rms = _kasa_fit(np.stack([points, outlier]), weights)
    for k in range(2):
        assert np.allclose(centres[k], (40.0, 25.0), atol=0.15)
        assert radii[k] == pytest.approx(7.0, abs=0.15)
        assert rms[k] < 0.3
    _, _, rms_with_outlier = _kasa_fit(outlier[None], np.ones((1, 16), bool))
    assert rms_with_outlier[0] > 1.0
    few = np.zeros((1, 16), bool)
    few[0, :2] = True
    assert np.isinf(_kasa_fit(points[None], few)[2][0])


def test_parameters_are_validated():
    with pytest.raises(ValueError):
        BallDetectorParameters(min_chord_ratio=2.0, max_chord_ratio=1.0)
    with pytest.raises(ValueError):
        BallDetectorParameters(radius_ratio_range=(1.2, 1.4))
    with pytest.raises(ValueError):
        BallDetectorParameters(min_edges=40)
