"""Run-length segments per scan line and the field boundary."""

import numpy as np
import pytest

from robot_agent.vision.color_classifier import BLACK, FIELD, OTHER, WHITE
from robot_agent.vision.scan_grid import HORIZONTAL, RADIAL, ScanGrid
from robot_agent.vision.segments import field_boundary, segments_from


def _grid(lengths, kinds=None, v_top=0):
    """Vertical scan lines at u = 10 i, samples from v = 100 upwards."""
    lengths = np.asarray(lengths)
    line_start = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    line = np.repeat(np.arange(len(lengths)), lengths)
    index = np.arange(line_start[-1]) - line_start[line]
    kinds = np.asarray(kinds if kinds is not None else [RADIAL] * len(lengths), np.uint8)
    return ScanGrid((10 * line).astype(np.int32), (100 - index).astype(np.int32), line_start,
                    kinds, np.zeros(len(lengths)), np.zeros((line_start[-1], 2)), 320, 240)


def test_segments_split_at_class_changes_and_line_starts():
    grid = _grid([6, 4])
    classes = np.array([FIELD, FIELD, WHITE, WHITE, FIELD, OTHER,
                        OTHER, OTHER, BLACK, BLACK], np.uint8)
    segments = segments_from(grid, classes)
    assert segments.line.tolist() == [0, 0, 0, 0, 1, 1]
    assert segments.start.tolist() == [0, 2, 4, 5, 6, 8]
    assert segments.end.tolist() == [2, 4, 5, 6, 8, 10]
    assert segments.cls.tolist() == [FIELD, WHITE, FIELD, OTHER, OTHER, BLACK]
    assert segments.start_v_px.tolist() == [100, 98, 96, 95, 100, 98]
    assert segments.end_v_px.tolist() == [99, 97, 96, 95, 99, 97]
    assert segments.start_u_px.tolist() == [0, 0, 0, 0, 10, 10]
    with pytest.raises(ValueError):
        segments_from(grid, classes[:-1])


def test_field_boundary_is_the_end_of_the_last_long_field_run():
    grid = _grid([12, 12, 12, 5], kinds=[RADIAL, RADIAL, RADIAL, HORIZONTAL])
    f, w, o = FIELD, WHITE, OTHER
    classes = np.array([f, f, f, o, o, f, f, f, f, o, f, o,  # a robot, then field; noise ignored
                        f, f, w, f, f, f, o, o, o, o, o, o,
                        o, o, o, o, o, o, o, o, o, o, o, o,
                        f, f, f, f, f], np.uint8)
    boundary = field_boundary(grid, classes, min_field_run=3)
    assert boundary.last_field_sample.tolist() == [8, 17, -1, -1]
    assert boundary.points_px.tolist() == [[0.0, 92.0], [10.0, 95.0]]
    assert np.allclose(boundary.v_px_at([0.0, 5.0, 10.0]), [92.0, 93.5, 95.0])
    assert boundary.is_below(5.0, 94.0) and not boundary.is_below(5.0, 93.0)


def test_upper_hull_bridges_a_boundary_hidden_by_an_object():
    grid = _grid([10, 10, 10])
    f, o = FIELD, OTHER
    classes = np.array([f] * 8 + [o] * 2 + [f] * 3 + [o] * 7 + [f] * 8 + [o] * 2, np.uint8)
    boundary = field_boundary(grid, classes)
    assert boundary.points_px[:, 1].tolist() == [93.0, 98.0, 93.0]
    assert boundary.hull_px.tolist() == [[0.0, 93.0], [20.0, 93.0]]
    assert boundary.v_px_at(10.0) == pytest.approx(93.0)


def test_no_field_means_no_boundary():
    grid = _grid([5])
    boundary = field_boundary(grid, np.full(5, OTHER, np.uint8))
    assert boundary.last_field_sample.tolist() == [-1]
    assert np.all(boundary.is_below([0.0, 100.0], [0.0, 0.0]))


def test_upper_hull_lies_above_every_boundary_point():
    from robot_agent.vision.segments import _upper_hull

    rng = np.random.default_rng(0)
    for _ in range(100):
        points = np.column_stack([np.sort(rng.uniform(0, 320, 40)), rng.uniform(50, 200, 40)])
        hull = _upper_hull(points)
        assert np.all(np.diff(hull[:, 0]) >= 0.0)
        assert hull[0, 0] == points[0, 0] and hull[-1, 0] == points[-1, 0]
        assert np.all(points[:, 1] >= np.interp(points[:, 0], hull[:, 0], hull[:, 1]) - 1e-9)
