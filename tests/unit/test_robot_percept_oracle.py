"""Percept oracle: field of view, ranges, detection, noise statistics, false positives,
goal-post sides, occlusion, field lines clipped to the view, centre circle and its
orientation, penalty mark, field features switched off, determinism. Outputs are
relative (robot frame) only."""

from __future__ import annotations

import math

import numpy as np
import pytest

from match_runtime.field import FIELD
from match_runtime.messages import Pose2D, SceneRobot, SceneSnapshot, Vec3
from robot_agent.framework import ParameterError, load_parameters
from robot_agent.geometry import wrap_angle
from robot_agent.hardware.percept_oracle import PerceptOracle, PerceptOracleParameters
from robot_agent.representations import (
    BallPercepts,
    CenterCirclePercepts,
    FieldLinePercepts,
    GoalPostPercepts,
    LineCrossingPercepts,
    PenaltyMarkPercepts,
    RobotPercepts,
)

CERTAIN = {"detection_probability_near": 1.0, "detection_probability_far": 1.0,
           "false_positives_per_frame": 0.0}
EXACT = {**CERTAIN, "distance_sigma_mm": 0.0, "distance_sigma_fraction": 0.0,
         "bearing_sigma_rad": 0.0}
EXACT_LINES = {**CERTAIN, "perpendicular_sigma_mm": 0.0, "perpendicular_sigma_fraction": 0.0,
               "along_sigma_mm": 0.0, "along_sigma_fraction": 0.0}
POINT_TYPES = ("ball", "goal_post", "line_crossing", "robot", "center_circle", "penalty_mark")
HALF_FOV = math.radians(30.0)
RADIUS = FIELD.centre_circle_diameter_mm / 2.0


def _oracle(seed: int = 0, **blocks) -> PerceptOracle:
    overrides = {kind: blocks.get(kind, EXACT) for kind in POINT_TYPES}
    overrides["field_line"] = blocks.get("field_line", EXACT_LINES)
    overrides["center_circle_orientation_sigma_rad"] = blocks.get(
        "center_circle_orientation_sigma_rad", 0.0)
    overrides.update({k: v for k, v in blocks.items() if k not in overrides})
    params = load_parameters(PerceptOracleParameters, overrides, "PerceptOracle")
    return PerceptOracle(params, np.random.default_rng(seed))


def _scene(pose=(0.0, 0.0, 0.0), ball=(2000.0, 0.0), head=0.0, robots=(),
           field_features=True) -> SceneSnapshot:
    return SceneSnapshot(own_pose_field=Pose2D(*pose), head_yaw_rad=head,
                         ball_field_mm=Vec3(ball[0], ball[1], 50.0),
                         robots=[SceneRobot(team, 1, Pose2D(x, y, 0.0), False)
                                 for team, x, y in robots],
                         field_features_visible=field_features)


def _percepts(oracle: PerceptOracle, scene: SceneSnapshot) -> dict:
    return {type(p): p for p in oracle.perceive(scene)}


def _ends(lines: FieldLinePercepts) -> np.ndarray:
    """(N, 4): each segment as x0, y0, x1, y1, its ends ordered by y then x, rows sorted."""
    rows = sorted(tuple(c for end in sorted([line.start_robot_mm, line.end_robot_mm],
                                            key=lambda p: (p[1], p[0])) for c in end)
                  for line in lines.lines)
    return np.array(rows, dtype=float).reshape(-1, 4)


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
    balls, _, _, robots, *_ = _oracle().perceive(scene)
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


# --------------------------------------------------------------------------- field lines
TAN_HALF_FOV = math.tan(HALF_FOV)


def test_field_lines_are_clipped_to_the_view_wedge_and_the_range_disc():
    # From (-2000, 0) facing +x: the halfway line 2 m ahead, cut by the 60 deg wedge; the
    # +x penalty area's front line 4.85 m ahead, cut by the 5 m range disc.
    lines = _percepts(_oracle(), _scene(pose=(-2000.0, 0.0, 0.0)))[FieldLinePercepts]
    wedge_y = 2000.0 * TAN_HALF_FOV
    disc_y = math.sqrt(5000.0 ** 2 - 4850.0 ** 2)
    assert _ends(lines) == pytest.approx(np.array([(2000.0, -wedge_y, 2000.0, wedge_y),
                                                   (4850.0, -disc_y, 4850.0, disc_y)]))


