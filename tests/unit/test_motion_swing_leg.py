"""Swinging leg: a clamped cubic B-spline over 9 control points, height polygon scaled by
the step height, the foot over its x/y target before single support ends."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_agent.motion_engine import parameters as mp
from robot_agent.motion_engine import swing_leg

PARAMS = mp.load_walking()
TICKS = PARAMS.single_support_ticks(0.01)


def test_basis_is_a_partition_of_unity_clamped_at_the_ends():
    for u in np.linspace(0.0, 1.0, 37):
        b = swing_leg.basis(float(u))
        assert b.shape == (9,) and np.all(b >= -1e-12)
        assert b.sum() == pytest.approx(1.0)
    assert swing_leg.basis(0.0) == pytest.approx(np.eye(9)[0])
    assert swing_leg.basis(1.0) == pytest.approx(np.eye(9)[8])


def test_the_foot_leaves_and_lands_on_the_floor_and_lifts_to_the_step_height():
    swing = swing_leg.SwingTrajectory(PARAMS, TICKS)
    start, end = (0.0, 0.05, 0.0), (0.12, 0.06, 0.3)
    first, last = swing.at(0, start, end), swing.at(TICKS, start, end)
    assert first[:4] == pytest.approx((*start[:2], 0.0, start[2]))
    assert last[:4] == pytest.approx((*end[:2], 0.0, end[2]))
    heights = [swing.at(i, start, end)[2] for i in range(TICKS + 1)]
    assert max(heights) == pytest.approx(PARAMS.step_height, rel=0.03)
    assert min(heights) >= 0.0


def test_lifted_and_lowered_at_the_same_speed():
    swing = swing_leg.SwingTrajectory(PARAMS, TICKS)
    heights = np.array(swing.height)
    assert heights == pytest.approx(heights[::-1], abs=1e-12)


def test_height_polygon_scales_with_the_step_height():
    low = swing_leg.SwingTrajectory(mp.replace(PARAMS, step_height=0.01), TICKS)
    high = swing_leg.SwingTrajectory(mp.replace(PARAMS, step_height=0.03), TICKS)
    assert np.array(high.height) == pytest.approx(3.0 * np.array(low.height))


def test_the_foot_is_over_its_target_before_single_support_ends():
    swing = swing_leg.SwingTrajectory(PARAMS, TICKS)
    start, end = (0.0, 0.05, 0.0), (0.14, 0.09, -0.4)
    reached = next(i for i in range(TICKS + 1)
                   if swing.at(i, start, end)[:2] == pytest.approx(end[:2], abs=1e-12))
    assert reached <= math.ceil(TICKS * 5 / 6)
    assert swing.at(reached, start, end)[2] > 0.0  # still in the air: it comes down vertically
    progress = np.array(swing.progress)
    assert np.all(np.diff(progress) >= -1e-12)  # never back


def test_toes_raised_most_in_the_middle_of_the_swing():
    swing = swing_leg.SwingTrajectory(PARAMS, TICKS)
    pitches = [swing.at(i, (0, 0, 0), (0.1, 0, 0))[4] for i in range(TICKS + 1)]
    assert pitches[0] == pytest.approx(0.0) and pitches[-1] == pytest.approx(0.0, abs=1e-12)
    assert max(pitches) == pytest.approx(PARAMS.foot_pitch, rel=0.02)
    assert int(np.argmax(pitches)) == pytest.approx(TICKS / 2, abs=1)


def test_yaw_turns_the_short_way_through_plus_minus_pi():
    swing = swing_leg.SwingTrajectory(PARAMS, TICKS)
    start, end = (0.0, 0.0, 3.1), (0.0, 0.0, -3.1)
    yaws = [swing.at(i, start, end)[3] for i in range(TICKS + 1)]
    assert yaws[-1] == pytest.approx(3.1 + (2 * math.pi - 6.2))
    assert np.all(np.abs(np.diff(yaws)) < 0.05)
