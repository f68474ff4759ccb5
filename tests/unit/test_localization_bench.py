"""``spl bench localization``: its metrics on synthetic series, the timings it reads, and one
short run of the bench through real lockstep matches."""

from __future__ import annotations

import math

import numpy as np
import pytest

from match_runtime import messages as m
from match_runtime.field import FIELD
from match_runtime.localization_bench import (
    MODELING_MODULES,
    BenchParameters,
    bench_localization,
    is_recovered,
    match_plan,
    modeling_frame_ms,
    percentile,
    pose_error,
    pose_near,
    random_field_pose,
    recovery_time_s,
    team_ball_errors,
    team_ball_seen,
    trial_figures,
)
from robot_agent.framework import ModuleTiming
from robot_agent.process import TimingWindow

DEG = math.pi / 180


def beliefs(ball_age_ms: int, team_ball: tuple[float, float] | None) -> m.RobotBeliefs:
    return m.RobotBeliefs(m.Pose2D(0.0, 0.0, 0.0), 1.0, None, ball_age_ms, None, "playing",
                          team_ball_field_mm=team_ball)


# --------------------------------------------------------------------------- pose error
def test_pose_error_wraps_the_heading_at_plus_minus_pi():
    distance, heading = pose_error(m.Pose2D(300.0, 400.0, math.pi - 0.05), m.Pose2D(0.0, 0.0, -math.pi + 0.05))
    assert distance == pytest.approx(500.0)
    assert heading == pytest.approx(0.1)
    assert pose_error(m.Pose2D(0, 0, -math.pi), m.Pose2D(0, 0, math.pi))[1] == pytest.approx(0.0, abs=1e-12)
    assert pose_error(m.Pose2D(0, 0, 0.0), m.Pose2D(0, 0, math.pi))[1] == pytest.approx(math.pi)


def test_recovered_means_strictly_under_both_thresholds():
    assert is_recovered(299.9, 9.9 * DEG, 300.0, 10.0)
    assert not is_recovered(300.0, 1 * DEG, 300.0, 10.0)
    assert not is_recovered(10.0, 10.0 * DEG, 300.0, 10.0)


def test_recovery_time_is_the_first_sample_under_both_thresholds_within_the_window():
    samples = [(10.0, 2000.0, 1.0), (10.5, 250.0, 30 * DEG), (11.0, 400.0, 2 * DEG),
               (12.3, 120.0, 4 * DEG), (12.4, 100.0, 1 * DEG)]
    assert recovery_time_s(samples, 10.0, 5.0, 300.0, 10.0) == pytest.approx(2.3)
    assert recovery_time_s(samples, 10.0, 2.0, 300.0, 10.0) is None  # 12.3 is past the window
    assert recovery_time_s(samples, 12.35, 5.0, 300.0, 10.0) == pytest.approx(0.05)  # before the start: ignored


def test_recovery_time_with_the_heading_error_across_plus_minus_pi():
    """A belief at +179 deg of a robot at -179 deg is 2 deg off, not 358."""
    truth = m.Pose2D(1000.0, 0.0, -179 * DEG)
    series = [(0.1 * k, *pose_error(m.Pose2D(1000.0 + 50.0, 0.0, heading), truth))
              for k, heading in enumerate((0.0, 90 * DEG, 179 * DEG))]
    assert recovery_time_s(series, 0.0, 5.0, 300.0, 10.0) == pytest.approx(0.2)


def test_percentile_and_trial_figures():
    assert percentile([], 95) is None
    assert percentile(list(range(1, 101)), 95) == pytest.approx(95.05)
    trials, recovered, fraction, p95 = trial_figures([1.0, None, 2.0, 3.0, None])
    assert (trials, recovered) == (5, 3)
    assert fraction == pytest.approx(0.6)
    assert p95 == pytest.approx(2.9)  # of the recovered trials' times
    assert trial_figures([]) == (0, 0, None, None)


# --------------------------------------------------------------------------- team ball
def test_team_ball_seen_within_the_last_half_second():
    assert team_ball_seen([beliefs(-1, None), beliefs(500, None)], 500)
    assert not team_ball_seen([beliefs(-1, None), beliefs(501, None)], 500)  # -1: never seen
    assert not team_ball_seen([], 500)


