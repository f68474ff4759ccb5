"""Key-space security: rogue OS processes publishing as another robot, another team or the
game controller have no effect on a match, and their attempts are counted and logged."""

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from match_runtime.security import robot_user

pytestmark = pytest.mark.scenario

ROGUE = Path(__file__).with_name("rogue_process.py")
FAKE_SCORE = (7, 9)
TICKS = 240
CHUNK = 20


def start_rogue(match, *args: str, seconds: float = 4.0) -> subprocess.Popen:
    tick = match.truth().tick
    process = subprocess.Popen(
        [sys.executable, str(ROGUE), "--match", match.config.match_id, "--connect", match.supervisor.endpoint,
         "--tick", str(tick), "--seconds", str(seconds), *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return process


def wait_ready(rogue: subprocess.Popen) -> dict:
    """The rogue's first line: ready (connected, publishing) or its final report (refused)."""
    line = json.loads(rogue.stdout.readline() or "{}")
    return line


def report_of(rogue: subprocess.Popen) -> dict:
    out, err = rogue.communicate(timeout=60)
    lines = [line for line in out.splitlines() if line.strip()]
    assert lines, err
    return json.loads(lines[-1])


def play(match, check=None, ticks: int = TICKS) -> None:
    """The same control sequence in every run: kick-off, then ``ticks`` ticks in chunks."""
    match.set_game_state("playing")
    for _ in range(ticks // CHUNK):
        match.step(CHUNK)
        if check is not None:
            check(match.state())


def snapshot(match) -> dict:
    state = match.state()
    return {"tick": state.truth.tick, "score": tuple(state.score), "game_state": state.game_state,
            "ball": state.truth.ball_field_mm,
            "robots": {(r.team, r.player): (r.pose_field, r.fallen, r.active) for r in state.truth.robots}}


def test_rogue_processes_have_no_effect_and_are_counted_and_logged(start_match):
    baseline = start_match("1v1", seed=5)
    play(baseline)
    expected = snapshot(baseline)
    baseline_summary = baseline.finish()
    assert baseline_summary["security"]["mode"] == "acl"
    assert baseline_summary["security"]["hub"]["acl_denied"] == 0
    assert baseline_summary["security"]["rejected"] == {}

    match = start_match("1v1", seed=5)
    creds = match.supervisor.credentials
    refused = [  # no credentials (client and peer), a known user with a wrong password, an unknown user
        start_rogue(match, "--actions", "fake_gc", seconds=1.0),
        start_rogue(match, "--mode", "peer", "--actions", "fake_gc", seconds=1.0),
        start_rogue(match, "--user", "gc", "--password", "guessed", "--actions", "fake_gc", seconds=1.0),
        start_rogue(match, "--user", "referee", "--password", "x", "--actions", "fake_gc", seconds=1.0),
    ]
    stolen = start_rogue(  # robot 1.1's own credentials, used by another process
        match, "--credentials", str(creds.robot_path(1, 1)),
        "--actions", "fake_gc,fake_answer,fake_sensors,fake_hello,spoof_own_key,control,peek")
    assert wait_ready(stolen) == {"ready": True}

    seen_scores = []
    play(match, check=lambda state: seen_scores.append((tuple(state.score), state.game_state)))
    assert snapshot(match) == expected  # score, state, ball and every robot pose as without the rogues
    assert all(score != FAKE_SCORE and game_state != "finished" for score, game_state in seen_scores)

    reports = [report_of(rogue) for rogue in refused]
    assert [r["connected"] for r in reports] == [False, False, False, False], reports
    robot = report_of(stolen)
    assert robot["connected"]
    assert robot["received"] == {"ground_truth": 0, "control_replies": 0}  # no peeking, no control
    sent = robot["sent"]
    summary = match.finish()

    security = summary["security"]
    assert security["mode"] == "acl"
    hub = security["hub"]
    denied_puts = sent["fake_gc"] + sent["fake_answer"] + sent["fake_sensors"] + sent["fake_hello"]
    assert hub["acl_denied"] >= denied_puts + sent["control"]  # + the ground-truth subscription
    assert hub["auth_failed"] >= 4, hub
    assert {"Recv InitSyn. Expected extension", "Recv OpenSyn. Invalid password",
            "Recv OpenSyn. Invalid user"} <= set(hub["auth_failures"]), hub
    # what the access control lets through (robot 1.1's own keys) the world's relay refuses
    assert security["rejected"]["answer_identity"] == sent["spoof_answer"]
    assert security["rejected"]["hello_identity"] == sent["spoof_hello"]
    assert summary["teamcomm"]["2"]["rejected"] >= sent["spoof_answer"]
    assert summary["dropped"]["robot/1/1/answer"] == sent["spoof_answer"]
    for robot_entry in summary["robots"]:
        assert robot_entry["restarts"] == 0 and robot_entry["lagging"] == 0
    assert summary["score"] == list(expected["score"])

    # logged: the supervisor's event, zenoh's denials and the relay's refusals in world.log
    assert any("the hub denied" in event for event in match.supervisor.events), match.supervisor.events
    world_log = (match.supervisor.run_dir / "world.log").read_text()
    assert world_log.count("Msg intercepted!") == hub["acl_denied"]
    assert "security: rejected answer_identity" in world_log
    assert "security: rejected hello_identity" in world_log


def test_without_access_control_the_same_rogue_takes_a_robot_out(start_match):
    """The contrast: ``--insecure`` (peer mesh, no credentials) lets a rogue's Hello of
    robot 2.1 through, the world then drops the real robot's answers (lockstep waits for
    them only ``deadline_ms``)."""
    match = start_match("1v1", seed=5, secure=False, deadline_ms=50)
    rogue = start_rogue(match, "--mode", "peer", "--actions", "fake_hello", seconds=2.0)
    assert wait_ready(rogue) == {"ready": True}
    time.sleep(0.5)  # the rogue's hellos reach the world
    play(match, ticks=40)
    report = report_of(rogue)
    assert report["connected"] and report["sent"]["fake_hello"] > 0
    summary = match.finish()
    assert summary["security"]["mode"] == "insecure"
    victim = next(r for r in summary["robots"] if (r["team"], r["player"]) == (2, 1))
    assert victim["restarts"] >= 1 and victim["lagging"] > 0  # taken over: answers of the real robot refused


def test_credentials_are_private_and_each_process_gets_its_own(start_match):
    match = start_match("2v1")
    creds = match.supervisor.credentials
    folder = creds.folder
    assert folder.stat().st_mode & 0o777 == 0o700
    users = {"supervisor", "world", "gc", "control", robot_user(1, 1), robot_user(1, 2), robot_user(2, 1)}
    assert set(creds.by_user) == users
    for user in users:
        assert creds.path(user).stat().st_mode & 0o777 == 0o600
    assert creds.dictionary_file.stat().st_mode & 0o777 == 0o600
    assert creds.hub_config_file.stat().st_mode & 0o777 == 0o600
    assert len({c.password for c in creds.by_user.values()}) == len(users)
    command_lines = {name: " ".join(child.argv) for name, child in match.supervisor.children.items()}
    assert f"--credentials {creds.robot_path(1, 2)}" in command_lines["robot_1_2"]
    assert f"--credentials {creds.path('gc')}" in command_lines["gc"]
    assert all(c.password not in line for c in creds.by_user.values() for line in command_lines.values())
    match.step(10)
    assert match.finish()["security"]["hub"]["sessions"] >= 5  # gc, three robots, supervisor
