"""Scan grid: radial lines are rays on the ground, thinned near the robot, in order."""

import math

import numpy as np
import pytest

from robot_agent.hardware.camera import CameraIntrinsics, CameraModel
from robot_agent.vision.scan_grid import HORIZONTAL, RADIAL, ScanGridParameters, build_scan_grid, sample

INTRINSICS = CameraIntrinsics.from_opening_angles(320, 240)


def _camera(name="top", yaw=0.0, pitch=0.1):
    return CameraModel.for_nao(name, INTRINSICS, head_yaw_rad=yaw, head_pitch_rad=pitch)


@pytest.mark.parametrize("name,yaw,pitch", [("top", 0.0, 0.1), ("top", 1.2, 0.3),
                                            ("bottom", -0.5, 0.2), ("bottom", 0.0, 0.5)])
def test_radial_samples_lie_on_their_ray_from_near_to_far(name, yaw, pitch):
    camera = _camera(name, yaw, pitch)
    grid = build_scan_grid(camera)
    assert grid.u_px.min() >= 0 and grid.u_px.max() < 320
    assert grid.v_px.min() >= 0 and grid.v_px.max() < 240
    foot = camera.position_field_mm[:2]
    radial = grid.radial_lines()
    assert len(radial) > 10
    for line in radial:
        points = grid.ground_robot_mm[grid.line_start[line]:grid.line_start[line + 1]]
        offset = points - foot
        distance = np.hypot(offset[:, 0], offset[:, 1])
        far = distance > 300.0  # pixel rounding moves near points by more than 1 deg
        bearing = np.arctan2(offset[far, 1], offset[far, 0])
        error = np.angle(np.exp(1j * (bearing - grid.line_angle_rad[line])))
        assert np.all(np.abs(error) < math.radians(1.5))
        assert np.all(np.diff(distance) > -2.0)  # near to far (rounding may repeat a pixel)


def test_lines_are_ordered_left_to_right():
    grid = build_scan_grid(_camera("top", 0.4, 0.2))
    radial = grid.radial_lines()
    first_u = grid.u_px[grid.line_start[radial]]
    angles = grid.line_angle_rad[radial]
    assert np.all(np.diff(angles) < 0.0)  # counter-clockwise is to the left
    assert first_u[-1] > first_u[0]


def test_thinning_keeps_neighbours_within_the_ground_spacing():
    params = ScanGridParameters(max_ground_spacing_mm=80.0)
    camera = _camera("top", 0.0, 0.35)
    grid = build_scan_grid(camera, params)
    foot = camera.position_field_mm[:2]
    radial = grid.radial_lines()
    reach = np.array([np.hypot(*(grid.ground_robot_mm[grid.line_start[i]] - foot)) for i in radial])
    for distance in (700.0, 1000.0, 1500.0, 3000.0):  # the image starts at about 630 mm
        present = radial[reach <= distance]
        gaps = -np.diff(grid.line_angle_rad[present])[1:-1]  # the image sides clip the outer ones
        assert len(gaps) > 5
        assert np.all(gaps * distance <= 80.0 * 1.05 + 1e-9)
    full = build_scan_grid(camera, ScanGridParameters(max_thinning_level=0))
    assert grid.sample_count < 0.7 * full.sample_count  # thinning saves samples


def test_horizontal_lines_are_above_the_horizon():
    params = ScanGridParameters(horizontal_offsets_px=(-4.0, -10.0))
    camera = _camera("top", 0.0, -0.2)
    grid = build_scan_grid(camera, params)
    horizontal = np.flatnonzero(grid.line_kind == HORIZONTAL)
    assert len(horizontal) == 2
    horizon = camera.horizon_line()
    for line, offset in zip(horizontal, (-4.0, -10.0)):
        span = slice(grid.line_start[line], grid.line_start[line + 1])
        distance = horizon.signed_distance_px(np.column_stack([grid.u_px[span], grid.v_px[span]]))
        assert np.all(np.abs(distance - offset) < 1.0)
        assert np.all(np.isnan(grid.ground_robot_mm[span]))
        assert np.all(np.diff(grid.u_px[span]) >= 0)
    assert np.all(grid.line_kind[:horizontal[0]] == RADIAL)


def test_looking_at_the_ceiling_gives_no_radial_lines():
    grid = build_scan_grid(CameraModel.for_nao("top", INTRINSICS, head_pitch_rad=-0.7,
                                               body_pitch_rad=-0.6))
    assert len(grid.radial_lines()) == 0


def test_sample_reads_exactly_the_grid_pixels():
    grid = build_scan_grid(_camera())
    image = np.random.default_rng(0).integers(0, 256, (240, 320, 3), dtype=np.uint8)
    colours = sample(image, grid)
    assert colours.shape == (grid.sample_count, 3)
    assert np.array_equal(colours, image[grid.v_px, grid.u_px])
    with pytest.raises(ValueError):
        sample(image[:100], grid)


@pytest.mark.parametrize("field,value", [("angle_step_deg", 0.0), ("sample_step_px", 0),
                                         ("max_distance_mm", 10.0), ("max_thinning_level", 9)])
def test_parameters_are_validated(field, value):
    with pytest.raises(ValueError):
        ScanGridParameters(**{field: value})
