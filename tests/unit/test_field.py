"""Field geometry against the SPL rules (field_2020)."""

import math

import pytest

from match_runtime.field import FIELD, attack_direction, kickoff_pose, sideline_pose


def test_posts_stand_on_the_goal_line_with_a_1500_mm_inner_width():
    for side in (-1, 1):
        (lx, ly), (rx, ry) = FIELD.goal_post_centres(side)
        assert lx == rx == side * 4500
        inner = abs(ly - ry) - FIELD.goal_post_diameter_mm
        assert inner == pytest.approx(1500)


def test_lines_and_crossings():
    segments = FIELD.line_segments()
    assert len(segments) == 5 + 2 * 2 * 3  # outer lines, halfway, two areas per goal
    kinds = [kind for _x, _y, kind in FIELD.line_crossings()]
    assert kinds.count("X") == 2  # halfway line through the centre circle
    assert kinds.count("T") == 2 + 8  # halfway line on the touchlines, area lines on the goal lines
    assert kinds.count("L") == 4 + 8  # field corners, area corners
    for x, y, _kind in FIELD.line_crossings():
        assert FIELD.is_inside_field(x, y)


def test_penalty_marks_and_areas():
    assert FIELD.penalty_mark(1) == (4500 - 1300, 0.0)
    assert FIELD.penalty_mark(-1) == (-3200, 0.0)
    assert FIELD.is_inside_field(4525, 3025) and not FIELD.is_inside_field(4526, 0)


def test_start_and_kickoff_poses_are_in_the_own_half_and_legal():
    for team in (1, 2):
        own = -attack_direction(team)
        for player in range(1, 8):
            start = sideline_pose(team, player)
            assert start.x_mm * own > 0 and start.y_mm == -3000
            pose = kickoff_pose(team, player, kicking_team=1)
            assert pose.x_mm * own >= 0 and FIELD.is_inside_field(pose.x_mm, pose.y_mm)
            if team == 2:  # the defending team stays outside the centre circle
                assert math.hypot(pose.x_mm, pose.y_mm) >= FIELD.centre_circle_diameter_mm / 2


def test_penalty_area_side():
    assert FIELD.penalty_area_side(4000, 1900) == 1
    assert FIELD.penalty_area_side(-2850, -1999) == -1
    assert FIELD.penalty_area_side(2800, 0) == 0  # in front of the area
    assert FIELD.penalty_area_side(4000, 2100) == 0  # beside it
    assert FIELD.penalty_area_side(4600, 0) == 0  # behind the goal line
