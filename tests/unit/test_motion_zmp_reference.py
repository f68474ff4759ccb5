"""Reference ZMP: foot-fixed Bezier polygons, C1 joins in double support, and a planned
reference that is smooth and inside the support polygon for real walks."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_agent.motion_engine import nao_model as nao
from robot_agent.motion_engine import parameters as mp
from robot_agent.motion_engine import zmp_reference as zref
from robot_agent.motion_engine.pattern_generator import (
    SINGLE,
    PatternGenerator,
    WalkRequest,
)

PARAMS = mp.load_walking()
RNG = np.random.default_rng(7)


def test_bezier_ends_on_its_end_points_and_samples_per_tick():
    points = ((0.0, 0.0), (0.1, 0.3), (0.4, 0.3), (0.5, 0.0))
    assert zref.bezier(points, 0.0) == pytest.approx(points[0])
    assert zref.bezier(points, 1.0) == pytest.approx(points[3])
    samples = zref.sample(points, 20)
    assert samples.shape == (20, 2)
    assert samples[-1] == pytest.approx(points[3])
    assert samples[9] == pytest.approx(zref.bezier(points, 0.5))


def test_single_support_points_are_constant_in_the_foot_frame():
    spread = (0.02, 0.005)
    for side in (nao.LEFT, nao.RIGHT):
        a = zref.single_support_points(PARAMS, side, (0.0, 0.0, 0.0), spread)
        pose = (1.3, -0.4, 2.2)
        b = zref.single_support_points(PARAMS, side, pose, spread)
        for pa, pb in zip(a, b):
            assert zref.to_foot(pose, pb) == pytest.approx(pa, abs=1e-12)
        ys = PARAMS.polygon_left if side == nao.LEFT else PARAMS.polygon_right
        zx, zy = PARAMS.zmp_left if side == nao.LEFT else PARAMS.zmp_right
        assert [p[1] for p in a] == pytest.approx(
            [zy + y + spread[1] * (i / 3 - 0.5) for i, y in enumerate(ys)])
        assert [p[0] for p in a] == pytest.approx([zx + spread[0] * (i / 3 - 0.5)
                                                   for i in range(4)])


def test_single_support_points_stay_inside_the_foot():
    for side in (nao.LEFT, nao.RIGHT):
        points = zref.single_support_points(PARAMS, side, (0.0, 0.0, 0.0), (1.0, -1.0))
        outline = zref.foot_outline((0.0, 0.0, 0.0), side)
        assert all(zref.inside(outline, p) for p in points)


def _derivatives(before, after, ds, ss_a, ss_b, hull=()):
    points, c1 = zref.double_support_points(before, after, ds, ss_a, ss_b, hull)
    dt = 0.01
    start = np.array(zref.bezier_derivative(points, 0.0)) / (ds * dt)
    end = np.array(zref.bezier_derivative(points, 1.0)) / (ds * dt)
    return points, c1, start, end


def test_double_support_joins_p4_and_p5_with_continuous_speed():
    for _ in range(200):
        a = tuple(tuple(RNG.uniform(-0.05, 0.05, 2)) for _ in range(4))
        b = tuple(tuple(RNG.uniform(-0.05, 0.05, 2)) for _ in range(4))
        ds, ss_a, ss_b = (int(v) for v in RNG.integers(3, 30, 3))
        points, c1, start, end = _derivatives(a, b, ds, ss_a, ss_b)
        assert c1
        assert points[0] == a[3] and points[3] == b[0]  # p4 ... p5
        ss_end = np.array(zref.bezier_derivative(a, 1.0)) / (ss_a * 0.01)
        ss_start = np.array(zref.bezier_derivative(b, 0.0)) / (ss_b * 0.01)
        assert start == pytest.approx(ss_end, abs=1e-9)
        assert end == pytest.approx(ss_start, abs=1e-9)


def test_starting_and_stopping_join_the_resting_point_at_zero_speed():
    polygon = ((0.0, 0.05), (0.01, 0.055), (0.02, 0.055), (0.03, 0.05))
    rest = (0.0, 0.0)
    _, c1, start, _ = _derivatives(rest, polygon, 40, 16, 16)
    assert c1 and start == pytest.approx([0.0, 0.0], abs=1e-12)
    _, c1, _, end = _derivatives(polygon, rest, 40, 16, 16)
    assert c1 and end == pytest.approx([0.0, 0.0], abs=1e-12)


def test_a_tangent_point_outside_the_support_hull_is_pulled_in():
    hull = zref.support_polygon((0.0, 0.05, 0.0), (0.0, -0.05, 0.0))
    out = ((0.0, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.09))  # p4 inside, heading out fast
    points, c1 = zref.double_support_points(out, (0.0, 0.0), 30, 5, 5, hull)
    assert not c1
    assert all(zref.inside(hull, p, 1e-6) for p in points)
    assert points[1][1] > 0.09  # pulled back only as far as needed


# --------------------------------------------------------------------------- planned walks
def _plan(request: WalkRequest, ticks: int, dt: float = 0.01):
    generator = PatternGenerator(PARAMS, preview=100, dt=dt)
    generator.set_request(request)
    samples = [generator.tick() for _ in range(ticks)]
    generator.set_request(WalkRequest("stand"))
    samples += [generator.tick() for _ in range(round(3.0 / dt))]
    return samples


WALKS = {
    "forward": WalkRequest("speed", (0.3, 0.0, 0.0)),
    "backward": WalkRequest("speed", (-0.15, 0.0, 0.0)),
    "sideways": WalkRequest("speed", (0.0, 0.15, 0.0)),
    "turning": WalkRequest("speed", (0.0, 0.0, 1.2)),
    "omni": WalkRequest("speed", (0.15, -0.1, -0.6)),
    "target": WalkRequest("target", target=(0.6, -0.3, 1.5)),
}


@pytest.mark.parametrize("name", sorted(WALKS))
def test_planned_reference_zmp_is_inside_the_support_polygon(name):
    samples = _plan(WALKS[name], 600)
    for s in samples:
        if s.phase == SINGLE:
            foot = s.left if s.support == nao.LEFT else s.right
            polygon = zref.foot_outline(foot, s.support)
        else:
            polygon = zref.support_polygon(s.left, s.right)
        assert zref.inside(polygon, s.zmp, 1e-9), (name, s)


def _border_metrics(samples):
    zmp = np.array([s.zmp for s in samples])
    speed = np.diff(zmp, axis=0)  # per tick
    change = np.linalg.norm(np.diff(speed, axis=0), axis=1)  # change of speed per tick
    borders = [i for i in range(1, len(samples) - 1) if samples[i].phase != samples[i + 1].phase]
    jump = max(change[b - 1] for b in borders)
    return jump / np.max(np.linalg.norm(speed, axis=1)), len(borders)


@pytest.mark.parametrize("name", sorted(WALKS))
def test_planned_reference_zmp_is_c1_at_every_phase_border(name):
    """Sampled ten times finer, the change of speed across a border, relative to the
    speed, shrinks with dt if the curve is C1; across a kink it would stay the same."""
    coarse = _plan(WALKS[name], 600)
    fine = _plan(WALKS[name], 6000, dt=0.001)
    assert all(s.c1 for s in coarse) and all(s.c1 for s in fine)
    ratio_coarse, borders = _border_metrics(coarse)
    ratio_fine, _ = _border_metrics(fine)
    assert borders >= 6
    assert ratio_fine < ratio_coarse / 5.0
    assert ratio_fine < 0.08


def test_in_x_the_zmp_proceeds_with_the_walking_speed():
    samples = _plan(WALKS["forward"], 800)
    zmp = np.array([s.zmp for s in samples[300:700]])
    speed = np.diff(zmp[:, 0]) / 0.01
    assert np.mean(speed) == pytest.approx(0.3, rel=0.02)
    assert np.min(speed) > 0.0  # never backwards while walking forward
    assert math.isclose(np.max(speed), np.min(speed), rel_tol=1.0)
