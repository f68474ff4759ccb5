"""Crossing classification: L, T, X, unknown; collinear pieces as one line."""

import numpy as np
import pytest

from robot_agent.vision.line_finder import (
    LineFinderParameters,
    LineFragment,
    classify_crossing,
    group_fragments,
)

PARAMS = LineFinderParameters()


def _fragment(start, end, start_open=False, end_open=False):
    return LineFragment(np.arange(3), np.asarray(start, float), np.asarray(end, float),
                        start_open, end_open)


@pytest.mark.parametrize("first,second,kind", [
    (((1000, 0), (1000, 1000)), ((1000, 0), (2000, 0)), "L"),
    (((1000, -800), (1000, 800)), ((1000, 0), (2000, 0)), "T"),
    (((1500, -800), (1500, 800)), ((1000, 0), (2500, 0)), "X"),
    (((1000, 0), (1000, 1000)), ((1050, 0), (2000, 0)), "L"),  # ends within the tolerance
    (((1000, -800), (1000, 800)), ((1100, 50), (2000, 50)), "T"),  # a gap before the bar
])
def test_kinds(first, second, kind):
    point, found = classify_crossing(_fragment(*first), _fragment(*second), PARAMS)
    assert found == kind
    assert np.all(np.abs(point - np.array([first[0][0], second[0][1]])) < 1e-6) or kind == "X"


def test_open_ends_make_the_kind_unknown():
    bar, stem = _fragment((1000, 0), (1000, 1000), start_open=True), _fragment((1000, 0), (2000, 0))
    assert classify_crossing(bar, stem, PARAMS)[1] == "unknown"  # L or T cut by the image
    far = classify_crossing(_fragment((5000, -800), (5000, 800)), _fragment((5000, 0), (6000, 0)),
                            PARAMS)
    assert far[1] == "unknown"


def test_shallow_angles_and_distant_lines_do_not_cross():
    assert classify_crossing(_fragment((1000, 0), (2000, 0)), _fragment((1000, 0), (2000, 400)),
                             PARAMS) is None  # 22 deg
    assert classify_crossing(_fragment((1000, -800), (1000, 800)),
                             _fragment((1800, 0), (2800, 0)), PARAMS) is None  # 800 mm away


def test_pieces_of_one_line_are_grouped_and_give_a_t():
    left = _fragment((1000, 200), (1000, 900), end_open=True)
    right = _fragment((1010, -900), (1010, -150), start_open=True)
    stem = _fragment((1005, 0), (2200, 0))
    groups = group_fragments([left, right, stem], PARAMS)
    assert len(groups) == 2
    bar = next(g for g in groups if len(g.points) == 6)
    assert bar.length_mm == pytest.approx(1800.0, abs=15.0)
    assert bar.start_open and bar.end_open  # the extreme members' ends
    assert classify_crossing(bar, stem, PARAMS)[1] == "T"
    assert classify_crossing(left, stem, PARAMS)[1] == "L"  # one piece alone would mislead
