"""Ground truth of rendered frames: visibility, occlusion by robot boxes, kinds, frames."""

import math

import numpy as np
import pytest

from match_runtime.field import FIELD
from robot_agent.hardware.camera.renderer import CameraRenderer
from robot_agent.hardware.camera.scene import CameraScene, RobotInScene
from robot_agent.vision.ground_truth import (
    field_line_distance_mm,
    frame_truth,
    occluded,
    robot_to_field,
)


@pytest.fixture(scope="module")
def renderer():
    return CameraRenderer()


def _truth(renderer, scene, camera="top"):
    return frame_truth(scene, renderer.camera_model(scene, camera))


def test_ball_in_front_is_visible_in_robot_frame(renderer):
    scene = CameraScene(-2000.0, 1000.0, math.pi / 2, head_pitch_rad=0.3,
                        ball_field_mm=(-2000.0, 2500.0, 50.0))
    ball = _truth(renderer, scene).ball
    assert ball.visible
    assert ball.position_robot_mm == pytest.approx((1500.0, 0.0), abs=1e-6)
    assert ball.distance_mm == pytest.approx(1500.0)


def test_ball_behind_the_robot_or_out_of_the_image_is_not_visible(renderer):
    behind = CameraScene(0.0, 0.0, 0.0, ball_field_mm=(-1000.0, 0.0, 50.0))
    assert not _truth(renderer, behind).ball.visible
    aside = CameraScene(0.0, 0.0, 0.0, ball_field_mm=(1000.0, 1500.0, 50.0))  # 56 deg left
    assert not _truth(renderer, aside).ball.visible


def test_a_robot_between_camera_and_ball_hides_it(renderer):
    ball = (1500.0, 0.0, 50.0)
    free = CameraScene(0.0, 0.0, 0.0, head_pitch_rad=0.3, ball_field_mm=ball)
    blocked = CameraScene(0.0, 0.0, 0.0, head_pitch_rad=0.3, ball_field_mm=ball,
                          robots=(RobotInScene(800.0, 0.0, 1.0),))
    beside = CameraScene(0.0, 0.0, 0.0, head_pitch_rad=0.3, ball_field_mm=ball,
                         robots=(RobotInScene(800.0, 600.0, 1.0),))
    assert _truth(renderer, free).ball.visible
    assert not _truth(renderer, blocked).ball.visible
    assert _truth(renderer, beside).ball.visible


def test_occlusion_slab_test_on_single_boxes():
    standing = (RobotInScene(1000.0, 0.0, 0.0),)
    origin = np.array([0.0, 0.0, 300.0])
    targets = np.array([[2000.0, 0.0, 300.0],  # straight through the torso
                        [2000.0, 0.0, 100.0],  # between the legs
                        [2000.0, 0.0, 2000.0],  # over the head
                        [900.0, 0.0, 300.0],  # in front of the robot
                        [2000.0, 1000.0, 300.0]])  # passes beside it
    assert occluded(origin, targets, standing).tolist() == [True, False, False, False, False]
    # A fallen robot lies along its heading, about 160 mm high: a ray at 300 mm passes.
    fallen = (RobotInScene(1000.0, 0.0, math.pi / 2, fallen=True),)
    high = np.array([[2000.0, 0.0, 300.0], [2000.0, 0.0, 50.0]])
    assert occluded(np.array([0.0, 0.0, 300.0]), high[:1], fallen).tolist() == [False]
    assert occluded(np.array([0.0, 0.0, 50.0]), high[1:], fallen).tolist() == [True]


def test_crossings_carry_their_kind_and_visibility(renderer):
    # On the halfway line below the centre circle, looking along +y at the circle's X.
    scene = CameraScene(0.0, -1500.0, math.pi / 2, head_pitch_rad=0.35)
    truth = _truth(renderer, scene)
    visible = {(round(c.position_robot_mm[0]), round(c.position_robot_mm[1])): c.kind
               for c in truth.crossings if c.visible}
    assert visible == {(750, 0): "X", (2250, 0): "X", (4500, 0): "T"}  # along the line
    assert len(truth.crossings) == len(FIELD.line_crossings())


