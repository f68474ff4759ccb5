"""Acceptance of the match runtime: real multi-process matches over zenoh."""

import json
import signal
import subprocess
import time

import numpy as np
import psutil
import pytest
import zenoh

from match_runtime import codec
from match_runtime import messages as m
from match_runtime.keys import KeySpace
from match_runtime.launcher import spl_command
from match_runtime.recorder import log_digest, read_messages
from match_runtime.transport import declare_publisher, free_loopback_port

pytestmark = pytest.mark.scenario

SUMMARY_ROBOT_FIELDS = {"team", "player", "motion_cycles", "cognition_cycles", "lagging", "crashes", "restarts"}


def spl(*args, cwd, timeout=600):
    return subprocess.run(spl_command() + list(args), cwd=cwd, capture_output=True, text=True, timeout=timeout)


def lockstep_match(tmp_path, name, seed, duration="20"):
    log, summary = tmp_path / f"{name}.mcap", tmp_path / f"{name}.json"
    done = spl("match", "--players", "2v2", "--duration", duration, "--mode", "lockstep", "--headless",
               "--seed", str(seed), "--log", str(log), "--summary-json", str(summary),
               "--run-dir", str(tmp_path / name), cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    return log, json.loads(summary.read_text()), done.stdout


def test_lockstep_match_summary_log_and_determinism(tmp_path):
    log_a, summary, stdout = lockstep_match(tmp_path, "a", seed=3)
    assert "sim" in stdout and "rtf" in stdout  # headless progress lines
    assert summary["sim_seconds"] == pytest.approx(20.0)
    assert summary["exit_reason"] == "duration_reached"
    assert len(summary["score"]) == 2 and all(isinstance(s, int) for s in summary["score"])
    assert summary["wall_seconds"] > 0 and summary["real_time_factor"] > 0
    assert len(summary["robots"]) == 4
    for robot in summary["robots"]:
        assert SUMMARY_ROBOT_FIELDS <= robot.keys()
        assert robot["motion_cycles"] == 2000 and robot["cognition_cycles"] == 667
        assert robot["crashes"] == 0
    assert summary["messages"]["gc/answer"] == 2000
    assert summary["dropped"] == {}

    topics = {topic for topic, _t, _d in read_messages(log_a)}
    for team, player in ((1, 1), (1, 2), (2, 1), (2, 2)):
        assert f"robot/{team}/{player}/answer" in topics and f"robot/{team}/{player}/sensors" in topics
    assert {"gc/answer", "gc/input", "world/ground_truth", "world/status"} <= topics

    log_b, _summary, _ = lockstep_match(tmp_path, "b", seed=3)
    log_c, _summary, _ = lockstep_match(tmp_path, "c", seed=4)
    assert log_digest(log_a) == log_digest(log_b)
    assert log_digest(log_a) != log_digest(log_c)
    digest_cli = spl("log", "digest", str(log_a), cwd=tmp_path)
    assert digest_cli.returncode == 0 and digest_cli.stdout.strip() == log_digest(log_a)


def test_killed_robot_is_reported_and_match_goes_on(start_match):
    match = start_match("2v1")
    match.set_game_state("playing")
    match.step(100)
    match.kill_robot(1, 2)
    match.step(100)  # lockstep must not stall on the dead robot
    assert not match.robot_truth(1, 2).active
    assert match.robot_truth(1, 1).active
    summary = match.finish()
    robot = next(r for r in summary["robots"] if (r["team"], r["player"]) == (1, 2))
    assert robot["crashes"] == 1 and robot["restarts"] == 0
    assert summary["sim_seconds"] == pytest.approx(2.0)


def test_crashed_robot_restarts_and_rejoins_within_two_sim_seconds(start_match):
    match = start_match("1v1", restart_crashed=True)
    match.set_game_state("playing")
    match.step(50)
    killed_at = match.truth().tick
    match.kill_robot(2, 1)
    state = match.run_until(
        lambda s: next(r for r in s.truth.robots if (r.team, r.player) == (2, 1)).active, timeout_sim_s=2.0,
        check_every_ticks=1)
    assert (state.truth.tick - killed_at) * 10 <= 2000
    match.step(30)  # it answers again: beliefs come back
    assert match.beliefs(2, 1) is not None
    summary = match.finish()
    robot = next(r for r in summary["robots"] if (r["team"], r["player"]) == (2, 1))
    assert robot["crashes"] == 1 and robot["restarts"] == 1


def match_processes(match_id: str) -> list[psutil.Process]:
    found = []
    for process in psutil.process_iter(["cmdline"]):
        cmdline = " ".join(process.info["cmdline"] or [])
        if f"runs/{match_id}/" in cmdline or f"/{match_id}/match.json" in cmdline:
            found.append(process)
    return found


def test_sigint_stops_every_process_and_keeps_the_log(tmp_path):
    match_id = "sigint1"
    log = tmp_path / "live.mcap"
    launcher = subprocess.Popen(
        spl_command() + ["match", "--players", "2v2", "--duration", "600", "--headless", "--match", match_id,
                         "--log", str(log), "--run-dir", str(tmp_path / "runs" / match_id)],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and not (tmp_path / "runs" / match_id / "world.log").exists():
        time.sleep(0.2)
    children = []
    while time.monotonic() < deadline:
        children = psutil.Process(launcher.pid).children()
        robots = [c for c in children if "spl robot" in " ".join(c.cmdline()) and "--team" in c.cmdline()]
        if len(robots) == 4 and log.exists() and log.stat().st_size > 0:
            break
        time.sleep(0.2)
    time.sleep(3)  # let the match run a little
    assert len(children) >= 6
    launcher.send_signal(signal.SIGINT)
    started = time.monotonic()
    launcher.wait(timeout=10)
    assert time.monotonic() - started < 5.0
    time.sleep(0.2)
    assert [c for c in children if c.is_running() and c.status() != psutil.STATUS_ZOMBIE] == []
    assert launcher.returncode == 130
    assert read_messages(log, "world/ground_truth"), "the log was closed and is readable"


def test_fuzzed_keys_are_dropped_and_counted(start_match):
    match = start_match("1v1")
    keys = KeySpace(match.config.match_id)
    targets = [keys.robot_sensors(1, 1), keys.robot_sensors(2, 1),  # robots subscribe
               keys.robot_answer(1, 1), keys.robot_hello(2, 1), keys.gc_answer, keys.gc_hello,  # world
               keys.gc_input, keys.match_status]  # gc and robots
    valid = codec.SENSOR_FRAME.encode(m.SensorFrame(0, 0, False, False, [], [b"x" * 40], None))
    rng = np.random.default_rng(11)
    sent = {key: 0 for key in targets}
    session = match.supervisor.session
    publishers = {key: declare_publisher(session, key) for key in targets}
    for i in range(10_000):
        key = targets[i % len(targets)]
        if rng.random() < 0.5:
            payload = rng.bytes(int(rng.integers(0, 300)))
        else:
            payload = valid[: int(rng.integers(0, len(valid)))]
        publishers[key].put(payload)
        sent[key] += 1
    for _ in range(50):  # the control queryable too
        try:
            next(iter(session.get(keys.world_control, payload=rng.bytes(20), timeout=2)))
        except StopIteration:
            pass
    time.sleep(2.0)
    match.set_game_state("playing")
    match.step(60)
    summary = match.finish()
    assert all(r["motion_cycles"] == 60 for r in summary["robots"]), "robots kept running"
    dropped = summary["dropped"]
    world_keys = [keys.robot_answer(1, 1), keys.robot_hello(2, 1), keys.gc_answer, keys.gc_hello]
    for key in world_keys + [keys.robot_sensors(1, 1), keys.robot_sensors(2, 1)]:
        assert dropped[keys.relative(key)] == sent[key], key
    assert dropped["gc/input"] == sent[keys.gc_input]
    assert dropped["world/status"] == 3 * sent[keys.match_status]  # both robots and the GC count theirs
    assert dropped["world/control"] == 50


def test_world_crash_ends_the_match_with_an_error_and_a_readable_log(tmp_path):
    log, summary = tmp_path / "crash.mcap", tmp_path / "crash.json"
    run_dir = tmp_path / "run"
    launcher = subprocess.Popen(
        spl_command() + ["match", "--players", "1v1", "--duration", "600", "--mode", "lockstep", "--headless",
                         "--log", str(log), "--summary-json", str(summary), "--run-dir", str(run_dir)],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    world = None
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        world = next((c for c in psutil.Process(launcher.pid).children() if " world " in " ".join(c.cmdline())), None)
        if world is not None and log.exists() and len(read_messages(log, "world/status")) >= 2:
            break
        time.sleep(0.2)
    world.kill()
    output, _ = launcher.communicate(timeout=30)
    assert launcher.returncode == 4, output
    assert "world exited with code -9" in output
    result = json.loads(summary.read_text())
    assert result["exit_reason"] == "world_failed"
    assert len(read_messages(log, "world/ground_truth")) >= 100  # flushed up to the crash


def test_realtime_match_runs_and_paces(tmp_path):
    summary = tmp_path / "rt.json"
    done = spl("match", "--players", "1v1", "--duration", "4", "--mode", "realtime", "--speed", "2",
               "--headless", "--summary-json", str(summary), "--run-dir", str(tmp_path / "rt"), cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    result = json.loads(summary.read_text())
    assert result["sim_seconds"] == pytest.approx(4.0)
    assert result["mode"] == "realtime"
    for robot in result["robots"]:  # late frames are counted, never more answers than ticks
        assert robot["motion_cycles"] + robot["lagging"] == 400


def test_match_through_an_existing_zenoh_router(tmp_path):
    port = free_loopback_port()
    conf = zenoh.Config.from_json5(json.dumps({
        "mode": "router", "listen": {"endpoints": [f"tcp/127.0.0.1:{port}"]},
        "scouting": {"multicast": {"enabled": False}}}))
    with zenoh.open(conf):
        summary = tmp_path / "router.json"
        done = spl("match", "--players", "1v1", "--duration", "2", "--mode", "lockstep", "--headless",
                   "--router", f"tcp/127.0.0.1:{port}", "--summary-json", str(summary),
                   "--run-dir", str(tmp_path / "router"), cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    assert all(r["motion_cycles"] == 200 for r in json.loads(summary.read_text())["robots"])
