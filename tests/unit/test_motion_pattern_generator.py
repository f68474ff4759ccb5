"""Pattern generator: speed limits and filters, footsteps that never collide, stopping
within one step, walk targets, the after-preview pose, and the frame reset."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot_agent.motion_engine import nao_model as nao
from robot_agent.motion_engine import parameters as mp
from robot_agent.motion_engine import poses
from robot_agent.motion_engine.pattern_generator import (
    DOUBLE,
    SINGLE,
    STAND,
    PatternGenerator,
    SpeedFilter,
    WalkRequest,
    clip_speed,
)

PARAMS = mp.load_walking()
PREVIEW = 100
DT = 0.01


@pytest.mark.parametrize("asked, expected", [
    ((1.0, 0.0, 0.0), (PARAMS.max_speed_x_forward, 0.0, 0.0)),
    ((-1.0, 0.0, 0.0), (-PARAMS.max_speed_x_back, 0.0, 0.0)),
    ((0.0, 1.0, 0.0), (0.0, PARAMS.max_speed_y_left, 0.0)),
    ((0.0, -1.0, 0.0), (0.0, -PARAMS.max_speed_y_right, 0.0)),
    ((0.0, 0.0, -9.0), (0.0, 0.0, -PARAMS.max_speed_r)),
    ((1.0, 0.05, 0.0), (PARAMS.max_speed_x_forward_omni, 0.05, 0.0)),  # omni forward limit
    ((1.0, 0.0, 0.3), (PARAMS.max_speed_x_forward_omni, 0.0, 0.3)),
    ((0.1, -0.05, 0.2), (0.1, -0.05, 0.2)),
])
def test_speed_limits_per_direction(asked, expected):
    assert clip_speed(PARAMS, asked) == pytest.approx(expected)


def test_acceleration_is_limited_then_applied_after_acc_delay():
    p = mp.replace(PARAMS, walk_request_filter_len=1, speed_apply_delay=0, max_acc_x=0.5,
                   acc_delay_x=30)
    f = SpeedFilter(p, DT)
    speeds = [f.update((0.3, 0.0, 0.0))[0] for _ in range(40)]
    assert np.diff(speeds[:29]) == pytest.approx(0.5 * DT)  # at most max_acc
    assert speeds[29] == pytest.approx(0.3)  # accDelayX frames elapsed: the request applies
    g = SpeedFilter(mp.replace(p, acc_delay_x=1000), DT)
    speeds = [g.update((0.3, 0.0, 0.0))[0] for _ in range(80)]
    assert speeds[59] == pytest.approx(0.3) and speeds[58] < 0.3  # a ramp of 0.6 s


def test_request_filter_averages_the_last_requests():
    p = mp.replace(PARAMS, walk_request_filter_len=4, speed_apply_delay=0, max_acc_y=100.0)
    f = SpeedFilter(p, DT)
    out = [f.update(request)[1] for request in ((0, 0.1, 0), (0, 0.1, 0), (0, 0.0, 0),
                                                (0, 0.1, 0), (0, 0.1, 0))]
    assert out == pytest.approx([0.1, 0.1, 0.2 / 3, 0.075, 0.075])


def test_speed_apply_delay_ignores_changes_for_a_while():
    p = mp.replace(PARAMS, walk_request_filter_len=1, speed_apply_delay=5, max_acc_r=100.0)
    f = SpeedFilter(p, DT)
    f.update((0.0, 0.0, 0.5))
    held = [f.update((0.0, 0.0, -0.5))[2] for _ in range(6)]
    assert held[:5] == pytest.approx([0.5] * 5) and held[5] == pytest.approx(-0.5)


def _walk(request: WalkRequest, ticks: int, params=PARAMS):
    g = PatternGenerator(params, PREVIEW, DT)
    g.set_request(request)
    samples = []
    for _ in range(ticks):
        samples.append(g.tick())
        assert len(g.queued()) >= PREVIEW  # the preview is always planned
    return g, samples


def _steps(samples):
    """(support side, support pose, swing end) of every planned single support."""
    seen, out = set(), []
    for s in samples:
        if s.phase == SINGLE and s.step not in seen:
            seen.add(s.step)
            support = s.left if s.support == nao.LEFT else s.right
            out.append((s.support, support, s.swing_end))
    return out


@pytest.mark.parametrize("speed", [(0.3, 0, 0), (0, 0.15, 0), (0, -0.15, 0), (0, 0, 1.2),
                                   (0, 0, -1.2), (0.2, 0.1, 0.8), (-0.15, -0.1, -0.5)])
def test_footsteps_never_cross_collide_or_turn_inwards(speed):
    _, samples = _walk(WalkRequest("speed", speed), 800)
    steps = _steps(samples)
    assert len(steps) > 20
    w = PARAMS.foot_y_distance
    for support, foot, end in steps:
        x, y, th = poses.relative(foot, end)
        if support == nao.RIGHT:  # the left foot swings: it stays left, toes never inwards
            assert y >= w - 1e-9 and th >= -1e-9
        else:
            assert y <= -w + 1e-9 and th <= 1e-9
        assert -PARAMS.max_speed_x_back * PARAMS.step_duration - 1e-9 <= x \
            <= PARAMS.max_speed_x_forward * PARAMS.step_duration + 1e-9


def test_phases_follow_the_step_timing():
    _, samples = _walk(WalkRequest("speed", (0.2, 0.0, 0.0)), 600)
    phases = [s.phase for s in samples]
    runs, last, count = [], phases[0], 0
    for phase in phases:
        if phase == last:
            count += 1
        else:
            runs.append((last, count))
            last, count = phase, 1
    walking = runs[2:-1]  # after the start
    ss = {n for phase, n in walking if phase == SINGLE}
    ds = {n for phase, n in walking if phase == DOUBLE}
    assert ss == {PARAMS.single_support_ticks(DT)}
    assert ds == {PARAMS.double_support_ticks(DT)}
    step = PARAMS.single_support_ticks(DT) + PARAMS.double_support_ticks(DT)
    assert step * 2 * DT == pytest.approx(PARAMS.step_duration)
    assert runs[1] == (DOUBLE, round(PARAMS.starting_phase_length / DT))


def test_the_first_swing_foot_leads_sideways_and_into_turns():
    for speed, first_support in (((0, 0.1, 0), nao.RIGHT), ((0, -0.1, 0), nao.LEFT),
                                 ((0, 0, 0.5), nao.RIGHT), ((0, 0, -0.5), nao.LEFT)):
        _, samples = _walk(WalkRequest("speed", speed), 300)
        assert _steps(samples)[0][0] == first_support


def test_stop_within_one_step_and_the_after_preview_pose_is_where_it_stops():
    g, samples = _walk(WalkRequest("speed", (0.3, 0.0, 0.4)), 400)
    predicted = g.after_preview_pose()
    planned = g.steps
    g.set_request(WalkRequest("stand"))
    after = [g.tick() for _ in range(PREVIEW + 200)]
    assert g.steps - planned <= 1  # only the closing step
    assert after[-1].phase == STAND and g.is_standing()
    final = g.rest_pose()
    assert final[:2] == pytest.approx(predicted[:2], abs=1e-9)
    assert poses.wrap(final[2] - predicted[2]) == pytest.approx(0.0, abs=1e-9)
    # The feet end side by side, parallel, at the foot distance.
    left, right = g.feet
    rel = poses.relative(right, left)
    assert rel == pytest.approx((0.0, PARAMS.foot_y_distance, 0.0), abs=1e-9)


def test_a_zero_speed_request_decelerates_then_stops():
    g, _ = _walk(WalkRequest("speed", (0.3, 0.0, 0.0)), 300)
    g.set_request(WalkRequest("speed", (0.0, 0.0, 0.0)))
    for _ in range(PREVIEW + 300):
        g.tick()
    assert g.is_standing()


@pytest.mark.parametrize("target", [(1.0, 0.0, 0.0), (0.4, -0.3, 1.0), (-0.3, 0.2, -2.5),
                                    (0.0, 0.0, math.pi), (0.05, 0.0, 0.0)])
def test_walk_to_a_target_stands_on_it(target):
    g = PatternGenerator(PARAMS, PREVIEW, DT)
    g.set_request(WalkRequest("target", target=target))
    for _ in range(2000):
        g.tick()
        if g.is_standing() and g.steps:
            break
    assert g.is_standing()
    rest = g.rest_pose()
    assert math.hypot(rest[0] - target[0], rest[1] - target[1]) <= PARAMS.walk_to_tolerance_xy
    assert abs(poses.wrap(rest[2] - target[2])) <= PARAMS.walk_to_tolerance_r


def test_a_target_within_tolerance_does_not_start_a_walk():
    g = PatternGenerator(PARAMS, PREVIEW, DT)
    rest = g.rest_pose()
    g.set_request(WalkRequest("target", target=(rest[0] + 0.005, rest[1], 0.01)))
    assert not g.will_start()
    for _ in range(300):
        assert g.tick().phase == STAND


def test_rebase_expresses_the_plan_in_the_new_frame():
    a, _ = _walk(WalkRequest("speed", (0.2, 0.05, 0.3)), 250)
    b, _ = _walk(WalkRequest("speed", (0.2, 0.05, 0.3)), 250)
    transform = (0.5, -1.5, 2.0)
    b.rebase(transform)
    for _ in range(200):
        sa, sb = a.tick(), b.tick()
        for pa, pb in ((sa.left, sb.left), (sa.right, sb.right)):
            expected = poses.compose(transform, pa)
            assert pb[:2] == pytest.approx(expected[:2], abs=1e-9)
            assert poses.wrap(pb[2] - expected[2]) == pytest.approx(0.0, abs=1e-9)
        expected_zmp = poses.compose(transform, (*sa.zmp, 0.0))[:2]
        assert sb.zmp == pytest.approx(expected_zmp, abs=1e-9)
        assert b.preview_zmp()[0] == pytest.approx(expected_zmp, abs=1e-9)
        assert b.preview_zmp()[-1] == pytest.approx(
            poses.compose(transform, (*a.preview_zmp()[-1], 0.0))[:2], abs=1e-9)


def test_shift_landings_moves_the_planned_steps_and_their_zmp_within_the_limits():
    g, _ = _walk(WalkRequest("speed", (0.2, 0.0, 0.0)), 150)
    while not (g.current.phase == SINGLE and g.current.support == nao.LEFT
               and g.current.swing_tick == 1):
        g.tick()
    before = [g.current, *g.queued()]
    landed = g.shift_landings((0.01, 0.05))
    after = [g.current, *g.queued()]
    # The right foot swings beside the left one at footYDistance: it cannot move left,
    # only forward; the left foot's next landing moves by the whole offset.
    assert landed == pytest.approx((0.01, 0.0))
    later = [(b, a) for b, a in zip(before, after)
             if a.phase == SINGLE and a.support == nao.RIGHT]
    assert later
    for b, a in later:
        assert (a.swing_end[0] - b.swing_end[0], a.swing_end[1] - b.swing_end[1]) \
            == pytest.approx((0.01, 0.05))
        # The ZMP follows its support foot (the right one moved forward only, once).
        moved = (a.right[0] - b.right[0], a.right[1] - b.right[1])
        assert (a.zmp[0] - b.zmp[0], a.zmp[1] - b.zmp[1]) == pytest.approx(moved)
    assert (later[0][1].right[0] - later[0][0].right[0],
            later[0][1].right[1] - later[0][0].right[1]) == pytest.approx((0.01, 0.0))
    assert after[0].zmp == before[0].zmp  # the support foot stays where it is
    assert np.allclose(g.preview_zmp()[1:], [s.zmp for s in after[1:PREVIEW]])
    samples = [g.tick() for _ in range(400)]
    w = PARAMS.foot_y_distance
    for support, foot, end in _steps(after + samples):
        y = poses.relative(foot, end)[1]
        assert (y >= w - 1e-9) if support == nao.RIGHT else (y <= -w + 1e-9)
    assert any(poses.relative(foot, end)[1] > w + 0.04
               for support, foot, end in _steps(after) if support == nao.RIGHT)


def test_hold_repeats_the_executing_sample_and_delays_the_whole_queue_a_tick():
    g, _ = _walk(WalkRequest("speed", (0.2, 0.0, 0.0)), 150)
    while not (g.current.phase == SINGLE and g.current.swing_tick == 5):
        g.tick()
    held = g.current
    before = [held, *g.queued()]
    rows = g.preview_zmp().copy()
    g.hold()
    # the preview's rows and their samples stay paired on the holding tick
    assert np.allclose([s.zmp for s in g.preview_samples()], rows)
    assert g.preview_samples()[1] == before[1]
    assert g.tick() == held  # the same tick of the same single support again
    assert np.allclose([s.zmp for s in g.preview_samples()], g.preview_zmp())
    assert [g.current, *g.queued()][:len(before)] == before
    assert np.allclose(g.preview_zmp(), rows)  # the reference ZMP waits with it
    assert g.tick().swing_tick == 6  # then the plan goes on
    assert np.allclose(g.preview_zmp()[:-1], rows[1:])


@pytest.mark.parametrize("inward", [0.0, 0.015])
def test_shift_landings_may_land_the_swing_foot_closer_beside_the_support_foot(inward):
    params = mp.replace(PARAMS, step_adaptation_inward=inward)
    g, _ = _walk(WalkRequest("speed", (0.2, 0.0, 0.0)), 150, params)
    while not (g.current.phase == SINGLE and g.current.support == nao.LEFT
               and g.current.swing_tick == 1):
        g.tick()
    support = g.current.left
    landed = g.shift_landings((0.0, 0.05))  # towards the left support foot
    assert landed == pytest.approx((0.0, inward))
    y = poses.relative(support, g.current.swing_end)[1]
    assert y == pytest.approx(-(PARAMS.foot_y_distance - inward))
    # the steps planned later keep footYDistance
    samples = [g.tick() for _ in range(400)]
    planned = _steps(samples)[3:]
    assert planned
    for side, foot, end in planned:
        assert abs(poses.relative(foot, end)[1]) >= PARAMS.foot_y_distance - 1e-9


@pytest.mark.parametrize("turn_rad, inward_m", [(0.0, 0.015), (0.05, 0.0075), (0.1, 0.0)])
def test_only_a_straight_landing_comes_the_full_inward_closer(turn_rad, inward_m):
    """A turned foot's heel sweeps inwards: the inward allowance fades out with the turn."""
    params = mp.replace(PARAMS, step_adaptation_inward=0.015)
    g = PatternGenerator(params, PREVIEW, DT)
    support = (0.3, -0.2, 1.0)  # the right foot, field frame
    target = poses.compose(support, (0.02, 0.0, turn_rad))  # asked right beside it
    landed = poses.relative(support, g._constrain(nao.RIGHT, support, target, inward=0.015))
    assert landed == pytest.approx((0.02, PARAMS.foot_y_distance - inward_m, turn_rad))
