"""The walking engine on the articulated Nao in DART (world_sim.dynamic_robot), driven by
walk_bench's trial runner with the robot's own sensors: the issue's acceptance figures
for the default parameters. Slow (up to about 20 s each):
``pytest -m slow tests/unit/test_motion_dynamic.py``."""

from __future__ import annotations

import math

import pytest

pytest.importorskip("world_sim.dynamic_robot")

from robot_agent.motion_engine import walk_bench as wb  # noqa: E402

pytestmark = pytest.mark.slow


def test_stands_still():
    trial = wb.run_trial(None, 3.0)
    assert trial.fell_s is None
    _, x0, y0, _ = trial.track[0]
    _, x1, y1, _ = trial.track[-1]
    assert math.hypot(x1 - x0, y1 - y0) < 0.005


def test_walks_30_s_at_0_3_mps_without_falling():
    trial = wb.run_trial((0.3, 0.0, 0.0), 30.0)
    assert trial.fell_s is None
    vx, vy, vr = trial.robot_frame_speed(wb.SETTLE_S + wb.MEASURE_FROM_S,
                                       period_s=wb.gait_cycle_s())
    assert vx == pytest.approx(0.3, rel=0.1)
    assert abs(vy) < 0.03
    assert abs(math.degrees(vr)) < 3.0  # heading drift, deg/s


@pytest.mark.parametrize("speed", [(0.0, wb.SIDEWAYS_MPS, 0.0), (0.0, -wb.SIDEWAYS_MPS, 0.0),
                                   (0.0, 0.0, wb.TURN_RADPS), (0.0, 0.0, -wb.TURN_RADPS)])
def test_walks_at_the_requested_speed(speed):
    trial = wb.run_trial(speed, 12.0)
    assert trial.fell_s is None
    measured = trial.robot_frame_speed(wb.SETTLE_S + wb.MEASURE_FROM_S,
                                       period_s=wb.gait_cycle_s())
    for m, r in zip(measured, speed):
        if r != 0.0:
            assert m == pytest.approx(r, rel=0.1)


@pytest.mark.parametrize("speed", [wb.OMNI_SPEED, (0.1, -0.05, -0.5), (0.2, 0.0, 0.5)])
def test_walks_an_omni_directional_request_within_ten_percent(speed):
    """Forward, sideways and turning at once, each component within 10 % of its own."""
    trial = wb.run_trial(speed, 12.0)
    assert trial.fell_s is None
    measured = trial.robot_frame_speed(wb.SETTLE_S + wb.MEASURE_FROM_S, period_s=wb.gait_cycle_s())
    for m, r in zip(measured, speed):
        assert m == pytest.approx(r, rel=0.1, abs=0.01 if r == 0.0 else 0.0)


def test_stops_within_one_step_of_the_request():
    stop_s = wb.SETTLE_S + 3.0
    trial = wb.run_trial((0.2, 0.0, 0.0), 7.0, stop_at_s=stop_s)
    assert trial.fell_s is None
    assert max(trial.steps) - trial.steps_planned_at_stop <= 1
    assert trial.standing[-1]
    _, x0, y0, _ = trial.track[-100]
    _, x1, y1, _ = trial.track[-1]
    assert math.hypot(x1 - x0, y1 - y0) < 0.005  # at rest for the last second


def test_starts_from_standing_at_0_3_mps():
    trial = wb.run_trial((0.3, 0.0, 0.0), 4.0)
    assert trial.fell_s is None
    assert trial.robot_frame_speed(wb.SETTLE_S + 2.0)[0] > 0.2


def test_push_survival_is_decided_by_the_majority_of_pushes_over_the_gait_cycle():
    """No push survives; 8 N*s to the side knocks the walk over at every phase."""
    push_s = wb.SETTLE_S + 3.0
    assert wb.most_survive(wb.FEEDBACK_OFF, 0, push_s, 0.0, phases=2)
    assert not wb.most_survive(wb.FEEDBACK_OFF, 0, push_s, wb.PUSH_MAX_NS, phases=2)


def test_sensor_feedback_survives_a_push_1_5_times_the_one_without():
    push_s = wb.SETTLE_S + 3.0
    with_feedback = wb.push_threshold(wb.FEEDBACK, 0, push_s)
    without = wb.push_threshold({**wb.FEEDBACK, **wb.FEEDBACK_OFF}, 0, push_s)
    assert with_feedback >= 1.5 * without
