"""The potential-field path planner (robot_agent/behaviour/path_planner.py).

Paths are simulated with a kinematic robot: the requested speed (robot frame) integrated
over 30 ms steps, optionally executed 1 s late as the walk does (the after-preview).
"""

from __future__ import annotations

import collections
import math

import msgspec
import numpy as np
import pytest

from match_runtime.field import FIELD
from match_runtime.messages import Pose2D
from robot_agent.behaviour.path_planner import PathPlanner, PathPlannerParameters, merge_close_obstacles
from robot_agent.geometry import compose, wrap_angle
from robot_agent.representations import ZERO_POSE, TrackedRobot

DT_S = 0.03
PARAMS = PathPlannerParameters()
RADIUS = PARAMS.robot_radius_mm
PLANNER = PathPlanner(PARAMS)
START = Pose2D(-2000.0, 0.0, 0.0)
TARGET = Pose2D(1000.0, 0.0, 0.0)


def robot(x_mm: float, y_mm: float, fallen: bool = False, std_mm: float = 0.0) -> TrackedRobot:
    return TrackedRobot(position_field_mm=(x_mm, y_mm), velocity_field_mmps=(0.0, 0.0),
                        covariance_field_mm2=(std_mm ** 2, 0.0, std_mm ** 2), team=2, fallen=fallen,
                        age_ms=0)


def step(pose: Pose2D, speed) -> Pose2D:
    return compose(pose, Pose2D(speed.x_mmps * DT_S, speed.y_mmps * DT_S, speed.theta_radps * DT_S))


def simulate(start: Pose2D, target: Pose2D, robots=(), steps: int = 800, planner: PathPlanner = PLANNER,
             **options) -> tuple[list[Pose2D], int | None]:
    """The poses walked and the step at which the planner reported ``at_target`` (None: never)."""
    path = [start]
    for index in range(steps):
        request = planner.plan(path[-1], target, robots, **options)
        if request.at_target:
            return path, index
        path.append(step(path[-1], request.speed_robot))
    return path, None


def min_distance(path: list[Pose2D], point: tuple[float, float]) -> float:
    return min(math.hypot(p.x_mm - point[0], p.y_mm - point[1]) for p in path)


def test_free_field_walks_straight_to_the_target():
    target = Pose2D(1000.0, 500.0, 0.5)
    path, reached = simulate(START, target)
    assert reached is not None and reached < 400
    direction = np.array([target.x_mm - START.x_mm, target.y_mm - START.y_mm])
    direction /= np.linalg.norm(direction)
    off_line = [abs(direction[0] * (p.y_mm - START.y_mm) - direction[1] * (p.x_mm - START.x_mm)) for p in path]
    assert max(off_line) < 5.0
    final = path[-1]
    assert math.hypot(final.x_mm - target.x_mm, final.y_mm - target.y_mm) < PARAMS.at_target_distance_mm


@pytest.mark.parametrize("offset_mm", [0.0, 60.0, -60.0])
def test_a_robot_on_the_line_is_walked_around(offset_mm):
    obstacle = (-500.0, offset_mm)
    path, reached = simulate(START, TARGET, [robot(*obstacle)])
    assert reached is not None and reached < 600
    assert min_distance(path, obstacle) > 2 * RADIUS + PARAMS.clearance_mm
    passing = min((p for p in path), key=lambda p: abs(p.x_mm - obstacle[0]))
    if offset_mm:  # passed on the side away from the one the obstacle stands on
        assert np.sign(passing.y_mm) == -np.sign(offset_mm)


@pytest.mark.parametrize("line_rad", [0.0, math.pi / 4, 2.0])
def test_a_robots_repulsion_is_longer_along_the_line_to_the_target(line_rad):
    def point(distance_mm: float, angle_rad: float) -> tuple[float, float]:
        return distance_mm * math.cos(angle_rad), distance_mm * math.sin(angle_rad)

    origin, obstacle = Pose2D(0.0, 0.0, 0.0), [robot(*point(900.0, line_rad))]
    towards = PLANNER.plan(origin, Pose2D(*point(3000.0, line_rad), 0.0), obstacle).direction_field_rad
    across = PLANNER.plan(origin, Pose2D(*point(3000.0, line_rad - math.pi / 2), 0.0),
                          obstacle).direction_field_rad
    assert abs(wrap_angle(towards - line_rad)) > 0.3  # 900 mm ahead on the line: turned aside
    assert abs(wrap_angle(across - line_rad + math.pi / 2)) < 0.01  # 900 mm beside it: hardly felt


