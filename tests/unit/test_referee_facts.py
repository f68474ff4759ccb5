"""RefereeFactsTracker (world_sim.referee_facts): last touch, ball out, goals."""

from __future__ import annotations

import pytest

from match_runtime.field import FIELD
from match_runtime.messages import RefereeFacts, Vec3
from world_sim.physics import PhysicsWorld
from world_sim.referee_facts import RefereeFactsTracker

HL, HW = FIELD.half_length_mm, FIELD.half_width_mm
R = FIELD.ball_radius_mm
OUT_MARGIN = FIELD.line_width_mm / 2 + R  # centre beyond the line centre when the whole ball is out
STILL = Vec3(0.0, 0.0, 0.0)


def roll(tracker: RefereeFactsTracker, start: tuple[float, float], step: tuple[float, float], ticks: int,
         z: float = R, touches: dict[int, list[tuple[int, int]]] | None = None) -> list[RefereeFacts]:
    """Feed a straight path: position start + k * step for k = 0..ticks-1."""
    facts = []
    for k in range(ticks):
        ball = Vec3(start[0] + k * step[0], start[1] + k * step[1], z)
        velocity = Vec3(step[0] * 100.0, step[1] * 100.0, 0.0)  # per 10 ms tick
        facts.append(tracker.update(ball, velocity, (touches or {}).get(k, [])))
    return facts


def outs(facts: list[RefereeFacts]) -> list[tuple[int, RefereeFacts]]:
    return [(k, f) for k, f in enumerate(facts) if f.ball_out is not None]


def goals(facts: list[RefereeFacts]) -> list[tuple[int, int]]:
    return [(k, f.goal_for_team) for k, f in enumerate(facts) if f.goal_for_team]


def test_goal_at_plus_x_is_for_team_1_once() -> None:
    tracker = RefereeFactsTracker()
    facts = roll(tracker, (HL - 300.0, 100.0), (20.0, 0.0), 60, touches={0: [(1, 3)]})
    assert [team for _, team in goals(facts)] == [1]
    k, _ = goals(facts)[0]
    # the first tick with the whole ball behind the goal line
    assert HL - 300.0 + k * 20.0 > HL + OUT_MARGIN
    assert HL - 300.0 + (k - 1) * 20.0 <= HL + OUT_MARGIN
    assert outs(facts) == []
    assert facts[-1].last_touch == (1, 3)


def test_goal_at_minus_x_is_for_team_2() -> None:
    tracker = RefereeFactsTracker()
    facts = roll(tracker, (-HL + 300.0, -300.0), (-25.0, 0.0), 40, touches={3: [(1, 2)]})
    assert [team for _, team in goals(facts)] == [2]
    assert outs(facts) == []


def test_touchline_out_with_exit_point_and_last_toucher() -> None:
    tracker = RefereeFactsTracker()
    # diagonal towards the +y touchline; team 2 player 3 touched it on the way
    facts = roll(tracker, (1000.0, HW - 500.0), (10.0, 20.0), 40, touches={2: [(2, 3)], 5: []})
    found = outs(facts)
    assert len(found) == 1
    k, fact = found[0]
    assert fact.ball_out.line == "touchline"
    assert fact.ball_out.last_touch_team == 2
    assert fact.last_touch == (2, 3)
    # the centre's path crossed y = HW after 500 mm of y travel, i.e. 250 mm of x travel
    assert fact.ball_out.exit_field_mm == pytest.approx((1250.0, HW))
    assert HW - 500.0 + k * 20.0 > HW + OUT_MARGIN >= HW - 500.0 + (k - 1) * 20.0
    assert goals(facts) == []


def test_goal_line_out_beside_the_goal() -> None:
    tracker = RefereeFactsTracker()
    facts = roll(tracker, (HL - 200.0, -2000.0), (20.0, 5.0), 30, touches={0: [(1, 4)]})
    found = outs(facts)
    assert len(found) == 1
    fact = found[0][1].ball_out
    assert fact.line == "goal_line"
    assert fact.exit_field_mm == pytest.approx((HL, -2000.0 + 50.0))
    assert fact.last_touch_team == 1
    assert goals(facts) == []


def test_ball_over_the_crossbar_is_a_goal_line_out() -> None:
    tracker = RefereeFactsTracker()
    facts = roll(tracker, (HL - 200.0, 0.0), (20.0, 0.0), 30, z=FIELD.goal_height_mm + 200.0)
    assert goals(facts) == []
    assert [f.ball_out.line for _, f in outs(facts)] == ["goal_line"]
    assert outs(facts)[0][1].ball_out.last_touch_team == 0  # nobody touched it


def test_ball_on_the_line_is_not_out() -> None:
    tracker = RefereeFactsTracker()
    # centre just past the line centre but part of the ball still over the line
    facts = roll(tracker, (0.0, HW - 100.0), (0.0, 10.0), 17)
    assert facts[-1].ball_field_mm[1] == pytest.approx(HW + 60.0)
    assert outs(facts) == []