def test_team_ball_errors_sample_only_teams_that_saw_the_ball():
    ball = (1000.0, -500.0)
    sample = {
        (1, 1): beliefs(100, (1300.0, -100.0)),  # team 1 saw it: 500 mm off
        (1, 2): beliefs(-1, None),  # sampled with its team, no team ball: missing
        (1, 3): beliefs(2000, (1000.0, -500.0)),  # exact
        (2, 1): beliefs(800, (0.0, 0.0)),  # team 2 saw it too long ago: not sampled
        (2, 2): beliefs(-1, (5000.0, 0.0)),
    }
    errors, missing = team_ball_errors(sample, ball, 500)
    assert sorted(errors) == pytest.approx([0.0, 500.0])
    assert missing == 1


# --------------------------------------------------------------------------- modeling cost
def test_modeling_frame_ms_sums_the_modeling_modules_per_frame():
    windows = [
        {"SelfLocator": [1.0, 2.0], "BallModelProvider": [0.5, 0.25], "BehaviourControl": [9.0, 9.0]},
        {"SelfLocator": [3.0], "TeammateDataProvider": [0.125]},
        {"BehaviourControl": [4.0]},  # no modeling module: no frames
    ]
    assert modeling_frame_ms(windows) == pytest.approx([1.5, 2.25, 3.125])
    assert "BehaviourControl" not in MODELING_MODULES


def timing(last_ms: float, runs: int) -> ModuleTiming:
    return ModuleTiming(last_ms, last_ms, last_ms, runs)


def test_timing_window_keeps_every_run_of_a_sim_second_and_cuts_at_the_second():
    window = TimingWindow()
    finished = []
    for tick in range(0, 203):  # ticks of 10 ms; cognition every third
        runs_c = tick // 3 + 1
        timings = {"motion": {"Walk": timing(0.1 + tick / 1000, tick + 1)},
                   "cognition": {"SelfLocator": timing(float(runs_c), runs_c),
                                 "BallModelProvider": timing(0.5, runs_c)}}
        out = window.note(timings, tick * 10)
        if out is not None:
            finished.append((tick, out))
    assert [tick for tick, _ in finished] == [100, 200]
    first = finished[0][1]
    assert (first.start_ms, first.end_ms) == (0, 990)
    assert first.cycles["motion"]["Walk"].runs == 100
    assert first.cycles["motion"]["Walk"].max_ms == pytest.approx(0.199)
    assert first.cycles["cognition"]["SelfLocator"].runs == 34  # ticks 0, 3, ..., 99
    assert first.cognition_frames_ms["SelfLocator"] == pytest.approx([float(k) for k in range(1, 35)])
    second = finished[1][1]
    assert (second.start_ms, second.end_ms) == (1000, 1990)
    assert second.cognition_frames_ms["SelfLocator"][0] == pytest.approx(35.0)  # tick 102
    assert len(second.cognition_frames_ms["BallModelProvider"]) == 33
    assert modeling_frame_ms([first.cognition_frames_ms])[:2] == pytest.approx([1.5, 2.5])


# --------------------------------------------------------------------------- placements and plan
def test_random_field_poses_are_inside_the_lines_and_clear_of_others():
    rng = np.random.default_rng(3)
    avoid = [(0.0, 0.0), (2000.0, 1000.0)]
    poses = [random_field_pose(rng, avoid, 500.0) for _ in range(300)]
    assert all(abs(p.x_mm) <= FIELD.half_length_mm and abs(p.y_mm) <= FIELD.half_width_mm for p in poses)
    assert all(math.hypot(p.x_mm - ax, p.y_mm - ay) >= 500.0 for p in poses for ax, ay in avoid)
    assert all(-math.pi <= p.theta_rad < math.pi for p in poses)
    assert min(p.x_mm for p in poses) < -3500 and max(p.x_mm for p in poses) > 3500


