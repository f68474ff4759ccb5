"""The behaviour in running lockstep matches: after the kick-off the ball is played within
30 s and reaches a goal area (1 v 1 and 2 v 2); in a 1 v 1 nobody keeps goal (a lone robot
is a field player); in a 2 v 2 the goalie stays between the ball and its goal."""

import math

import pytest

from match_runtime.field import FIELD, kickoff_pose

pytestmark = pytest.mark.scenario


def _in_goal_area(x_mm: float, y_mm: float) -> bool:
    return (abs(x_mm) > FIELD.half_length_mm - FIELD.goal_area_depth_mm
            and abs(y_mm) < FIELD.goal_area_width_mm / 2)


def _kick_off(match, players: str) -> None:
    """The kick-off scene (team 1 kicks off; strikers at the centre circle, goalies in
    their goals), 3 s of Set (the robots, placed there by hand, relocalize: in Set the own
    half tells them the side), then Playing."""
    per_team = int(players.split("v")[0])
    scene = {(1, per_team): (-300.0, 0.0, 0.0), (2, per_team): (1050.0, 0.0, math.pi)}
    if per_team == 2:
        for team in (1, 2):
            pose = kickoff_pose(team, 1, 1)
            scene[(team, 1)] = (pose.x_mm, pose.y_mm, pose.theta_rad)
    match.place_scene(scene, ball=(0.0, 0.0))
    match.set_game_state("set", kicking_team=1)
    match.step(300)
    match.set_game_state("playing", kicking_team=1)


@pytest.mark.parametrize("players", ["1v1", "2v2"])
def test_the_ball_is_played_after_the_kickoff_and_reaches_a_goal_area(start_match, players):
    match = start_match(players, seed=2)
    _kick_off(match, players)
    start = match.state().truth.tick
    moved = match.run_until(lambda s: math.hypot(s.truth.ball_field_mm.x, s.truth.ball_field_mm.y) > 300.0,
                            timeout_sim_s=30.0)
    assert (moved.truth.tick - start) / 100.0 <= 30.0
    if players == "1v1":
        assert all(b.role == "striker" for b in moved.beliefs.values())  # nobody keeps goal
    match.run_until(lambda s: _in_goal_area(s.truth.ball_field_mm.x, s.truth.ball_field_mm.y)
                    or s.game_state != "playing", timeout_sim_s=120.0)


def test_the_goalie_stays_between_the_ball_and_its_goal(start_match):
    match = start_match("2v2", seed=3)
    _kick_off(match, "2v2")
    goal_x = -FIELD.half_length_mm
    for ball_y in (1500.0, -1500.0):
        match.place_ball(-2000.0, ball_y)
        match.step(600)  # 6 s to walk over
        keeper = next(r for r in match.truth().robots if (r.team, r.player) == (1, 1))
        x, y = keeper.pose_field.x_mm, keeper.pose_field.y_mm
        ball = match.truth().ball_field_mm
        # on the line from the goal centre towards the ball, in front of the goal
        assert goal_x < x < goal_x + 1000.0
        assert y * ball.y > 0.0 and abs(y) <= FIELD.goal_inner_width_mm / 2 + 100.0
        side = (ball.x - goal_x) * y - ball.y * (x - goal_x)  # cross product: 0 on the line
        assert abs(side) / math.hypot(ball.x - goal_x, ball.y) < 300.0