def test_a_robot_in_the_way_is_stepped_aside_from_earlier_than_a_circle_would_be():
    circular = PathPlanner(PathPlannerParameters(obstacle_stretch=1.0))
    elliptic_path, _ = simulate(START, TARGET, [robot(-500.0, 0.0)])
    circular_path, _ = simulate(START, TARGET, [robot(-500.0, 0.0)], planner=circular)
    elliptic_aside = next(p.x_mm for p in elliptic_path if abs(p.y_mm) > 50.0)
    circular_aside = next(p.x_mm for p in circular_path if abs(p.y_mm) > 50.0)
    assert elliptic_aside < circular_aside - 300.0  # steps aside earlier


def test_a_fallen_or_uncertain_robot_is_given_more_room():
    standing, _ = simulate(START, TARGET, [robot(-500.0, 0.0)])
    fallen, reached_fallen = simulate(START, TARGET, [robot(-500.0, 0.0, fallen=True)])
    uncertain, reached_uncertain = simulate(START, TARGET, [robot(-500.0, 0.0, std_mm=300.0)])
    assert reached_fallen is not None and reached_uncertain is not None
    assert min_distance(fallen, (-500.0, 0.0)) > RADIUS + PARAMS.fallen_robot_radius_mm
    assert min_distance(fallen, (-500.0, 0.0)) > min_distance(standing, (-500.0, 0.0)) + 100.0
    assert min_distance(uncertain, (-500.0, 0.0)) > min_distance(standing, (-500.0, 0.0)) + 100.0


def test_two_robots_too_close_to_pass_between_are_merged_and_walked_around():
    pair = [(-500.0, 200.0), (-500.0, -200.0)]  # 100 mm free between them: no way through
    path, reached = simulate(START, TARGET, [robot(*c) for c in pair])
    assert reached is not None and reached < 700
    for centre in pair:
        assert min_distance(path, centre) > 2 * RADIUS + PARAMS.clearance_mm
    crossing = [b for a, b in zip(path, path[1:]) if (a.x_mm - pair[0][0]) * (b.x_mm - pair[0][0]) <= 0]
    assert crossing and all(abs(p.y_mm) > 200.0 + 2 * RADIUS for p in crossing)


def test_a_field_player_walks_around_its_own_penalty_area_to_a_target_beyond():
    """From the touchline beside the own penalty area to a target past it: along the border."""
    start = Pose2D(-3400.0, -2450.0, math.pi / 2)
    target = Pose2D(-3400.0, 2450.0, -math.pi / 2)
    path, reached = simulate(start, target, steps=1500, own_penalty_area_side=-1)
    assert reached is not None
    front_x = -FIELD.half_length_mm + FIELD.penalty_area_depth_mm
    inside = [p for p in path if p.x_mm < front_x - RADIUS / 2 and abs(p.y_mm) < FIELD.penalty_area_width_mm / 2 - RADIUS / 2]
    assert not inside


def test_a_robot_in_a_row_of_teammates_walks_out_of_it():
    """On the touchline before Ready, 550 mm apart: its neighbours are not merged around it."""
    row = [robot(x, -3000.0) for x in (-3950.0, -2850.0, -2300.0, -1750.0)]
    start = Pose2D(-3400.0, -3000.0, math.pi / 2)
    target = Pose2D(-2500.0, -1100.0, 0.0)
    first = PLANNER.plan(start, target, row)
    assert first.speed_robot.x_mmps > 0.5 * PARAMS.max_forward_mmps  # not held back
    path, reached = simulate(start, target, row)
    assert reached is not None and reached < 400
    for other in row:
        assert min_distance(path, other.position_field_mm) > 2 * RADIUS