def test_field_line_near_range_and_a_line_split_by_it():
    # Standing on the halfway line, looking along it (+y): it is seen from 300 mm (the near
    # edge of the range band) to its end at the touchline, which is cut by the wedge.
    pose = (0.0, -1000.0, math.pi / 2)
    lines = _percepts(_oracle(), _scene(pose=pose))[FieldLinePercepts]
    wedge_y = 4000.0 * TAN_HALF_FOV
    assert _ends(lines) == pytest.approx(np.array([(300.0, 0.0, 4000.0, 0.0),
                                                   (4000.0, -wedge_y, 4000.0, wedge_y)]))
    # All round: the line through the robot is two pieces, each outside the 300 mm disc.
    lines = _percepts(_oracle(horizontal_fov_rad=2.0 * math.pi), _scene(pose=pose))[FieldLinePercepts]
    ends = _ends(lines)
    on_halfway = ends[(np.abs(ends[:, 1]) < 1e-6) & (np.abs(ends[:, 3]) < 1e-6)]
    assert on_halfway == pytest.approx(np.array([(-2000.0, 0.0, -300.0, 0.0),
                                                 (300.0, 0.0, 4000.0, 0.0)]))


def test_a_line_behind_the_robot_is_not_seen_until_the_head_turns_to_it():
    # Facing -x from (-2000, 0): the halfway line lies 2 m behind.
    lines = _percepts(_oracle(), _scene(pose=(-2000.0, 0.0, math.pi)))[FieldLinePercepts]
    ends = _ends(lines)
    assert len(ends) and np.all(ends[:, [0, 2]] > 0.0)
    lines = _percepts(_oracle(), _scene(pose=(-2000.0, 0.0, math.pi), head=math.pi))[FieldLinePercepts]
    wedge_y = 2000.0 * TAN_HALF_FOV
    assert any(np.allclose(row, (-2000.0, -wedge_y, -2000.0, wedge_y)) for row in _ends(lines))


def test_short_visible_pieces_are_not_seen():
    # The halfway line 2 m ahead shows 2309 mm in the wedge: not seen above that length.
    oracle = _oracle(field_line={**EXACT_LINES, "min_visible_length_mm": 2400.0,
                                 "false_positive_max_length_mm": 2400.0})
    lines = _percepts(oracle, _scene(pose=(-2000.0, 0.0, 0.0)))[FieldLinePercepts]
    assert len(_ends(lines)) == 1 and _ends(lines)[0, 0] == pytest.approx(4850.0)


def test_field_line_noise_along_and_across_matches_the_documented_model():
    model = {"detection_probability_near": 1.0, "detection_probability_far": 1.0,
             "false_positives_per_frame": 0.0}  # the default noise
    oracle = _oracle(field_line=model)
    rows = [_ends(_percepts(oracle, _scene(pose=(-2000.0, 0.0, 0.0)))[FieldLinePercepts])
            for _ in range(3000)]
    ends = np.array([r[r[:, 0] < 3500.0][0] for r in rows]).reshape(-1, 2, 2)  # (N, end, xy)
    distance = 2000.0 / math.cos(HALF_FOV)
    across, along = 10.0 + 0.015 * distance, 40.0 + 0.03 * distance  # the docstring's model
    for end, y in ((0, -2000.0 * TAN_HALF_FOV), (1, 2000.0 * TAN_HALF_FOV)):
        assert ends[:, end, 0].mean() == pytest.approx(2000.0, abs=5.0)
        assert ends[:, end, 1].mean() == pytest.approx(y, abs=10.0)
        assert ends[:, end, 0].std() == pytest.approx(across, rel=0.1)  # the line runs along y
        assert ends[:, end, 1].std() == pytest.approx(along, rel=0.1)


def test_field_line_detection_falls_with_the_distance_of_the_nearest_point():
    oracle = _oracle(field_line={**EXACT_LINES, "detection_probability_near": 0.9,
                                 "detection_probability_far": 0.3})
    seen = np.array([[np.any(np.abs(_ends(_percepts(oracle, _scene(pose=(-2000.0, 0.0, 0.0)))
                                         [FieldLinePercepts])[:, 0] - x) < 1.0)
                      for x in (2000.0, 4850.0)] for _ in range(2000)])
    near, far = seen.mean(axis=0)
    assert near == pytest.approx(0.9 - 0.6 * (2000.0 - 300.0) / 4700.0, abs=0.04)
    assert far == pytest.approx(0.9 - 0.6 * (4850.0 - 300.0) / 4700.0, abs=0.04)


