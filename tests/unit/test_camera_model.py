"""Camera model: intrinsics, Nao extrinsics, projection / back-projection, horizon."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_agent.hardware.camera.camera_model import (
    BOTTOM_CAMERA,
    NECK_OFFSET_Z_MM,
    TOP_CAMERA,
    CameraIntrinsics,
    CameraModel,
    torso_to_field_transform,
)

K320 = CameraIntrinsics.from_opening_angles(320, 240)


def _model(camera="top", **pose) -> CameraModel:
    return CameraModel.for_nao(camera, K320, **pose)


def _random_poses(count: int, seed: int = 1):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield dict(torso_x_mm=rng.uniform(-4000, 4000), torso_y_mm=rng.uniform(-3000, 3000),
                   torso_theta_rad=rng.uniform(-math.pi, math.pi),
                   torso_height_mm=rng.uniform(260, 340), head_yaw_rad=rng.uniform(-2.0, 2.0),
                   head_pitch_rad=rng.uniform(-0.6, 0.5), body_roll_rad=rng.uniform(-0.1, 0.1),
                   body_pitch_rad=rng.uniform(-0.1, 0.1))


# --------------------------------------------------------------------------- intrinsics
def test_intrinsics_from_opening_angles():
    k = K320
    assert k.focal_x_px == pytest.approx(160.0 / math.tan(math.radians(54.7 / 2)))
    assert k.focal_y_px == pytest.approx(120.0 / math.tan(math.radians(42.5 / 2)))
    assert (k.principal_x_px, k.principal_y_px) == (159.5, 119.5)
    assert k.horizontal_opening_rad == pytest.approx(math.radians(54.7))
    assert k.vertical_opening_rad == pytest.approx(math.radians(42.5))
    assert k.focal_x_px == pytest.approx(k.focal_y_px, rel=0.005)  # square pixels at 4:3


def test_image_edges_are_at_half_the_opening_angle():
    model = _model(head_pitch_rad=-TOP_CAMERA.tilt_rad)  # optical axis level, along field x
    left, right = model.pixel_to_field_rays(np.array([[-0.5, 119.5], [319.5, 119.5]]))
    assert math.atan2(left[1], left[0]) == pytest.approx(math.radians(54.7 / 2))
    assert math.atan2(right[1], right[0]) == pytest.approx(-math.radians(54.7 / 2))
    top, bottom = model.pixel_to_field_rays(np.array([[159.5, -0.5], [159.5, 239.5]]))
    assert math.atan2(top[2], top[0]) == pytest.approx(math.radians(42.5 / 2))
    assert math.atan2(bottom[2], bottom[0]) == pytest.approx(-math.radians(42.5 / 2))


def test_scaled_intrinsics_keep_the_geometry():
    double = K320.scaled(2)
    assert double == CameraIntrinsics.from_opening_angles(640, 480)
    with pytest.raises(ValueError):
        CameraIntrinsics.from_opening_angles(320, 240, horizontal_opening_rad=0.0)


# --------------------------------------------------------------------------- extrinsics
@pytest.mark.parametrize("camera,mount", [("top", TOP_CAMERA), ("bottom", BOTTOM_CAMERA)])
def test_camera_pose_of_a_standing_robot(camera, mount):
    model = _model(camera, torso_height_mm=320.0)
    assert model.position_field_mm == pytest.approx(
        [mount.offset_x_mm, 0.0, 320.0 + NECK_OFFSET_Z_MM + mount.offset_z_mm])
    axis = model.rotation_camera_to_field[:, 0]
    assert axis == pytest.approx([math.cos(mount.tilt_rad), 0.0, -math.sin(mount.tilt_rad)])
    # The principal point sees the ground at height / tan(tilt) ahead of the camera.
    point, valid = model.back_project_pixel_to_ground(np.array([159.5, 119.5]))
    assert valid
    expected = mount.offset_x_mm + model.position_field_mm[2] / math.tan(mount.tilt_rad)
    assert point == pytest.approx([expected, 0.0, 0.0])


def test_head_yaw_turns_the_camera_about_the_neck():
    model = _model(torso_x_mm=1000.0, torso_y_mm=-500.0, torso_theta_rad=math.pi / 2,
                   head_yaw_rad=-math.pi / 2)  # body faces +y, head turned right: looks at +x
    assert model.position_field_mm[:2] == pytest.approx([1000.0 + TOP_CAMERA.offset_x_mm, -500.0])
    assert model.rotation_camera_to_field[:, 0] == pytest.approx(
        [math.cos(TOP_CAMERA.tilt_rad), 0.0, -math.sin(TOP_CAMERA.tilt_rad)], abs=1e-12)


def test_positive_head_pitch_looks_down():
    level = _model(head_pitch_rad=0.0).rotation_camera_to_field[2, 0]
    down = _model(head_pitch_rad=0.3).rotation_camera_to_field[2, 0]
    assert down == pytest.approx(-math.sin(0.3 + TOP_CAMERA.tilt_rad))
    assert down < level


def test_body_pitch_rotates_the_head_about_the_torso():
    pitch = 0.2
    model = _model(body_pitch_rad=pitch, torso_height_mm=300.0)
    # camera offset from the torso origin in the torso frame, rotated by the pitch
    offset = np.array([TOP_CAMERA.offset_x_mm, 0.0, NECK_OFFSET_Z_MM + TOP_CAMERA.offset_z_mm])
    c, s = math.cos(pitch), math.sin(pitch)
    expected = np.array([c * offset[0] + s * offset[2], 0.0, -s * offset[0] + c * offset[2] + 300])
    assert model.position_field_mm == pytest.approx(expected)
    assert model.rotation_camera_to_field[2, 0] == pytest.approx(
        -math.sin(pitch + TOP_CAMERA.tilt_rad))


def test_from_torso_matches_for_nao():
    for pose in _random_poses(5):
        direct = _model("bottom", **pose)
        torso = torso_to_field_transform(pose["torso_x_mm"], pose["torso_y_mm"],
                                         pose["torso_theta_rad"], pose["torso_height_mm"],
                                         pose["body_roll_rad"], pose["body_pitch_rad"])
        other = CameraModel.from_torso("bottom", K320, torso, pose["head_yaw_rad"],
                                       pose["head_pitch_rad"])
        assert other.camera_to_field == pytest.approx(direct.camera_to_field)


# --------------------------------------------------------------------------- projection
def test_projection_of_a_point_on_the_optical_axis_and_off_it():
    model = _model(head_pitch_rad=-TOP_CAMERA.tilt_rad, torso_height_mm=300.0)
    camera = model.position_field_mm
    pixel, in_front = model.project_field_to_pixel(camera + [2000.0, 0.0, 0.0])
    assert in_front and pixel == pytest.approx([159.5, 119.5])
    pixel, _ = model.project_field_to_pixel(camera + [2000.0, 100.0, -50.0])  # left and down
    assert pixel == pytest.approx([159.5 - K320.focal_x_px * 0.05, 119.5 + K320.focal_y_px * 0.025])
    pixel, in_front = model.project_field_to_pixel(camera - [100.0, 0.0, 0.0])  # behind
    assert not in_front and np.all(np.isnan(pixel))


def test_projection_matrix_and_homography_agree_with_projection():
    rng = np.random.default_rng(3)
    for pose in _random_poses(5):
        model = _model("top", **pose)
        points = np.column_stack([rng.uniform(-5000, 5000, 50), rng.uniform(-3500, 3500, 50),
                                  rng.uniform(0, 800, 50)])
        pixels, in_front = model.project_field_to_pixel(points)
        homogeneous = np.column_stack([points, np.ones(50)]) @ model.projection_matrix().T
        assert np.all((homogeneous[:, 2] > 0) == in_front)
        assert (homogeneous[in_front, :2] / homogeneous[in_front, 2:]) == pytest.approx(
            pixels[in_front])
        homography = model.ground_to_image_homography()
        ground = np.column_stack([points[:, :2], np.ones(50)]) @ homography.T
        flat, front = model.project_field_to_pixel(np.column_stack([points[:, :2], np.zeros(50)]))
        assert ground[front, :2] / ground[front, 2:] == pytest.approx(flat[front])


@pytest.mark.parametrize("camera", ["top", "bottom"])
def test_pixel_ground_pixel_round_trip(camera):
    rng = np.random.default_rng(4)
    for pose in _random_poses(20, seed=5):
        model = _model(camera, **pose)
        pixels = np.column_stack([rng.uniform(-0.5, 319.5, 200), rng.uniform(-0.5, 239.5, 200)])
        ground, valid = model.back_project_pixel_to_ground(pixels)
        assert np.all(np.isnan(ground[~valid]))
        assert ground[valid, 2] == pytest.approx(0.0, abs=1e-6)
        again, in_front = model.project_field_to_pixel(ground[valid])
        assert np.all(in_front)
        assert again == pytest.approx(pixels[valid], abs=1e-6)


def test_ground_pixel_ground_round_trip_and_raised_plane():
    rng = np.random.default_rng(6)
    model = _model("bottom", torso_x_mm=-1000.0, head_pitch_rad=0.2)
    points = np.column_stack([rng.uniform(-900, 0, 100), rng.uniform(-400, 400, 100),
                              np.full(100, 50.0)])  # ball-centre height
    pixels, in_front = model.project_field_to_pixel(points)
    assert np.all(in_front)
    back, valid = model.back_project_pixel_to_ground(pixels, ground_height_mm=50.0)
    assert np.all(valid) and back == pytest.approx(points, abs=1e-6)


# --------------------------------------------------------------------------- horizon
def test_horizon_of_a_level_robot():
    model = _model()
    horizon = model.horizon_line()
    expected_v = 119.5 - K320.focal_y_px * math.tan(TOP_CAMERA.tilt_rad)  # above the centre
    assert horizon.v_at_u([0.0, 319.0]) == pytest.approx([expected_v, expected_v])
    assert horizon.angle_rad() == pytest.approx(0.0, abs=1e-12)
    assert horizon.signed_distance_px(np.array([159.5, 239.0])) > 0  # ground below
    assert horizon.signed_distance_px(np.array([159.5, 0.0])) < 0
    bottom = _model("bottom").horizon_line()
    assert bottom.v_at_u(159.5) < -0.5  # the bottom camera of a level robot sees no horizon


def test_body_roll_tilts_the_horizon_by_the_roll():
    roll = 0.1
    model = _model(body_roll_rad=roll, head_pitch_rad=-TOP_CAMERA.tilt_rad)
    horizon = model.horizon_line()
    # exactly the roll in metric image coordinates; fx and fy differ by 0.3 %
    slope = K320.focal_y_px / K320.focal_x_px * math.tan(roll)
    assert abs(horizon.angle_rad()) == pytest.approx(math.atan(slope))
    assert horizon.v_at_u(159.5) == pytest.approx(119.5)


def test_far_ground_points_project_onto_the_horizon():
    for pose in _random_poses(20, seed=7):
        model = _model("top", **pose)
        horizon = model.horizon_line()
        camera = model.position_field_mm
        axis = model.rotation_camera_to_field[:, 0]
        heading = math.atan2(axis[1], axis[0])
        for offset in (-0.3, 0.0, 0.3):
            far = camera[:2] + 1e9 * np.array([math.cos(heading + offset),
                                               math.sin(heading + offset)])
            pixel, in_front = model.project_field_to_pixel(np.array([far[0], far[1], 0.0]))
            assert in_front
            assert horizon.signed_distance_px(pixel) == pytest.approx(0.0, abs=1e-3)
        # just below the horizon the rays hit the ground, just above they do not
        u = 159.5
        if abs(horizon.b) > 0.5:
            v = float(horizon.v_at_u(u))
            sign = math.copysign(1.0, horizon.b)
            _, below = model.back_project_pixel_to_ground(np.array([u, v + sign * 0.5]))
            _, above = model.back_project_pixel_to_ground(np.array([u, v - sign * 0.5]))
            assert below and not above


def test_vertical_optical_axis_has_no_horizon():
    model = CameraModel(K320, torso_to_field_transform(0, 0, 0, 500.0, body_pitch_rad=math.pi / 2))
    assert model.horizon_line() is None


# --------------------------------------------------------------------------- top vs bottom
def test_bottom_camera_sits_below_and_looks_steeper_than_the_top_camera():
    for pose in _random_poses(10, seed=8):
        top, bottom = _model("top", **pose), _model("bottom", **pose)
        offset = top.camera_to_field[:3, :3].T @ (bottom.position_field_mm - top.position_field_mm)
        # in the top camera's frame: 8 mm behind and 45.9 mm below, rotated by the tilts
        t = TOP_CAMERA.tilt_rad
        head_offset = np.array([BOTTOM_CAMERA.offset_x_mm - TOP_CAMERA.offset_x_mm, 0.0,
                                BOTTOM_CAMERA.offset_z_mm - TOP_CAMERA.offset_z_mm])
        rot = np.array([[math.cos(t), 0, -math.sin(t)], [0, 1, 0], [math.sin(t), 0, math.cos(t)]])
        assert offset == pytest.approx(rot @ head_offset, abs=1e-9)
        relative = top.rotation_camera_to_field.T @ bottom.rotation_camera_to_field
        angle = math.acos(np.clip(relative[0, 0], -1.0, 1.0))
        assert angle == pytest.approx(BOTTOM_CAMERA.tilt_rad - TOP_CAMERA.tilt_rad)


def test_top_and_bottom_images_overlap_by_about_four_degrees():
    top, bottom = _model("top"), _model("bottom")
    top_edge = top.pixel_to_field_rays(np.array([159.5, 239.5]))
    bottom_edge = bottom.pixel_to_field_rays(np.array([159.5, -0.5]))
    below_top = -math.degrees(math.asin(top_edge[2]))
    below_bottom = -math.degrees(math.asin(bottom_edge[2]))
    assert below_top == pytest.approx(1.2 + 42.5 / 2)
    assert below_bottom == pytest.approx(39.7 - 42.5 / 2)
    assert below_top - below_bottom == pytest.approx(4.0, abs=0.01)
    # the bottom camera's image centre sees the ground much nearer
    near, _ = bottom.back_project_pixel_to_ground(np.array([159.5, 119.5]))
    far, _ = top.back_project_pixel_to_ground(np.array([159.5, 239.5]))
    assert near[0] < far[0]
