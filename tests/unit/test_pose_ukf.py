"""The pose UKF against hand computations, and the angle wrap at +-pi in every step."""

from __future__ import annotations

import math

import numpy as np
import pytest

from match_runtime.field import FIELD
from robot_agent.modules.cognition import pose_ukf
from robot_agent.modules.cognition.field_model import FieldModel
from robot_agent.modules.cognition.pose_templates import (
    CircleFeature,
    PointFeature,
    PoseTemplateGenerator,
    PoseTemplateParameters,
)

W = pose_ukf.SigmaWeights.merwe()


def test_merwe_weights_sum_to_one_and_spread():
    assert W.mean.sum() == pytest.approx(1.0)
    assert W.spread == pytest.approx(math.sqrt(3.0))
    assert W.covariance[0] == pytest.approx(2.0)


def test_prediction_of_a_forward_step_with_heading_uncertainty():
    """Sigma points at theta +- sqrt(3) sigma: var(y) = d^2 sin^2(sqrt(3) sigma) / 3 exactly."""
    sigma, d = 0.1, 1000.0
    x = np.array([[0.0, 0.0, 0.0]])
    P = np.diag([1e-6, 1e-6, sigma ** 2])[None]
    mean, cov = pose_ukf.predict(x, P, np.array([d, 0.0, 0.0]), np.zeros((3, 3)), W)
    k = math.sqrt(3.0) * sigma
    assert mean[0, 0] == pytest.approx(d * (4 * 1 / 6 + 2 / 6 * math.cos(k)))
    assert mean[0, 1] == pytest.approx(0.0, abs=1e-9)
    assert cov[0, 1, 1] == pytest.approx(d * d * math.sin(k) ** 2 / 3.0, rel=1e-6)
    assert cov[0, 2, 2] == pytest.approx(sigma ** 2)


def test_prediction_turning_through_pi_wraps_and_keeps_the_covariance():
    x = np.array([[100.0, 0.0, math.pi - 0.05]])
    P = np.diag([100.0, 100.0, 0.01])[None]
    mean, cov = pose_ukf.predict(x, P, np.array([0.0, 0.0, 0.1]), np.zeros((3, 3)), W)
    assert mean[0, 2] == pytest.approx(-math.pi + 0.05)
    assert cov[0, 2, 2] == pytest.approx(0.01)  # not inflated by a 2 pi jump


def test_circular_mean_at_the_wrap():
    sigmas = np.array([[0.0, 0.0, math.pi - 0.01]] * 4 + [[0.0, 0.0, -math.pi + 0.01]] * 3)
    mean = pose_ukf.state_mean(sigmas, np.full(7, 1 / 7))
    assert abs(abs(mean[2]) - math.pi) < 0.01


def test_update_with_a_landmark_matches_the_linear_kalman_filter():
    """Heading known: a point landmark is a linear measurement of the position."""
    landmark = np.array([1000.0, 0.0])
    x = np.array([0.0, 0.0, 0.0])
    P = np.diag([100.0 ** 2, 100.0 ** 2, 1e-12])
    R = np.diag([100.0 ** 2, 100.0 ** 2])

    def observe(sigmas):
        return np.stack([landmark[0] - sigmas[:, 0], landmark[1] - sigmas[:, 1]], axis=1)

    result = pose_ukf.update(x, P, np.array([900.0, 50.0]), R, np.zeros(2), observe, W)
    assert result.x[:2] == pytest.approx([50.0, -25.0], abs=1e-6)  # half way to (100, -50)
    assert result.P[0, 0] == pytest.approx(100.0 ** 2 / 2)
    assert result.mahalanobis2 == pytest.approx((100 ** 2 + 50 ** 2) / (2 * 100 ** 2))


def test_update_of_a_periodic_measurement_across_its_wrap():
    """An orientation modulo pi seen at +pi/2 - 0.01 while predicted at -pi/2 + 0.01: the
    residual is -0.02, not pi - 0.02."""
    x = np.array([0.0, 0.0, 0.0])
    P = np.diag([1.0, 1.0, 0.05 ** 2])

    def observe(sigmas):
        return pose_ukf.wrap(-math.pi / 2 + 0.01 - sigmas[:, 2:3], math.pi)

    result = pose_ukf.update(x, P, np.array([math.pi / 2 - 0.01]), np.array([[0.05 ** 2]]),
                             np.array([math.pi]), observe, W)
    # z = -pi/2 + 0.01 - theta  ==> theta = -pi/2 + 0.01 - z = 0.02 (mod pi); half way: 0.01
    assert result.x[2] == pytest.approx(0.01, abs=1e-3)
    assert result.mahalanobis2 < 1.0


def test_wrap_bounds():
    values = pose_ukf.wrap(np.array([math.pi, -math.pi, 3 * math.pi, 0.0]))
    assert np.all(values >= -math.pi) and np.all(values < math.pi)
    assert pose_ukf.wrap(np.array([math.pi / 2]), math.pi)[0] == pytest.approx(-math.pi / 2)


def _robot_frame(pose, point):
    c, s = math.cos(pose[2]), math.sin(pose[2])
    dx, dy = point[0] - pose[0], point[1] - pose[1]
    return (c * dx + s * dy, -s * dx + c * dy)


def test_templates_from_two_crossings_give_the_pose_and_its_twin():
    model = FieldModel(FIELD)
    generator = PoseTemplateGenerator(PoseTemplateParameters(), model)
    truth = (3000.0, 1200.0, -2.8)
    seen = [PointFeature("L", _robot_frame(truth, (3900.0, 1100.0))),  # goal area corner
            PointFeature("T", _robot_frame(truth, (4500.0, 2000.0)))]  # penalty area T
    candidates = generator.candidates(seen, [], [])
    poses = np.array([c.pose for c in candidates])
    twin = (-truth[0], -truth[1], truth[2] + math.pi)
    for target in (truth, twin):
        error = np.hypot(poses[:, 0] - target[0], poses[:, 1] - target[1])
        turn = np.abs(pose_ukf.wrap(poses[:, 2] - target[2]))
        assert np.any((error < 1.0) & (turn < 1e-6))
    assert candidates[0].support == candidates[1].support


def test_templates_from_the_centre_circle_with_its_orientation():
    model = FieldModel(FIELD)
    generator = PoseTemplateGenerator(PoseTemplateParameters(), model)
    truth = (-800.0, 400.0, 2.0)
    centre = _robot_frame(truth, (0.0, 0.0))
    orientation = pose_ukf.wrap(np.array([math.pi / 2 - truth[2]]), math.pi)[0]
    candidates = generator.candidates([], [], [CircleFeature(centre, float(orientation))])
    poses = np.array([c.pose for c in candidates])
    assert len(poses) == 2
    assert np.min(np.hypot(poses[:, 0] - truth[0], poses[:, 1] - truth[1])) < 1e-6


def test_repeated_sightings_are_one_feature_and_gating_rejects_wrong_distances():
    model = FieldModel(FIELD)
    generator = PoseTemplateGenerator(PoseTemplateParameters(), model)
    # Two X crossings are 1500 mm apart on the field; seen 2500 mm apart they match nothing.
    seen = [PointFeature("X", (1000.0, 1250.0)), PointFeature("X", (1010.0, 1240.0)),
            PointFeature("X", (1000.0, -1250.0))]
    assert generator.candidates(seen, [], []) == []
