"""Percept oracle: field of view, ranges, detection, noise statistics, false positives,
goal-post sides, occlusion, determinism. Outputs are relative (robot frame) only."""

from __future__ import annotations

import math

import numpy as np
import pytest

from match_runtime.field import FIELD
from match_runtime.messages import Pose2D, SceneRobot, SceneSnapshot, Vec3
from robot_agent.framework import ParameterError, load_parameters
from robot_agent.hardware.percept_oracle import PerceptOracle, PerceptOracleParameters

CERTAIN = {"detection_probability_near": 1.0, "detection_probability_far": 1.0,
           "false_positives_per_frame": 0.0}
EXACT = {**CERTAIN, "distance_sigma_mm": 0.0, "distance_sigma_fraction": 0.0,
         "bearing_sigma_rad": 0.0}


def _oracle(seed: int = 0, **blocks) -> PerceptOracle:
    overrides = {kind: blocks.get(kind, EXACT) for kind in ("ball", "goal_post", "line_crossing", "robot")}
    overrides.update({k: v for k, v in blocks.items() if k not in overrides})
    params = load_parameters(PerceptOracleParameters, overrides, "PerceptOracle")
    return PerceptOracle(params, np.random.default_rng(seed))


def _scene(pose=(0.0, 0.0, 0.0), ball=(2000.0, 0.0), head=0.0, robots=()) -> SceneSnapshot:
    return SceneSnapshot(own_pose_field=Pose2D(*pose), head_yaw_rad=head,
                         ball_field_mm=Vec3(ball[0], ball[1], 50.0),
                         robots=[SceneRobot(team, 1, Pose2D(x, y, 0.0), False)
                                 for team, x, y in robots])


def test_ball_is_relative_to_the_robot():
    oracle = _oracle()
    balls, *_ = oracle.perceive(_scene(pose=(1000.0, 500.0, math.pi / 2), ball=(1000.0, 2500.0)))
    assert len(balls.balls) == 1
    x, y = balls.balls[0].position_robot_mm
    assert x == pytest.approx(2000.0) and y == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("head, ball, seen", [
    (0.0, (2000.0, 0.0), True),
    (0.0, (2000.0, 2000.0), False),  # 45 deg off axis, half opening 30 deg
    (math.pi / 4, (2000.0, 2000.0), True),  # head turned to it
    (0.0, (2000.0, 1100.0), True),  # 28.8 deg: inside
    (0.0, (2000.0, 1200.0), False),  # 31.0 deg: outside
    (0.0, (-2000.0, 0.0), False),  # behind
])
def test_field_of_view_about_the_head_yaw(head, ball, seen):
    balls, *_ = _oracle().perceive(_scene(ball=ball, head=head))
    assert bool(balls.balls) is seen


def test_ranges_per_percept_type():
    oracle = _oracle()
    assert not oracle.perceive(_scene(ball=(5100.0, 0.0)))[0].balls  # beyond 5 m
    assert oracle.perceive(_scene(ball=(4900.0, 0.0)))[0].balls
    # Goal posts of the +x goal at 4.5 m are in range from the centre, not from -2 m.
    assert len(oracle.perceive(_scene())[1].posts) == 2
    assert not oracle.perceive(_scene(pose=(-2000.0, 0.0, 0.0)))[1].posts


def test_goal_post_sides_when_both_are_seen_else_unknown():
    posts = _oracle().perceive(_scene())[1].posts
    sides = {p.side: p.position_robot_mm for p in posts}
    assert set(sides) == {"left", "right"}
    assert sides["left"][1] > 0.0 > sides["right"][1]
    # Looking at only one post of the goal (the other is out of the field of view).
    left_post = FIELD.goal_post_centres(1)[0]
    pose = (left_post[0] - 1500.0, left_post[1] + 1000.0, -0.3)
    posts = _oracle().perceive(_scene(pose=pose))[1].posts
    assert len(posts) == 1 and posts[0].side == "unknown"


def test_line_crossings_have_their_kind():
    # From the centre looking at +y: the X of the centre circle and the T of the halfway line.
    crossings = _oracle().perceive(_scene(pose=(0.0, 0.0, math.pi / 2), ball=(0.0, -2000.0)))[2]
    kinds = sorted((round(c.position_robot_mm[0]), c.kind) for c in crossings.crossings)
    assert kinds == [(750, "X"), (3000, "T")]