def test_false_field_lines_lie_in_view_with_their_lengths():
    # No real line within 0.1 .. 0.4 m of (-2000, 0): every segment is a false positive.
    oracle = _oracle(field_line={**EXACT_LINES, "false_positives_per_frame": 0.3,
                                 "min_range_mm": 100.0, "max_range_mm": 400.0})
    counts = []
    for _ in range(4000):
        lines = _percepts(oracle, _scene(pose=(-2000.0, 0.0, 0.0), head=0.5))[FieldLinePercepts]
        counts.append(len(lines.lines))
        for line in lines.lines:
            start, end = np.array(line.start_robot_mm), np.array(line.end_robot_mm)
            middle = (start + end) / 2.0
            assert abs(math.atan2(middle[1], middle[0]) - 0.5) <= HALF_FOV + 1e-9
            assert 100.0 <= math.hypot(*middle) <= 400.0
            assert 300.0 <= math.hypot(*(end - start)) <= 1000.0
    assert np.mean(counts) == pytest.approx(0.3, abs=0.03)


# --------------------------------------------------------------------------- centre circle
def test_center_circle_with_the_halfway_line_orientation():
    circle = _percepts(_oracle(), _scene(pose=(-2000.0, 0.0, 0.0)))[CenterCirclePercepts].circle
    assert circle.position_robot_mm == pytest.approx((2000.0, 0.0), abs=1e-9)
    assert circle.orientation_robot_rad == pytest.approx(-math.pi / 2)  # pi/2 modulo pi
    # Turned by 0.3 rad, the head looking back at the circle: the line turns the other way.
    for theta, expected in ((0.3, math.pi / 2 - 0.3), (-0.3, 0.3 - math.pi / 2)):
        scene = _scene(pose=(-2000.0, 0.0, theta), head=-theta)
        circle = _percepts(_oracle(), scene)[CenterCirclePercepts].circle
        assert circle.orientation_robot_rad == pytest.approx(expected)


def test_center_circle_without_orientation_when_the_halfway_line_is_not_seen():
    # Lines are seen up to 1.5 m only: the circle 2 m away is, its diameter is not.
    oracle = _oracle(field_line={**EXACT_LINES, "max_range_mm": 1500.0})
    circle = _percepts(oracle, _scene(pose=(-2000.0, 0.0, 0.0)))[CenterCirclePercepts].circle
    assert circle is not None and circle.orientation_robot_rad is None


def test_center_circle_needs_enough_of_its_rim_in_view():
    # The rim spans +-22 deg from (-2000, 0); a head at 0.5 rad sees about half of it, one
    # at 0.85 rad only the last few degrees.
    assert _percepts(_oracle(), _scene(pose=(-2000.0, 0.0, 0.0), head=0.5))[
        CenterCirclePercepts].circle is not None
    assert _percepts(_oracle(), _scene(pose=(-2000.0, 0.0, 0.0), head=0.85))[
        CenterCirclePercepts].circle is None
    # Beyond the circle model's range band (rim more than 5 m away): not seen.
    assert _percepts(_oracle(), _scene(pose=(-6000.0, 0.0, 0.0)))[CenterCirclePercepts].circle is None


def test_center_circle_orientation_wraps_modulo_pi_around_the_half_turn():
    # The true orientation pi/2 sits on the wrap: noisy values land on both ends of
    # [-pi/2, pi/2); their residual modulo pi is centred with the model's sigma.
    oracle = _oracle(center_circle_orientation_sigma_rad=0.05)
    values = np.array([_percepts(oracle, _scene(pose=(-2000.0, 0.0, 0.0)))[
        CenterCirclePercepts].circle.orientation_robot_rad for _ in range(2000)])
    assert np.all((values >= -math.pi / 2) & (values < math.pi / 2))
    assert (values > 1.0).any() and (values < -1.0).any()
    residual = np.array([wrap_angle(2.0 * (v - math.pi / 2)) / 2.0 for v in values])
    assert abs(residual.mean()) < 0.005
    assert residual.std() == pytest.approx(0.05, rel=0.1)


def test_center_circle_noise_and_its_covariance():
    oracle = _oracle(center_circle={**EXACT, "distance_sigma_mm": 15.0,
                                    "distance_sigma_fraction": 0.03, "bearing_sigma_rad": 0.015})
    circles = [_percepts(oracle, _scene(pose=(-2000.0, 0.0, 0.0)))[CenterCirclePercepts].circle
               for _ in range(2000)]
    positions = np.array([c.position_robot_mm for c in circles])
    sigma_d, sigma_y = 15.0 + 0.03 * 2000.0, 2000.0 * 0.015
    assert positions[:, 0].std() == pytest.approx(sigma_d, rel=0.1)
    assert positions[:, 1].std() == pytest.approx(sigma_y, rel=0.1)
    xx, _, yy = circles[0].covariance_robot_mm2
    assert math.sqrt(xx) == pytest.approx(sigma_d, rel=0.1)
    assert math.sqrt(yy) == pytest.approx(sigma_y, rel=0.15)