def test_poses_near_the_ball_face_it_from_the_asked_distance():
    rng = np.random.default_rng(4)
    ball = (2500.0, 1500.0)
    for _ in range(100):
        pose = pose_near(rng, ball, (1000.0, 3000.0), [(2000.0, 0.0)], 500.0, 0.35)
        distance = math.hypot(pose.x_mm - ball[0], pose.y_mm - ball[1])
        assert 1000.0 <= distance <= 3000.0
        bearing = math.atan2(ball[1] - pose.y_mm, ball[0] - pose.x_mm)
        assert abs(math.remainder(bearing - pose.theta_rad, 2 * math.pi)) <= 0.35 + 1e-9
        assert FIELD.penalty_area_side(pose.x_mm, pose.y_mm) == 0
        assert math.hypot(pose.x_mm - 2000.0, pose.y_mm) >= 500.0


def test_trial_counts_scale_with_the_teleport_trials_and_the_plan_holds_them_all():
    params = BenchParameters.for_trials(40)
    assert (params.return_trials, params.cooperative_trials, params.symmetry_trials) == (20, 20, 20)
    assert BenchParameters.for_trials(5).symmetry_trials == 2
    for teleports in (40, 200):
        params = BenchParameters.for_trials(teleports)
        plan = match_plan(params)
        assert sum(p["trials"]["teleport"] for p in plan) == teleports
        assert sum(p["trials"]["cooperative"] for p in plan) == params.cooperative_trials
        assert all(p["duration_s"] <= 1100.0 for p in plan)
    assert len(match_plan(BenchParameters.for_trials(40))) == 1
    assert len(match_plan(BenchParameters.for_trials(200))) > 1


# --------------------------------------------------------------------------- the bench itself
@pytest.mark.scenario
@pytest.mark.timeout(600)
def test_a_short_bench_runs_every_kind_of_trial(tmp_path):
    """3v3, one trial of each kind: about 30 s of wall time on a quiet machine."""
    params = BenchParameters(players="3v3", pose_phase_s=4, team_ball_phase_s=3, teleport_trials=1,
                             return_trials=1, cooperative_trials=1, symmetry_trials=1, trials_per_team=1,
                             progress_every_s=1000.0)
    result = bench_localization(params, seed=5, run_dir=tmp_path)
    assert 12 <= result["pose_samples"] <= 24  # six robots, four seconds; fallen or penalized ones left out
    assert 0.0 <= result["pose_error_mm_mean"] <= result["pose_samples"] * 10_000
    assert len(result["pose_outliers"]) <= result["pose_samples"]
    assert all(o["error_mm"] >= 300.0 or o["error_deg"] >= 10.0 for o in result["pose_outliers"])
    assert result["team_ball_samples"] + result["team_ball_missing"] <= 18
    trials = result["trials"]
    assert {trial["kind"] for trial in trials} == {"teleport", "return", "cooperative",
                                                   "cooperative_no_messages", "symmetry"}
    for kind, prefix, suffix in (("teleport", "teleport", ""), ("return", "return", ""),
                                 ("symmetry", "symmetry", ""), ("cooperative", "cooperative", ""),
                                 ("cooperative_no_messages", "cooperative", "_no_messages")):
        counted = [t for t in trials if t["kind"] == kind and "void" not in t]
        assert result[f"{prefix}_trials{suffix}"] == len(counted) <= 1
        assert result["voided"][kind] == sum(1 for t in trials if t["kind"] == kind and "void" in t)
        assert result[f"{prefix}_recovery_s{suffix}"] == [t["recovery_s"] for t in counted]
    for trial in trials:
        assert trial["start_s"] is not None or "void" in trial
        if trial["recovery_s"] is not None:
            assert 0.0 <= trial["recovery_s"] <= 10.0
    cooperative = [t for t in trials if t["kind"].startswith("cooperative")]
    assert sorted(t["kind"] for t in cooperative) == ["cooperative", "cooperative_no_messages"]
    assert all(t["helper"] != t["robot"] and t["helper"][0] == t["robot"][0] for t in cooperative)
    sim_s = result["matches"][0]["sim_seconds"]
    assert result["timing_windows"] >= 6 * (sim_s - 2)  # every robot, every sim second
    assert 30 * result["timing_windows"] <= result["modeling_frames"] <= 35 * result["timing_windows"]
    assert result["modeling_ms_per_frame"] > 0.0 and result["modeling_ms_p99"] >= result["modeling_ms_per_frame"]
    assert "SelfLocator" in result["modeling_modules"]
    assert result["matches"][0]["seed"] == 5 and result["seed"] == 5