def test_robots_far_enough_apart_are_passed_between():
    pair = [(-500.0, 650.0), (-500.0, -650.0)]  # 1000 mm free: a robot passes
    path, reached = simulate(START, TARGET, [robot(*c) for c in pair])
    assert reached is not None
    crossing = [b for a, b in zip(path, path[1:]) if (a.x_mm + 500.0) * (b.x_mm + 500.0) <= 0]
    assert crossing and all(abs(p.y_mm) < 100.0 for p in crossing)


def test_merge_close_obstacles_encloses_the_group_and_keeps_the_rest():
    centres = np.array([[0.0, 200.0], [0.0, -200.0], [0.0, -500.0], [3000.0, 0.0]])
    radii = np.array([150.0, 150.0, 150.0, 300.0])
    covariances = np.array([[100.0, 0.0, 100.0], [300.0, 0.0, 300.0], [200.0, 0.0, 200.0], [0.0, 0.0, 0.0]])
    merged_centres, merged_radii, merged_covariances = merge_close_obstacles(centres, radii, covariances, 400.0)
    assert len(merged_radii) == 2  # the chain of three (transitively close) and the far one
    group = int(np.argmin(np.abs(merged_centres[:, 0])))
    for centre, radius in zip(centres[:3], radii[:3]):
        assert np.hypot(*(centre - merged_centres[group])) + radius <= merged_radii[group] + 1e-9
    np.testing.assert_allclose(merged_covariances[group], [200.0, 0.0, 200.0])
    np.testing.assert_allclose(merged_centres[1 - group], [3000.0, 0.0])
    assert merged_radii[1 - group] == 300.0


def test_near_the_target_the_attraction_wins_over_an_obstacle_beside_it():
    for obstacle, heading in (((0.0, 400.0), 0.0), ((0.0, 2 * RADIUS + 50.0), math.pi), ((400.0, 0.0), 0.0)):
        path, reached = simulate(START, Pose2D(0.0, 0.0, heading), [robot(*obstacle)], steps=1200)
        assert reached is not None, obstacle
        assert min_distance(path, obstacle) > 2 * RADIUS


def test_the_own_penalty_area_repels_a_field_player_but_not_the_goalie():
    start, inside = Pose2D(-2000.0, 1000.0, math.pi), Pose2D(-4000.0, 1000.0, math.pi)
    border_x = -FIELD.half_length_mm + FIELD.penalty_area_depth_mm
    player, reached = simulate(start, inside, steps=600, own_penalty_area_side=-1)
    assert reached is None
    assert min(p.x_mm for p in player) - RADIUS > border_x  # its body never entered
    assert player[-1].x_mm - RADIUS < border_x + 200.0  # it waits at the border
    goalie, reached = simulate(start, inside, steps=600, own_penalty_area_side=0)
    assert reached is not None
    opponent_area, reached = simulate(start, inside, steps=600, own_penalty_area_side=1)
    assert reached is not None  # the penalty area at +x is not in the way


def test_a_field_player_inside_its_penalty_area_is_pushed_out_over_the_nearest_border():
    border_x = -FIELD.half_length_mm + FIELD.penalty_area_depth_mm
    far_target = Pose2D(-2000.0, 1800.0, 0.0)
    with_area = PLANNER.plan(Pose2D(border_x - 100.0, 0.0, 0.0), far_target, own_penalty_area_side=-1)
    without = PLANNER.plan(Pose2D(border_x - 100.0, 0.0, 0.0), far_target, own_penalty_area_side=0)
    assert abs(with_area.direction_field_rad) < abs(without.direction_field_rad)  # turned towards +x


def test_the_ball_is_walked_around_only_when_asked():
    ball = (-500.0, 0.0)
    around, reached = simulate(START, TARGET, ball_field_mm=ball)
    assert reached is not None
    assert min_distance(around, ball) > RADIUS + FIELD.ball_radius_mm + 50.0
    through, reached = simulate(START, TARGET)
    assert reached is not None and min_distance(through, ball) < 10.0