def test_centre_circle_fraction_and_halfway_direction(renderer):
    facing = CameraScene(-2300.0, 0.0, 0.0, head_pitch_rad=0.2)
    circle = _truth(renderer, facing).circle
    assert circle.visible and circle.visible_fraction > 0.9
    assert circle.position_robot_mm == pytest.approx((2300.0, 0.0))
    assert abs(abs(circle.halfway_line_robot_rad) - math.pi / 2) < 1e-9
    turned = CameraScene(-2300.0, 0.0, math.pi / 2)
    assert _truth(renderer, turned).circle.halfway_line_robot_rad == pytest.approx(0.0)
    away = CameraScene(-2300.0, 0.0, math.pi)
    assert _truth(renderer, away).circle.visible_fraction == 0.0


def test_goal_posts_sides_and_penalty_mark(renderer):
    scene = CameraScene(1500.0, 0.0, 0.0, head_pitch_rad=0.0)
    truth = _truth(renderer, scene)
    seen = [p for p in truth.posts if p.visible]
    assert sorted(p.side for p in seen) == ["left", "right"]
    left = next(p for p in seen if p.side == "left")
    assert left.position_robot_mm[0] == pytest.approx(3000.0)
    assert left.position_robot_mm[1] > 0.0
    marks = [m for m in truth.penalty_marks if m.visible]
    assert len(marks) == 1 and marks[0].position_robot_mm == pytest.approx((1700.0, 0.0))


def test_robots_hidden_behind_other_robots(renderer):
    near = RobotInScene(1000.0, 0.0, 0.0)
    far = RobotInScene(2000.0, 0.0, 0.0)
    side = RobotInScene(2000.0, 800.0, 0.0)
    scene = CameraScene(0.0, 0.0, 0.0, head_pitch_rad=0.25, robots=(near, far, side))
    assert [r.visible for r in _truth(renderer, scene).robots] == [True, False, True]


def test_ball_at_the_image_border_is_visible_but_not_whole(renderer):
    scene = CameraScene(0.0, 0.0, 0.0, head_pitch_rad=0.3, ball_field_mm=(1500.0, 0.0, 50.0))
    centred = _truth(renderer, scene).ball
    assert centred.whole_in_image and centred.radius_px == pytest.approx(
        renderer.intrinsics.focal_x_px * 50.0 / 1500.0, rel=0.1)
    # Turn the head right until the ball's centre is just inside the left image border.
    for yaw in np.linspace(0.0, 0.6, 121):
        turned = CameraScene(0.0, 0.0, 0.0, head_yaw_rad=-float(yaw), head_pitch_rad=0.3,
                             ball_field_mm=(1500.0, 0.0, 50.0))
        camera = renderer.camera_model(turned, "top")
        pixel, _ = camera.project_field_to_pixel(np.array([1500.0, 0.0, 50.0]))
        if pixel[0] < 5.0:
            break
    edge = frame_truth(turned, camera).ball
    assert edge.visible and not edge.whole_in_image


def test_distance_to_the_field_markings_and_back_to_the_field_frame():
    points = np.array([[0.0, 0.0],  # centre mark: on the halfway line
                       [300.0, 2000.0],  # 300 mm beside the halfway line
                       [1000.0, 0.0],  # 250 mm outside the circle, 1000 from the halfway line
                       [4500.0, -3100.0],  # beyond the corner
                       [-3000.0, -1000.0]])  # in the open (penalty area front at -2850)
    assert field_line_distance_mm(points) == pytest.approx([0.0, 300.0, 250.0, 100.0, 150.0])
    scene = CameraScene(1000.0, -500.0, math.pi / 2)
    assert robot_to_field(scene, np.array([[200.0, 100.0]]))[0] == pytest.approx([900.0, -300.0])
