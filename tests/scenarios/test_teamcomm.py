"""Team communication in running matches: live fault injection and reproducible loss."""

import json
import subprocess

import pytest

from match_runtime import messages as m
from match_runtime.launcher import spl_command
from match_runtime.recorder import log_digest, read_messages

pytestmark = pytest.mark.scenario


def deliveries(log_path):
    """(tick, receiver, sender, sent ms) of every team message delivered, from the log."""
    out = []
    for topic, _ms, frame in read_messages(log_path, "/sensors"):
        receiver = topic.split("/")[1:3]
        for sender_team, sender_player, sent_ms, _arrival, _payload in frame["team_messages"]:
            out.append((frame["tick"], tuple(receiver), (sender_team, sender_player), sent_ms))
    return out


def sent_messages(log_path):
    return [(answer["tick"], answer["team"], answer["player"])
            for topic, _ms, answer in read_messages(log_path, "/answer")
            if topic.startswith("robot/") and answer["team_message"]]


def test_live_injection_changes_the_loss_at_once(start_match):
    match = start_match("3v1")
    match.set_game_state("playing")
    match.step(500)
    injected_ms = match.control(m.ChannelChange(loss=1.0, team=1)).tick * 10
    match.step(600)
    match.finish()
    log = match.config.log_path
    got = [d for d in deliveries(log) if d[2][0] == 1]
    sent_after = [s for s in sent_messages(log) if s[1] == 1 and s[0] * 10 >= injected_ms]
    assert any(sent_ms < injected_ms for *_x, sent_ms in got), "messages got through before"
    assert sent_after, "the team kept talking"
    assert not [d for d in got if d[3] >= injected_ms], "nothing sent after the change arrives"
    controls = read_messages(log, "world/control")
    assert any(c.get("type") == "ChannelChange" and c.get("loss") == 1.0 for _t, _ms, c in controls)


def run_lossy(tmp_path, name):
    log = tmp_path / f"{name}.mcap"
    done = subprocess.run(spl_command() + [
        "match", "--players", "3v3", "--duration", "12", "--mode", "lockstep", "--headless", "--seed", "5",
        "--loss", "0.3", "--delay", "60", "--log", str(log), "--summary-json", str(tmp_path / f"{name}.json"),
        "--run-dir", str(tmp_path / name)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    return log, json.loads((tmp_path / f"{name}.json").read_text())


def test_same_seed_and_loss_deliver_the_same_messages_at_the_same_ticks(tmp_path):
    log_a, summary_a = run_lossy(tmp_path, "a")
    log_b, summary_b = run_lossy(tmp_path, "b")
    got = deliveries(log_a)
    assert got and got == deliveries(log_b)
    assert summary_a["teamcomm"]["1"]["lost"] > 0
    assert summary_a["teamcomm"] == summary_b["teamcomm"]
    assert log_digest(log_a) == log_digest(log_b)


def test_spl_inject_finds_the_running_match_and_the_change_is_logged(tmp_path):
    import signal
    import time

    log = tmp_path / "inject.mcap"
    match = subprocess.Popen(spl_command() + [
        "match", "--players", "2v2", "--duration", "600", "--mode", "lockstep", "--headless",
        "--match", "inject1", "--log", str(log), "--run-dir", str(tmp_path / "run")],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and not (log.exists() and read_messages(log, "world/status")):
            time.sleep(0.3)
        done = subprocess.run(spl_command() + ["inject", "--match", "inject1", "--loss", "0.5", "--team", "1",
                                               "--delay", "200", "--jitter", "50"],
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 0, done.stdout + done.stderr
        assert "team 1: loss=0.5 delay_ms=200.0 jitter_ms=50.0" in done.stdout
        wrong = subprocess.run(spl_command() + ["inject", "--match", "nosuchmatch", "--loss", "0.5"],
                               capture_output=True, text=True, timeout=60)
        assert wrong.returncode == 2 and "no running match" in wrong.stderr
    finally:
        match.send_signal(signal.SIGINT)
        match.wait(timeout=30)
    changes = [c for _t, _ms, c in read_messages(log, "world/control") if c.get("type") == "ChannelChange"]
    assert changes and changes[0]["loss"] == 0.5 and changes[0]["team"] == 1