def test_robots_with_team_and_ball_occlusion():
    scene = _scene(ball=(2000.0, 0.0), robots=[(2, 1000.0, 0.0), (1, 1500.0, 600.0)])
    balls, _, _, robots = _oracle().perceive(scene)
    assert not balls.balls  # the team-2 robot stands in front of it
    assert sorted((round(r.position_robot_mm[0]), r.team) for r in robots.robots) == [(1000, 2), (1500, 1)]
    balls, *_ = _oracle(ball_occlusion=False).perceive(scene)
    assert len(balls.balls) == 1


def test_noise_statistics_match_the_model_and_the_reported_covariance():
    model = {**CERTAIN, "distance_sigma_mm": 10.0, "distance_sigma_fraction": 0.05,
             "bearing_sigma_rad": 0.02}
    oracle = _oracle(ball=model)
    samples = np.array([oracle.perceive(_scene())[0].balls[0].position_robot_mm for _ in range(3000)])
    assert samples.mean(axis=0) == pytest.approx([2000.0, 0.0], abs=10.0)
    sigma_d, sigma_y = 10.0 + 0.05 * 2000.0, 2000.0 * 0.02
    assert samples[:, 0].std() == pytest.approx(sigma_d, rel=0.1)
    assert samples[:, 1].std() == pytest.approx(sigma_y, rel=0.1)
    cov = oracle.perceive(_scene())[0].balls[0].covariance_robot_mm2
    assert math.sqrt(cov[0]) == pytest.approx(sigma_d, rel=0.1)
    assert math.sqrt(cov[2]) == pytest.approx(sigma_y, rel=0.1)
    # Noise grows with distance.
    far = np.array([oracle.perceive(_scene(ball=(4000.0, 0.0)))[0].balls[0].position_robot_mm
                    for _ in range(1000)])
    assert far[:, 0].std() > 1.5 * samples[:, 0].std()


def test_detection_probability_falls_with_distance():
    model = {**EXACT, "detection_probability_near": 0.9, "detection_probability_far": 0.3}
    oracle = _oracle(ball=model)
    near = np.mean([bool(oracle.perceive(_scene(ball=(500.0, 0.0)))[0].balls) for _ in range(2000)])
    far = np.mean([bool(oracle.perceive(_scene(ball=(4500.0, 0.0)))[0].balls) for _ in range(2000)])
    assert near == pytest.approx(0.9 - 0.6 * 0.1, abs=0.04)
    assert far == pytest.approx(0.9 - 0.6 * 0.9, abs=0.04)


def test_false_positive_rate_and_placement_in_view():
    oracle = _oracle(ball={**EXACT, "false_positives_per_frame": 0.3})
    counts = []
    for _ in range(4000):
        balls = oracle.perceive(_scene(ball=(-3000.0, 0.0), head=0.5))[0].balls  # true ball behind
        counts.append(len(balls))
        for ball in balls:
            bearing = math.atan2(ball.position_robot_mm[1], ball.position_robot_mm[0])
            assert abs(bearing - 0.5) <= math.radians(30.0) + 1e-9
    assert np.mean(counts) == pytest.approx(0.3, abs=0.03)


def test_deterministic_given_the_generator():
    scene = _scene(robots=[(2, 1500.0, 400.0)])

    def run(seed):
        oracle = PerceptOracle(PerceptOracleParameters(), np.random.default_rng(seed))
        return [oracle.perceive(scene) for _ in range(50)]

    assert run(7) == run(7)  # default, noisy parameters
    assert run(7) != run(8)


def test_parameters_are_validated():
    with pytest.raises(ParameterError, match="unknown field `fov`"):
        load_parameters(PerceptOracleParameters, {"fov": 1.0}, "PerceptOracle", "robot.json")
    with pytest.raises(ParameterError, match="detection_probability_near must be within 0..1"):
        load_parameters(PerceptOracleParameters, {"ball": {"detection_probability_near": 1.5}},
                        "PerceptOracle")
    with pytest.raises(ParameterError, match="min_range_mm < max_range_mm"):
        load_parameters(PerceptOracleParameters, {"robot": {"max_range_mm": 50.0}}, "PerceptOracle")
