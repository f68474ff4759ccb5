"""Line finder: line points, chain linking order, line fit thresholds, rendered lines."""

import math

import numpy as np
import pytest

from robot_agent.hardware.camera import CameraImageParameters, CameraRenderer, CameraScene
from robot_agent.vision.camera_matrix import camera_model_from_sensors
from robot_agent.vision.color_classifier import FIELD, OTHER, WHITE, make_classifier
from robot_agent.vision.line_finder import (
    LineFinder,
    LineFinderParameters,
    LinePoints,
    fits_line,
    line_points,
    link_chains,
    make_fragments,
    merge_fragments,
    split_fragments,
)
from robot_agent.vision.scan_grid import RADIAL, ScanGrid, build_scan_grid, sample
from robot_agent.vision.segments import field_boundary, segments_from

PARAMS = LineFinderParameters()


def _grid(angles, lengths, ground):
    lengths = np.asarray(lengths)
    line_start = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    count = int(line_start[-1])
    line = np.repeat(np.arange(len(lengths)), lengths)
    index = np.arange(count) - line_start[line]
    return ScanGrid((10 * line).astype(np.int32), (200 - index).astype(np.int32), line_start,
                    np.full(len(lengths), RADIAL, np.uint8), np.asarray(angles, float),
                    np.asarray(ground, float).reshape(count, 2), 320, 240)


def test_line_points_need_field_on_both_sides_inside_the_boundary():
    f, w, o = FIELD, WHITE, OTHER
    runs = [[f, f, w, w, f, f, f, f],  # a line point
            [f, f, w, o, f, f, f, f],  # blurred edge: still one
            [f, f, w, o, o, o, f, f],  # white next to a robot: no
            [f, f, f, f, f, w, f, o]]  # beyond the last long field run: no
    ground = np.array([[1000.0 + 10.0 * i, 0.0] for _ in runs for i in range(8)])
    grid = _grid(np.zeros(4), [8] * 4, ground)
    classes = np.array(sum(runs, []), np.uint8)
    segments = segments_from(grid, classes)
    boundary = field_boundary(grid, classes, segments)
    points = line_points(grid, segments, boundary, PARAMS)
    assert points.line.tolist() == [0, 1]
    assert points.ground_robot_mm[0] == pytest.approx([1025.0, 0.0])
    assert points.ground_robot_mm[1] == pytest.approx([1020.0, 0.0])  # the white sample only
    assert points.pixel_px[0] == pytest.approx([0.0, 197.5])


def test_short_other_runs_between_field_are_faint_line_points():
    f, w, o = FIELD, WHITE, OTHER
    runs = [[f, f, o, f, f, f, f, f],  # a far thin line blurred out of white: a faint point
            [f, f, o, o, f, f, f, f],  # still thin enough
            [f, f, o, o, o, f, f, f],  # too wide for a faint line: no
            [f, f, o, w, f, f, f, f]]  # white with a blurred edge: a plain point
    ground = np.array([[1000.0 + 10.0 * i, 0.0] for _ in runs for i in range(8)])
    grid = _grid(np.zeros(4), [8] * 4, ground)
    classes = np.array(sum(runs, []), np.uint8)
    segments = segments_from(grid, classes)
    points = line_points(grid, segments, field_boundary(grid, classes, segments), PARAMS)
    assert points.line.tolist() == [0, 1, 3]
    assert points.faint.tolist() == [True, True, False]
    assert points.ground_robot_mm[1] == pytest.approx([1025.0, 0.0])
    none = line_points(grid, segments, field_boundary(grid, classes, segments),
                       LineFinderParameters(max_faint_samples=0))
    assert none.line.tolist() == [3]


def test_an_end_at_a_faint_point_is_open():
    camera = camera_model_from_sensors("top", RENDERER.intrinsics, 0.0, 0.3, 300.0)
    u = np.linspace(60.0, 260.0, 9)
    pixels = np.column_stack([u, np.full(9, 180.0)])
    ground, _ = camera.back_project_pixel_to_ground(pixels)
    faint = np.zeros(9, bool)
    faint[-1] = True
    points = LinePoints(np.arange(9), pixels, ground[:, :2], faint=faint)
    (fragment,) = make_fragments([np.arange(9)], points, camera, PARAMS)
    end_is_faint = np.hypot(*(fragment.end_robot_mm - ground[8, :2])) < \
        np.hypot(*(fragment.start_robot_mm - ground[8, :2]))
    assert (fragment.start_open, fragment.end_open) == (not end_is_faint, end_is_faint)
    (plain,) = make_fragments([np.arange(9)], LinePoints(np.arange(9), pixels, ground[:, :2]),
                              camera, PARAMS)
    assert not (plain.start_open or plain.end_open)


def test_chains_link_in_scan_line_order():
    angles = np.linspace(0.3, -0.3, 11)  # left to right
    ground, line = [], []
    for index, angle in enumerate(angles):  # near line x = 2000 then far line x = 3000
        for x in (2000.0, 3000.0):
            ground.append((x, x * math.tan(angle)))
            line.append(index)
    ground = np.array(ground)
    pixels = np.column_stack([-ground[:, 1] / 10.0, 5e5 / ground[:, 0]])
    points = LinePoints(np.array(line), pixels, ground)
    grid = _grid(angles, [1] * len(angles), np.zeros((len(angles), 2)))
    chains = link_chains(points, grid, PARAMS)
    assert [c.tolist() for c in chains] == [list(range(0, 22, 2)), list(range(1, 22, 2))]
    # A gap wider than max_link_mm ends a chain.
    short = link_chains(points, grid, LineFinderParameters(max_link_mm=100.0))
    assert all(len(c) < 11 for c in short)


