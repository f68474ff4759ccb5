"""Localization in a running lockstep match, as `spl bench localization` measures it with
fewer trials: a robot teleported to a random pose, a robot returning from a penalty, a
ball-only robot by the ball with and without team messages, and a mirrored belief.

One 3v3 match (seed fixed, so the outcome is the same on every run) serves every test."""

import pytest

from match_runtime.localization_bench import BenchParameters, bench_localization

pytestmark = pytest.mark.scenario

PARAMETERS = BenchParameters(players="3v3", pose_phase_s=20.0, team_ball_phase_s=0.0,
                             teleport_trials=6, return_trials=3, cooperative_trials=8,
                             symmetry_trials=6, trials_per_team=1)


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    return bench_localization(PARAMETERS, seed=3, run_dir=tmp_path_factory.mktemp("localization"))


def _counted(figures, kind: str) -> list[dict]:
    trials = [t for t in figures["trials"] if t["kind"] == kind and "void" not in t]
    assert trials, f"no {kind} trial ran"
    return trials


def _recovered(trials: list[dict]) -> int:
    return sum(t["recovery_s"] is not None for t in trials)


def test_the_pose_is_kept_in_undisturbed_play(figures):
    assert figures["pose_samples"] > 0
    assert figures["pose_error_mm_mean"] < 150.0 and figures["pose_error_deg_mean"] < 6.0


def test_a_teleported_robot_finds_itself(figures):
    trials = _counted(figures, "teleport")
    assert _recovered(trials) >= len(trials) / 2
    assert all(t["first_error_mm"] > 300.0 or t["first_error_deg"] > 10.0 for t in trials)


def test_a_robot_returning_from_a_penalty_knows_where_it_is(figures):
    trials = _counted(figures, "return")
    assert _recovered(trials) >= len(trials) - 1


def test_a_ball_only_robot_recovers_through_its_teammates_and_not_without_them(figures):
    talking = _counted(figures, "cooperative")
    silent = _counted(figures, "cooperative_no_messages")
    assert _recovered(talking) / len(talking) > _recovered(silent) / len(silent)


def test_a_mirrored_belief_is_corrected(figures):
    trials = _counted(figures, "symmetry")
    assert all(t["first_error_mm"] > 300.0 for t in trials)  # the belief was mirrored
    assert _recovered(trials) >= 1