# --------------------------------------------------------------------------- penalty mark
def test_penalty_mark_in_range_and_the_nearer_of_two():
    mark = _percepts(_oracle(), _scene(pose=(2000.0, 0.0, 0.0)))[PenaltyMarkPercepts].mark
    assert mark.position_robot_mm == pytest.approx((FIELD.penalty_mark(1)[0] - 2000.0, 0.0))
    # 4.2 m away: beyond the 3 m the vision reaches.
    assert _percepts(_oracle(), _scene(pose=(-1000.0, 0.0, 0.0)))[PenaltyMarkPercepts].mark is None
    # Both marks in view and in range: the nearer one (2.2 m ahead, the other 4.2 m behind).
    oracle = _oracle(horizontal_fov_rad=2.0 * math.pi,
                     penalty_mark={**EXACT, "min_range_mm": 300.0, "max_range_mm": 8000.0})
    mark = _percepts(oracle, _scene(pose=(1000.0, 0.0, 0.0)))[PenaltyMarkPercepts].mark
    assert mark.position_robot_mm == pytest.approx((2200.0, 0.0))


# --------------------------------------------------------------------------- switched off
def test_field_features_switched_off_leave_only_the_ball_and_robots():
    oracle = _oracle(horizontal_fov_rad=2.0 * math.pi)
    scene = dict(pose=(1000.0, 0.0, 0.0), ball=(2000.0, 0.0), robots=[(2, 0.0, 1500.0)])
    on = _percepts(oracle, _scene(**scene))
    assert on[GoalPostPercepts].posts and on[LineCrossingPercepts].crossings
    assert on[FieldLinePercepts].lines and on[CenterCirclePercepts].circle is not None
    assert on[PenaltyMarkPercepts].mark is not None
    off = _percepts(oracle, _scene(**scene, field_features=False))
    assert off == {**{kind: kind() for kind in PerceptOracle.PROVIDES},
                   BallPercepts: on[BallPercepts], RobotPercepts: on[RobotPercepts]}
    assert len(off[BallPercepts].balls) == 1 and len(off[RobotPercepts].robots) == 1


def test_deterministic_given_the_generator():
    scene = _scene(pose=(-2000.0, 0.0, 0.0), robots=[(2, -500.0, 400.0)])

    def run(seed):
        oracle = PerceptOracle(PerceptOracleParameters(), np.random.default_rng(seed))
        return [oracle.perceive(scene) for _ in range(50)]

    first = run(7)
    assert first == run(7)  # default, noisy parameters
    assert first != run(8)
    by_type = [{type(p): p for p in frame} for frame in first]
    assert any(frame[FieldLinePercepts].lines for frame in by_type)  # the new draws are in it
    assert any(frame[CenterCirclePercepts].circle is not None for frame in by_type)


def test_parameters_are_validated():
    with pytest.raises(ParameterError, match="unknown field `fov`"):
        load_parameters(PerceptOracleParameters, {"fov": 1.0}, "PerceptOracle", "robot.json")
    with pytest.raises(ParameterError, match="detection_probability_near must be within 0..1"):
        load_parameters(PerceptOracleParameters, {"ball": {"detection_probability_near": 1.5}},
                        "PerceptOracle")
    with pytest.raises(ParameterError, match="min_range_mm < max_range_mm"):
        load_parameters(PerceptOracleParameters, {"robot": {"max_range_mm": 50.0}}, "PerceptOracle")
    with pytest.raises(ParameterError, match="min_range_mm < max_range_mm"):
        load_parameters(PerceptOracleParameters, {"field_line": {"max_range_mm": 100.0}},
                        "PerceptOracle")
    with pytest.raises(ParameterError, match="along_sigma_mm must be >= 0"):
        load_parameters(PerceptOracleParameters, {"field_line": {"along_sigma_mm": -1.0}},
                        "PerceptOracle")
    with pytest.raises(ParameterError, match="false_positive_max_length_mm must be >="):
        load_parameters(PerceptOracleParameters,
                        {"field_line": {"false_positive_max_length_mm": 100.0}}, "PerceptOracle")
    with pytest.raises(ParameterError, match="unknown field `sigma_mm`"):
        load_parameters(PerceptOracleParameters, {"field_line": {"sigma_mm": 1.0}},
                        "PerceptOracle")
    with pytest.raises(ParameterError, match="center_circle_min_visible_fraction"):
        load_parameters(PerceptOracleParameters, {"center_circle_min_visible_fraction": 0.0},
                        "PerceptOracle")
    with pytest.raises(ParameterError, match="center_circle_orientation_sigma_rad"):
        load_parameters(PerceptOracleParameters, {"center_circle_orientation_sigma_rad": -0.1},
                        "PerceptOracle")