def test_chain_does_not_take_a_sharp_turn():
    angles = np.linspace(0.3, -0.3, 8)
    ground = np.array([[1500.0, 600.0 - 150.0 * i] for i in range(4)]
                      + [[1500.0 + 150.0 * i, 150.0] for i in range(1, 5)])
    pixels = np.column_stack([-ground[:, 1] / 5.0, 4e5 / ground[:, 0]])
    points = LinePoints(np.arange(8), pixels, ground)
    chains = link_chains(points, _grid(angles, [1] * 8, np.zeros((8, 2))),
                         LineFinderParameters(max_turn_deg=30.0))
    assert all(len(c) <= 4 for c in chains)


def test_line_fit_thresholds_bound_mean_and_max_error():
    u = np.arange(20, dtype=float)
    straight = np.column_stack([u, 0.5 * u + 0.3 * np.sin(u)])
    assert fits_line(straight, PARAMS)
    outlier = straight.copy()
    outlier[10, 1] += 3.0  # one point 3 px off: the max bound
    assert not fits_line(outlier, PARAMS)
    zigzag = np.column_stack([u, np.where(np.arange(20) % 2, 1.0, -1.0) * 0.95])
    assert not fits_line(zigzag, PARAMS)  # within the max, but the mean is too large
    assert fits_line(zigzag, LineFinderParameters(line_mean_error_px=1.0))


def test_split_and_merge_fragments():
    u = np.arange(30, dtype=float)
    v = np.where(u < 15, 100.0 + u, 115.0 - 2.0 * (u - 15))  # a corner at u = 15
    ground = np.column_stack([3000.0 - 10 * v, 20.0 * u])
    points = LinePoints(np.arange(30), np.column_stack([u, v]), ground)
    lines, circles = split_fragments(np.arange(30), points, PARAMS, 750.0)
    assert not circles and len(lines) == 2
    assert sorted(min(len(p), 16) for p in lines) == [15, 16]
    halves = [np.arange(0, 7), np.arange(7, 15)]  # two pieces of one line join
    assert [sorted(p.tolist()) for p in merge_fragments(halves, points, PARAMS)] == \
        [list(range(15))]


RENDERER = CameraRenderer(CameraImageParameters())


def _find(scene, camera_name="top", classifier="table", image_params=None, debug=False,
          params=None):
    renderer = RENDERER if image_params is None else CameraRenderer(image_params)
    image = renderer.render(scene, camera_name, np.random.default_rng(0))
    camera = camera_model_from_sensors(camera_name, renderer.intrinsics, scene.head_yaw_rad,
                                       scene.head_pitch_rad, scene.torso_height_mm)
    grid = build_scan_grid(camera)
    classes = make_classifier(classifier).classify(sample(image, grid))
    segments = segments_from(grid, classes)
    return LineFinder(params).find(camera, grid, classes, segments,
                                   field_boundary(grid, classes, segments), debug)


def test_rendered_goal_area_gives_lines_and_its_corners():
    # At (2900, -300) looking at the +x goal area's corner (3900, -1100): an L there, and
    # a T where its side line meets the goal line (4500, -1100).
    x, y, theta = 2900.0, -300.0, -0.67
    result = _find(CameraScene(x, y, theta, head_pitch_rad=0.3))
    assert len(result.lines) >= 3
    c, s = math.cos(theta), math.sin(theta)
    for corner, kind in (((3900.0, -1100.0), "L"), ((4500.0, -1100.0), "T")):
        dx, dy = corner[0] - x, corner[1] - y
        corner_robot = np.array([c * dx + s * dy, -s * dx + c * dy])
        near = [k for k in result.crossings if np.hypot(*(k.position_robot_mm - corner_robot)) < 100]
        assert [k.kind for k in near] == [kind]
        assert near[0].covariance_robot_mm2[0] > 0.0


@pytest.mark.parametrize("x,y,theta,pitch", [(1800.0, 0.0, 0.0, 0.35), (2000.0, 500.0, -0.3, 0.3),
                                             (2400.0, -300.0, 0.2, 0.45)])
def test_rendered_penalty_mark_is_found_next_to_the_penalty_area_line(x, y, theta, pitch):
    result = _find(CameraScene(x, y, theta, head_pitch_rad=pitch))
    c, s = math.cos(theta), math.sin(theta)
    dx, dy = 3200.0 - x, -y
    truth = np.array([c * dx + s * dy, -s * dx + c * dy])
    assert result.penalty_mark_robot_mm is not None
    assert np.hypot(*(result.penalty_mark_robot_mm - truth)) < 60.0
    assert result.penalty_mark_percepts().mark is not None


def test_debug_layer_only_when_asked():
    scene = CameraScene(2900.0, -300.0, -0.67, head_pitch_rad=0.3)
    assert _find(scene).debug == {}
    debug = _find(scene, debug=True).debug
    assert len(debug["chains_px"]) >= 3 and debug["chains_px"][0].shape[1] == 2


def test_tableless_classifier_in_darker_noisy_light_keeps_the_corner():
    scene = CameraScene(2900.0, -300.0, -0.67, head_pitch_rad=0.3)
    result = _find(scene, classifier="tableless", image_params=CameraImageParameters(
        brightness_factor=0.7, noise_sigma_levels=6.0, motion_blur_px=3.0))
    assert "L" in [c.kind for c in result.crossings]