def test_at_the_target_the_speed_is_zero():
    for pose in (TARGET, Pose2D(TARGET.x_mm + 30.0, TARGET.y_mm - 20.0, TARGET.theta_rad + 0.05)):
        request = PLANNER.plan(pose, TARGET, [robot(1000.0, 500.0)])
        assert request.at_target
        assert (request.speed_robot.x_mmps, request.speed_robot.y_mmps, request.speed_robot.theta_radps) == (0, 0, 0)
    turned = PLANNER.plan(Pose2D(TARGET.x_mm, TARGET.y_mm, 0.5), TARGET)
    assert not turned.at_target and turned.speed_robot.theta_radps < 0.0


def test_the_speed_limits_hold():
    params = PathPlannerParameters(max_forward_mmps=200.0, max_backward_mmps=80.0, max_sideways_mmps=60.0,
                                   max_turn_radps=0.7)
    planner = PathPlanner(params)
    rng = np.random.default_rng(16)
    for _ in range(300):
        pose = Pose2D(*rng.uniform(-4000.0, 4000.0, 2), rng.uniform(-math.pi, math.pi))
        target = Pose2D(*rng.uniform(-4000.0, 4000.0, 2), rng.uniform(-math.pi, math.pi))
        robots = [robot(*rng.uniform(-4000.0, 4000.0, 2), fallen=bool(rng.random() < 0.2))
                  for _ in range(int(rng.integers(0, 8)))]
        speed = planner.plan(pose, target, robots, ball_field_mm=tuple(rng.uniform(-4000.0, 4000.0, 2)),
                             own_penalty_area_side=int(rng.integers(-1, 2))).speed_robot
        assert -80.0 - 1e-9 <= speed.x_mmps <= 200.0 + 1e-9
        assert abs(speed.y_mmps) <= 60.0 + 1e-9
        assert abs(speed.theta_radps) <= 0.7 + 1e-9
    far_ahead = planner.plan(START, TARGET).speed_robot
    assert far_ahead.x_mmps == pytest.approx(200.0) and far_ahead.y_mmps == pytest.approx(0.0, abs=1e-9)


