"""Odometry slip of the kinematic world (world_sim.odometry_slip) and its effect in PhysicsWorld."""

from __future__ import annotations

import math

import numpy as np
import pytest

from match_runtime.messages import MotionOutput, Pose2D
from robot_agent.geometry import compose, wrap_angle
from world_sim.odometry_slip import OdometrySlip, OdometrySlipParams
from world_sim.physics import PhysicsParams, PhysicsWorld

TICK_S = 0.01
OFF = OdometrySlipParams.off()


def only(**fields) -> OdometrySlipParams:
    """Slip with every effect off but the given ones."""
    return OdometrySlipParams(**{**{name: getattr(OFF, name) for name in OFF.__struct_fields__}, **fields})


def slips(params: OdometrySlipParams, count: int, seed: int = 7) -> list[OdometrySlip]:
    return [OdometrySlip(params, seed, 1 + i % 2, 1 + i // 2) for i in range(count)]


# --------------------------------------------------------------------------- the model alone
def test_scale_errors_over_many_robots_have_the_parameters_mean_and_spread() -> None:
    params = only(x_scale_error_mean=-0.017, x_scale_error_std=0.02, y_scale_error_mean=-0.033,
                  y_scale_error_std=0.02, turn_scale_error_mean=0.08, turn_scale_error_std=0.03)
    plan = Pose2D(2.0, -1.0, 0.004)
    executed = np.array([[d.x_mm / plan.x_mm, d.y_mm / plan.y_mm, d.theta_rad / plan.theta_rad]
                         for d in (slip.perturb(plan, TICK_S) for slip in slips(params, 4000))]) - 1.0
    n = len(executed)
    for column, (mean, std) in enumerate([(-0.017, 0.02), (-0.033, 0.02), (0.08, 0.03)]):
        assert executed[:, column].mean() == pytest.approx(mean, abs=4 * std / math.sqrt(n))
        assert executed[:, column].std() == pytest.approx(std, rel=0.06)


def test_a_robot_keeps_its_scale_error_from_tick_to_tick() -> None:
    slip = OdometrySlip(only(x_scale_error_mean=0.05, x_scale_error_std=0.02), 3, 1, 1)
    ratios = {slip.perturb(Pose2D(2.0, 0.0, 0.0), TICK_S).x_mm / 2.0 for _ in range(50)}
    assert len(ratios) == 1 and ratios.pop() != 1.0


def test_step_noise_is_zero_mean_and_proportional_to_the_displacement() -> None:
    params = only(step_noise_fraction=0.1)
    for scale in (1.0, 3.0):
        plan = Pose2D(3.0 * scale, 4.0 * scale, 0.02 * scale)  # 5 mm per tick times scale
        slip = OdometrySlip(params, 11, 2, 4)
        residuals = np.array([[d.x_mm - plan.x_mm, d.y_mm - plan.y_mm, wrap_angle(d.theta_rad - plan.theta_rad)]
                              for d in (slip.perturb(plan, TICK_S) for _ in range(20000))])
        stds = np.array([0.5, 0.5, 0.002]) * scale  # 10 % of the length on x and y, of the turn
        assert residuals.mean(axis=0) == pytest.approx([0.0, 0.0, 0.0], abs=float(4 * stds.max() / math.sqrt(20000)))
        assert residuals.std(axis=0) == pytest.approx(stds, rel=0.03)


def test_noise_floor_acts_on_any_motion_however_small() -> None:
    slip = OdometrySlip(only(noise_floor_mm_per_sqrt_s=2.0, noise_floor_rad_per_sqrt_s=0.01), 5, 1, 3)
    plan = Pose2D(1e-6, 0.0, 0.0)
    executed = np.array([[d.x_mm, d.y_mm, d.theta_rad] for d in (slip.perturb(plan, TICK_S) for _ in range(20000))])
    assert executed.std(axis=0) == pytest.approx([0.2, 0.2, 0.001], rel=0.03)  # floor * sqrt(tick)


def test_heading_drift_grows_like_an_ornstein_uhlenbeck_yaw_rate() -> None:
    """Var of the integrated drift: 2 s^2 tau^2 (T / tau - 1 + exp(-T / tau))."""
    sigma, tau, tick_s = 0.002, 10.0, 0.1
    robots = slips(only(heading_drift_std_radps=sigma, heading_drift_time_constant_s=tau), 600)
    heading = np.zeros(len(robots))
    plan = Pose2D(20.0, 0.0, 0.0)  # walking straight: the plan never turns
    stds = {}
    for tick in range(1, 601):
        heading = np.array([wrap_angle(h + slip.perturb(plan, tick_s).theta_rad) for h, slip in zip(heading, robots)])
        if tick in (20, 100, 600):
            stds[tick * tick_s] = heading.std()
    for duration_s, std in stds.items():
        expected = sigma * tau * math.sqrt(2 * (duration_s / tau - 1 + math.exp(-duration_s / tau)))
        assert std == pytest.approx(expected, rel=0.12)
    assert stds[2.0] < stds[10.0] < stds[60.0]


def test_standing_robot_does_not_slip_or_drift() -> None:
    params = OdometrySlipParams()
    standing, walking = OdometrySlip(params, 9, 1, 2), OdometrySlip(params, 9, 1, 2)
    zero = Pose2D(0.0, 0.0, 0.0)
    plan = Pose2D(2.0, 0.5, 0.003)
    for _ in range(200):
        assert standing.perturb(zero, TICK_S) == zero
    # the ticks stood advanced nothing: the walk goes on as if they had not been
    assert [standing.perturb(plan, TICK_S) for _ in range(100)] == [walking.perturb(plan, TICK_S) for _ in range(100)]


def test_all_zero_parameters_give_the_exact_plan() -> None:
    rng = np.random.default_rng(0)
    slip = OdometrySlip(OFF, 4, 2, 5)
    for x, y, theta in rng.normal(0.0, [3.0, 2.0, 0.01], size=(500, 3)):
        plan = Pose2D(float(x), float(y), float(theta))
        assert slip.perturb(plan, TICK_S) == plan


def test_slip_is_determined_by_seed_team_and_player() -> None:
    params = OdometrySlipParams()
    plan = Pose2D(2.0, 0.0, 0.002)

    def run(seed: int, team: int, player: int) -> list[Pose2D]:
        slip = OdometrySlip(params, seed, team, player)
        return [slip.perturb(plan, TICK_S) for _ in range(20)]

    assert run(1, 1, 2) == run(1, 1, 2)
    assert run(1, 1, 2) != run(2, 1, 2)
    assert run(1, 1, 2) != run(1, 2, 1)


def test_turn_scale_applies_to_both_directions_and_is_not_wrapped() -> None:
    """A tick's turn is a rotation, not a heading: scaled as it is."""
    slip = OdometrySlip(only(turn_scale_error_mean=0.08), 1, 1, 1)
    for turn in (0.01, -0.01, 3.0, -3.0):
        assert slip.perturb(Pose2D(0.0, 0.0, turn), TICK_S).theta_rad == pytest.approx(1.08 * turn)


@pytest.mark.parametrize("field, value, message", [
    ("x_scale_error_std", -0.1, "odometry_slip.x_scale_error_std: -0.1 must be >= 0"),
    ("turn_scale_error_mean", -1.0, "odometry_slip.turn_scale_error_mean: -1.0 must be > -1"),
    ("heading_drift_time_constant_s", 0.0, "odometry_slip.heading_drift_time_constant_s: 0.0 must be > 0"),
    ("step_noise_fraction", math.nan, "odometry_slip.step_noise_fraction: nan must be finite"),
])
def test_invalid_parameters_are_refused_naming_the_key(field: str, value: float, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        OdometrySlipParams(**{field: value})


# --------------------------------------------------------------------------- in the kinematic world
def walk_world(robots: list[tuple[int, int]], slip: OdometrySlipParams, starts: list[Pose2D],
               plan: Pose2D, ticks: int, seed: int = 3) -> tuple[PhysicsWorld, dict]:
    """Robots walking ``plan`` per tick from ``starts``; returns the world and each planned pose."""
    world = PhysicsWorld(robots, PhysicsParams(odometry_slip=slip), seed=seed)
    odometry = dict(zip(robots, starts))
    for key, start in odometry.items():
        world.set_robot_pose(*key, start)
    for _ in range(ticks):
        for key in robots:
            world.command_motion(*key, MotionOutput(plan, None, 0.0))
            odometry[key] = compose(odometry[key], plan)
        world.step(TICK_S)
    for _ in range(5):
        world.step(TICK_S)  # no command: the robots stand
    return world, odometry


def test_a_planned_metre_is_off_with_the_slip_and_exact_without() -> None:
    start, plan = Pose2D(-2000.0, 0.0, 0.0), Pose2D(2.0, 0.0, 0.0)  # 0.2 m/s for 5 s
    exact, _ = walk_world([(1, 1)], OFF, [start], plan, 500)
    truth = exact.robot_pose(1, 1)
    assert (truth.x_mm, truth.y_mm, truth.theta_rad) == pytest.approx((-1000.0, 0.0, 0.0), abs=1e-6)
    slipping, _ = walk_world([(1, 1)], OdometrySlipParams(), [start], plan, 500)
    truth = slipping.robot_pose(1, 1)
    assert math.hypot(truth.x_mm + 1000.0, truth.y_mm) > 10.0
    assert truth.theta_rad != 0.0


def test_slip_in_the_world_does_not_depend_on_robot_order() -> None:
    robots = [(1, 1), (2, 3)]
    starts = [Pose2D(-3000.0, -2000.0, 0.0), Pose2D(1000.0, 2000.0, 1.0)]
    plan = Pose2D(2.0, 0.5, 0.004)
    forward, _ = walk_world(robots, OdometrySlipParams(), starts, plan, 300)
    backward, _ = walk_world(robots[::-1], OdometrySlipParams(), starts[::-1], plan, 300)
    for key in robots:
        assert forward.robot_pose(*key) == backward.robot_pose(*key)


def test_heading_residual_against_the_plan_wraps_at_pi() -> None:
    """Turning across +pi (left) and -pi (right): truth and plan differ by the 8 % over-turn,
    not by a turn of 2 pi."""
    robots = [(1, 1), (1, 2)]
    starts = [Pose2D(-2000.0, 0.0, math.pi - 0.05), Pose2D(2000.0, 0.0, -math.pi + 0.05)]
    slip = only(turn_scale_error_mean=0.08)
    for key, start, turn in zip(robots, starts, (0.005, -0.005)):
        world, odometry = walk_world([key], slip, [start], Pose2D(0.0, 0.0, turn), 100)
        truth, planned = world.robot_pose(*key), odometry[key]
        assert math.copysign(1.0, truth.theta_rad) != math.copysign(1.0, start.theta_rad)  # crossed pi
        residual = wrap_angle(truth.theta_rad - planned.theta_rad)
        assert -math.pi <= residual < math.pi
        assert residual == pytest.approx(0.08 * 100 * turn, abs=0.005)
