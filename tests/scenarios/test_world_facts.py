"""World acceptance in a running match: goal and out facts from the DART ball."""

import math

import pytest

from match_runtime.recorder import read_messages

pytestmark = pytest.mark.scenario


def facts_in_log(match):
    match.finish()
    return [data["facts"] for _t, _ms, data in read_messages(match.config.log_path, "gc/input")]


def test_ball_kicked_from_the_penalty_mark_ends_in_the_net_and_scores_once(start_match):
    match = start_match("1v1")
    match.teleport(1, 1, -3000, -2800, 0.0)
    match.teleport(2, 1, -2000, -2800, 0.0)
    mark_x = 4500 - 1300
    match.place_ball(mark_x, 0, 3000, 0)
    match.step(300)
    ball = match.truth().ball_field_mm
    assert 4500 + 50 < ball.x < 4500 + 500 and abs(ball.y) < 750, "resting inside the goal"
    facts = facts_in_log(match)
    goals = [f["goal_for_team"] for f in facts if f["goal_for_team"]]
    assert goals == [1]
    assert not any(f["ball_out"] for f in facts)


def test_ball_over_the_touchline_gives_one_out_fact_with_exit_point_and_last_toucher(start_match):
    match = start_match("1v1")
    match.set_game_state("set")  # robots stand still
    match.teleport(1, 1, -3000, 2800, 0.0)
    match.teleport(2, 1, 0, -2500, math.pi / 4)  # its back face turns the ball towards the touchline
    match.place_ball(-1500, -2560, 2500, 0)
    match.step(300)
    facts = facts_in_log(match)
    outs = [f["ball_out"] for f in facts if f["ball_out"]]
    assert len(outs) == 1
    line, (exit_x, exit_y), last_touch_team = outs[0]
    assert line == "touchline"
    assert exit_y == pytest.approx(-3000, abs=1) and abs(exit_x) < 600
    assert last_touch_team == 2