def test_far_from_the_target_the_robot_faces_its_motion_and_near_it_the_target_heading():
    sideways_far = PLANNER.plan(Pose2D(0.0, 0.0, 0.0), Pose2D(0.0, 3000.0, 0.0))
    assert sideways_far.speed_robot.theta_radps > 0.5  # turns left to face the walk
    assert sideways_far.speed_robot.y_mmps > 0.0
    ahead_far = PLANNER.plan(Pose2D(0.0, 0.0, 0.0), Pose2D(3000.0, 0.0, math.pi))
    assert ahead_far.speed_robot.theta_radps == pytest.approx(0.0, abs=1e-9)  # not yet the target heading
    for heading, sign in ((math.pi / 2, 1.0), (-math.pi / 2, -1.0)):
        near = PLANNER.plan(Pose2D(0.0, 0.0, 0.0), Pose2D(200.0, 0.0, heading))
        assert np.sign(near.speed_robot.theta_radps) == sign
    path, reached = simulate(Pose2D(0.0, 0.0, 0.0), Pose2D(0.0, 2500.0, -2.0))
    assert reached is not None
    middle = path[len(path) // 3]
    assert middle.theta_rad == pytest.approx(math.pi / 2, abs=0.15)  # walking forward on the way


@pytest.mark.parametrize("heading", [math.pi / 2, -math.pi / 2, -math.pi, 3.0, -3.0])
def test_target_headings_either_side_of_pi_behave_the_same(heading):
    pose = Pose2D(0.0, 0.0, heading)
    left = PLANNER.plan(pose, Pose2D(0.0, 0.0, math.pi - 0.01))
    right = PLANNER.plan(pose, Pose2D(0.0, 0.0, -math.pi + 0.01))
    assert left.at_target == right.at_target
    assert left.speed_robot.theta_radps == pytest.approx(right.speed_robot.theta_radps, abs=2 * 0.02 + 1e-9)
    assert abs(left.speed_robot.theta_radps) <= PARAMS.turn_gain_per_s * (abs(abs(heading) - math.pi) + 0.02)
    for target in (Pose2D(1500.0, 300.0, math.pi - 0.01), Pose2D(1500.0, 300.0, -math.pi + 0.01)):
        _, reached = simulate(Pose2D(0.0, 0.0, heading), target)
        assert reached is not None


def test_the_after_preview_offset_shifts_the_evaluation_point():
    robots = [robot(-500.0, 100.0)]
    offset = Pose2D(400.0, -100.0, 0.3)
    previewed = PLANNER.plan(START, TARGET, robots, after_preview_robot=offset)
    shifted = PLANNER.plan(compose(START, offset), TARGET, robots)
    assert previewed == shifted
    assert previewed != PLANNER.plan(START, TARGET, robots)


def test_with_a_walk_one_second_late_the_preview_keeps_the_path_clear():
    """The walk executes each request 33 steps late; the planner is told where the queued
    requests take the robot (what MotionEngineState.after_preview_robot reports)."""
    obstacle = (-500.0, 0.0)
    queue = collections.deque([ZERO_POSE] * 33)
    pose, path = START, [START]
    for index in range(1000):
        preview = ZERO_POSE
        for delta in queue:
            preview = compose(preview, delta)
        request = PLANNER.plan(pose, TARGET, [robot(*obstacle)], after_preview_robot=preview)
        if request.at_target and preview == ZERO_POSE:
            break
        speed = request.speed_robot
        queue.append(Pose2D(speed.x_mmps * DT_S, speed.y_mmps * DT_S, speed.theta_radps * DT_S))
        pose = compose(pose, queue.popleft())
        path.append(pose)
    assert index < 999
    assert min_distance(path, obstacle) > 2 * RADIUS + PARAMS.clearance_mm


def test_the_look_at_point_is_the_nearest_obstacle_in_the_way_else_the_target():
    blocked = PLANNER.plan(START, TARGET, [robot(0.0, 50.0), robot(-1200.0, -80.0), robot(-2500.0, 0.0)])
    assert blocked.look_at == "robot" and blocked.look_at_field_mm == (-1200.0, -80.0)
    ball = PLANNER.plan(START, TARGET, [robot(0.0, 50.0)], ball_field_mm=(-1500.0, 0.0))
    assert ball.look_at == "ball" and ball.look_at_field_mm == (-1500.0, 0.0)
    aside = PLANNER.plan(START, TARGET, [robot(-1200.0, 2000.0), robot(-2500.0, 0.0)])
    assert aside.look_at == "target" and aside.look_at_field_mm == pytest.approx((TARGET.x_mm, TARGET.y_mm))
    post = PLANNER.plan(Pose2D(3000.0, 850.0, 0.0), Pose2D(4800.0, 850.0, 0.0))
    assert post.look_at == "goal_post"


@pytest.mark.parametrize("bad, message", [
    ({"robot_radius_mm": -1.0}, "robot_radius_mm must be > 0"),
    ({"max_forward_mmps": 0.0}, "max_forward_mmps must be > 0"),
    ({"obstacle_stretch": 0.5}, "obstacle_stretch must be >= 1"),
    ({"heading_near_mm": 1000.0, "heading_far_mm": 500.0}, "heading_far_mm must be > heading_near_mm"),
    ({"at_target_angle_rad": 4.0}, "at_target_angle_rad must be < pi"),
])
def test_bad_parameters_are_rejected(bad, message):
    with pytest.raises(ValueError, match=message):
        PathPlannerParameters(**bad)
    with pytest.raises(msgspec.ValidationError, match=message):
        msgspec.convert(bad, PathPlannerParameters)


def test_unknown_parameters_and_a_bad_penalty_side_are_rejected():
    with pytest.raises(msgspec.ValidationError, match="unknown field `robot_radius`"):
        msgspec.convert({"robot_radius": 150.0}, PathPlannerParameters)
    with pytest.raises(ValueError, match="own_penalty_area_side"):
        PLANNER.plan(START, TARGET, own_penalty_area_side=2)
