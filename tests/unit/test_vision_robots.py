"""Robot detector: feet on the field, team from the jersey, fallen when lying."""

from __future__ import annotations

import math

import numpy as np
import pytest

from game_controller.wire import TeamColour
from robot_agent.hardware.camera.renderer import CameraImageParameters, CameraRenderer
from robot_agent.hardware.camera.scene import JERSEY_BGR, CameraScene, RobotInScene
from robot_agent.vision.color_classifier import make_classifier
from robot_agent.vision.object_evaluation import classified_frame
from robot_agent.vision.robot_detector import RobotDetector, RobotDetectorParameters


@pytest.fixture(scope="module")
def renderer() -> CameraRenderer:
    return CameraRenderer()


def _robots(renderer, scene, classifier="table", detector=None):
    frame = classified_frame(renderer, scene, "top", make_classifier(classifier))
    return (detector or RobotDetector()).detect(frame.image_bgr, frame.camera, frame.grid,
                                                frame.classes).robots


@pytest.mark.parametrize("colour, team", [(TeamColour.BLUE, 1), (TeamColour.YELLOW, 1),
                                          (TeamColour.RED, 2), (TeamColour.BLACK, 2)])
def test_standing_robot_and_its_team(renderer, colour, team):
    scene = CameraScene(0.0, 0.0, 0.0, head_pitch_rad=0.1,
                        robots=(RobotInScene(2000.0, 200.0, 1.0, JERSEY_BGR[colour]),))
    robots = _robots(renderer, scene)
    assert len(robots) == 1
    robot = robots[0]
    assert (robot.team, robot.fallen) == (team, False)
    assert math.hypot(robot.position_robot_mm[0] - 2000.0, robot.position_robot_mm[1] - 200.0) \
        < 0.1 * 2000.0
    xx, xy, yy = robot.covariance_robot_mm2
    assert xx > 0.0 and yy > 0.0 and xx * yy - xy * xy > 0.0


@pytest.mark.parametrize("colour, team", [(TeamColour.BLUE, 1), (TeamColour.RED, 2)])
def test_fallen_robot(renderer, colour, team):
    scene = CameraScene(0.0, 0.0, 0.0, head_pitch_rad=0.1,
                        robots=(RobotInScene(2000.0, 200.0, 1.0, JERSEY_BGR[colour], True),))
    robots = _robots(renderer, scene)
    assert [(r.team, r.fallen) for r in robots] == [(team, True)]


def test_two_robots_side_by_side_and_one_behind(renderer):
    robots = (RobotInScene(1800.0, 500.0, 0.0, JERSEY_BGR[TeamColour.BLUE]),
              RobotInScene(1800.0, -500.0, 0.0, JERSEY_BGR[TeamColour.RED]),
              RobotInScene(3500.0, 0.0, math.pi / 2, JERSEY_BGR[TeamColour.RED]))
    found = _robots(renderer, CameraScene(0.0, 0.0, 0.0, head_pitch_rad=0.1, robots=robots))
    assert len(found) == 3
    for truth in robots:
        nearest = min(found, key=lambda r: math.hypot(r.position_robot_mm[0] - truth.x_mm,
                                                      r.position_robot_mm[1] - truth.y_mm))
        assert math.hypot(nearest.position_robot_mm[0] - truth.x_mm,
                          nearest.position_robot_mm[1] - truth.y_mm) < 300.0
        assert nearest.team == (1 if truth.jersey_bgr == JERSEY_BGR[TeamColour.BLUE] else 2)


def test_darker_light_with_the_tableless_classifier():
    dark = CameraRenderer(CameraImageParameters(brightness_factor=0.7))
    scene = CameraScene(0.0, 0.0, 0.0, head_pitch_rad=0.1,
                        robots=(RobotInScene(2500.0, -300.0, 2.0, JERSEY_BGR[TeamColour.RED]),))
    assert [(r.team, r.fallen) for r in _robots(dark, scene, "tableless")] == [(2, False)]


def test_team_colours_are_parameters(renderer):
    """Other jerseys: a team in green and one in purple."""
    params = RobotDetectorParameters(team_jerseys_bgr=(
        (1, (JERSEY_BGR[TeamColour.GREEN],)), (2, (JERSEY_BGR[TeamColour.PURPLE],))))
    scene = CameraScene(0.0, 0.0, 0.0, head_pitch_rad=0.1,
                        robots=(RobotInScene(2000.0, 0.0, 0.0, JERSEY_BGR[TeamColour.PURPLE]),))
    assert [r.team for r in _robots(renderer, scene, detector=RobotDetector(params))] == [2]


def test_ball_lines_and_goal_are_not_robots(renderer):
    scene = CameraScene(2200.0, 0.0, 0.0, head_pitch_rad=0.1, ball_field_mm=(3000.0, 0.0, 50.0))
    assert _robots(renderer, scene) == ()


def test_parameters_are_validated():
    with pytest.raises(ValueError):
        RobotDetectorParameters(torso_heights_mm=(400.0, 300.0))
    with pytest.raises(ValueError):
        RobotDetectorParameters(team_jerseys_bgr=())
    with pytest.raises(ValueError):
        RobotDetectorParameters(column_offsets_mm=())
    np.testing.assert_equal(RobotDetector().params.column_offsets_mm[2], 0.0)