def test_no_repeated_fact_until_the_ball_is_back_inside() -> None:
    tracker = RefereeFactsTracker()
    facts = roll(tracker, (0.0, -HW + 100.0), (0.0, -20.0), 50, touches={0: [(1, 2)]})
    assert len(outs(facts)) == 1
    assert outs(facts)[0][1].ball_out.line == "touchline"
    # stays outside, even crossing further lines: nothing new
    facts = roll(tracker, (0.0, -HW - 300.0), (-10.0, -5.0), 30)
    assert outs(facts) == [] and goals(facts) == []
    # placed back inside: armed again
    tracker.reset()
    facts = roll(tracker, (0.0, -HW + 100.0), (0.0, -20.0), 50)
    assert len(outs(facts)) == 1
    assert outs(facts)[0][1].ball_out.last_touch_team == 0  # reset forgot the toucher


def test_ball_back_inside_rearms_without_reset() -> None:
    tracker = RefereeFactsTracker()
    roll(tracker, (0.0, HW - 100.0), (0.0, 20.0), 20)
    tracker.update(Vec3(0.0, 0.0, R), STILL, [])  # placed back (no reset)
    facts = roll(tracker, (0.0, HW - 100.0), (0.0, 20.0), 20)
    assert len(outs(facts)) == 1


def test_no_repeated_goal_while_the_ball_lies_in_the_net() -> None:
    tracker = RefereeFactsTracker()
    facts = roll(tracker, (HL - 100.0, 0.0), (20.0, 0.0), 25)
    facts += [tracker.update(Vec3(HL + 400.0, 0.0, R), STILL, []) for _ in range(100)]
    assert [team for _, team in goals(facts)] == [1]
    assert outs(facts) == []


def test_ball_first_seen_outside_gives_no_fact() -> None:
    tracker = RefereeFactsTracker()
    facts = roll(tracker, (0.0, HW + 300.0), (0.0, 10.0), 10)
    assert outs(facts) == []


def test_corner_exit_uses_the_line_crossed_first() -> None:
    tracker = RefereeFactsTracker()
    # big steps that cross both out thresholds in one tick near the corner
    tracker.update(Vec3(HL - 10.0, HW - 60.0, R), STILL, [])
    fact = tracker.update(Vec3(HL + 300.0, HW + 100.0, R), STILL, [])
    # x threshold crossed at t = 95/310 = 0.31, y threshold at t = 135/160 = 0.84
    assert fact.ball_out is not None and fact.ball_out.line == "goal_line"


def test_last_touch_is_tracked_and_reported_every_tick() -> None:
    tracker = RefereeFactsTracker()
    fact = tracker.update(Vec3(0.0, 0.0, R), STILL, [])
    assert fact.last_touch is None
    fact = tracker.update(Vec3(0.0, 0.0, R), Vec3(1.0, 2.0, 0.0), [(2, 5)])
    assert fact.last_touch == (2, 5)
    assert fact.ball_velocity_mmps == (1.0, 2.0)
    assert fact.ball_field_mm == (0.0, 0.0)
    fact = tracker.update(Vec3(10.0, 0.0, R), STILL, [])
    assert fact.last_touch == (2, 5)
    assert fact.ball_out is None and fact.goal_for_team == 0


def test_physics_kick_into_the_goal_gives_one_goal_fact() -> None:
    world = PhysicsWorld([])
    tracker = RefereeFactsTracker()
    world.set_ball(HL - 1500.0, 150.0, 2500.0, 0.0)
    facts = []
    for _ in range(400):
        contacts = world.step(0.01)
        facts.append(tracker.update(world.ball_position_mm(), world.ball_velocity_mmps(),
                                    contacts.ball_touches))
    assert [team for _, team in goals(facts)] == [1]
    assert outs(facts) == []


def test_robot_facts_outside_field_penalty_area_and_contact_duration():
    from match_runtime.messages import Pose2D, RobotTruth
    from world_sim.referee_facts import RobotFactsTracker

    tracker = RobotFactsTracker()
    truths = [RobotTruth(1, 1, Pose2D(4000, 0, 0), 0.3, False, True),
              RobotTruth(1, 2, Pose2D(0, -3200, 0), 0.3, False, True),
              RobotTruth(2, 1, Pose2D(-4000, 500, 0), 0.3, True, True),
              RobotTruth(2, 2, Pose2D(0, 0, 0), 0.3, False, False)]
    pair = ((1, 1), (2, 1))
    for _ in range(3):
        robots, contacts = tracker.update(truths, [((2, 1), (1, 1))])
    assert [(r.team, r.player) for r in robots] == [(1, 1), (1, 2), (2, 1)]  # inactive robots left out
    assert [r.penalty_area_side for r in robots] == [1, 0, -1]
    assert [r.outside_field for r in robots] == [False, True, False]
    assert robots[2].fallen
    assert [(c.first, c.second, c.duration_ms) for c in contacts] == [(*pair, 30)]
    _robots, contacts = tracker.update(truths, [])
    assert contacts == []
    _robots, contacts = tracker.update(truths, [pair])
    assert contacts[0].duration_ms == 10  # a break restarts the count
