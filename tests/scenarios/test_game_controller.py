"""Game controller and automatic referee in running lockstep matches."""

import json
import socket
import struct
import subprocess

import pytest

from match_runtime.launcher import spl_command
from match_runtime.recorder import read_messages

pytestmark = pytest.mark.scenario


def decisions(log_path):
    return [d for _t, _ms, answer in read_messages(log_path, "gc/answer") for d in answer["decisions"]]


def gc_states(log_path):
    return [answer for _t, _ms, answer in read_messages(log_path, "gc/answer")]


def test_goal_counts_once_and_the_other_team_kicks_off(start_match):
    match = start_match("1v1")
    match.set_game_state("playing")
    match.teleport(1, 1, -3000, -2800, 0.0)
    match.teleport(2, 1, -2000, -2800, 0.0)
    match.place_ball(3200, 0, 3000, 0)
    match.step(300)
    state = match.state()
    assert state.score == (1, 0)
    match.finish()
    made = decisions(match.config.log_path)
    assert [d["team"] for d in made if d["kind"] == "goal"] == [1]
    kick_offs = [d for d in made if d["kind"] == "set_play" and d["detail"] == "kick_off"]
    assert kick_offs and kick_offs[-1]["team"] == 2


def test_ball_over_the_touchline_gives_a_kick_in_at_the_exit_point(start_match):
    match = start_match("1v1")
    match.set_game_state("playing")
    match.teleport(1, 1, -3000, 2800, 0.0)
    match.teleport(2, 1, 0, -2500, 0.785)
    match.place_ball(-1500, -2560, 2500, 0)
    match.step(300)
    match.finish()
    made = decisions(match.config.log_path)
    kick_ins = [d for d in made if d["kind"] == "set_play" and d["detail"] == "kick_in"]
    assert len(kick_ins) >= 1 and kick_ins[0]["team"] == 1  # team 2 touched it last
    placements = [d for d in made if d["kind"] == "placement" and d["detail"] == "ball"]
    out = next(f for _t, _ms, inp in read_messages(match.config.log_path, "gc/input")
               if (f := inp["facts"])["ball_out"])
    exit_x = out["ball_out"][1][0]
    placed = [p for _t, _ms, a in read_messages(match.config.log_path, "gc/answer")
              for p in a["requests"] if p.get("type") == "PlaceBall"]
    assert placements and placed
    assert abs(placed[0]["x_mm"] - exit_x) < 10 and abs(abs(placed[0]["y_mm"]) - 3000) < 10


def test_ball_over_the_goal_line_by_a_defender_gives_a_corner_kick(start_match):
    match = start_match("1v1")
    match.set_game_state("playing")
    match.teleport(1, 1, -3000, 2800, 0.0)
    # team 2 defends the goal at +x; it stands (the walk starts 1 s late) and deflects the
    # ball over the goal line clear of the post
    match.teleport(2, 1, 4000, -1700, -0.785)
    match.place_ball(2500, -1640, 2500, 0)
    match.step(300)
    match.finish()
    made = decisions(match.config.log_path)
    outs = [inp["facts"]["ball_out"] for _t, _ms, inp in read_messages(match.config.log_path, "gc/input")
            if inp["facts"]["ball_out"]]
    assert outs and outs[0][0] == "goal_line" and outs[0][2] == 2
    corners = [d for d in made if d["kind"] == "set_play" and d["detail"] == "corner_kick"]
    assert corners and corners[0]["team"] == 1


def test_robot_leaving_the_field_is_penalized_and_returned(start_match):
    match = start_match("1v1")
    match.set_game_state("playing")
    match.step(20)
    match.teleport(2, 1, 1000, -3700, -1.57)
    match.step(100)
    match.finish()
    made = decisions(match.config.log_path)
    penalties = [d for d in made if d["kind"] == "penalty" and (d["team"], d["player"]) == (2, 1)]
    assert penalties and penalties[0]["detail"] == "leaving_the_field"
    moved = [p for _t, _ms, a in read_messages(match.config.log_path, "gc/answer")
             for p in a["requests"] if p.get("type") == "TeleportRobot" and (p["team"], p["player"]) == (2, 1)]
    assert moved, "the penalized robot is placed at its return position"


def test_robot_walking_in_set_is_penalized(start_match):
    match = start_match("1v1")
    match.set_game_state("set")
    match.step(150)
    for step in range(10):  # moving in Set (carried here by the harness, as walking would)
        match.teleport(1, 1, -1500 + 60 * step, 0, 0.0)
        match.step(10)
    match.finish()
    made = decisions(match.config.log_path)
    assert any(d["kind"] == "penalty" and d["detail"] == "illegal_motion_in_set" and d["team"] == 1
               for d in made)


def test_budget_counted_by_the_gc_equals_teamcomm_statistics(tmp_path):
    summary_path = tmp_path / "s.json"
    done = subprocess.run(spl_command() + [
        "match", "--players", "3v3", "--duration", "40", "--mode", "lockstep", "--headless",
        "--summary-json", str(summary_path), "--run-dir", str(tmp_path / "run")],
        capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    summary = json.loads(summary_path.read_text())
    used = summary["gc"]["message_budget_used"]
    assert used[0] > 0
    assert used == [summary["teamcomm"]["1"]["budget_used"], summary["teamcomm"]["2"]["budget_used"]]


def decode_control_data_from_the_table(packet: bytes) -> dict:
    """Written from the GameController3 field table (RoboCupGameControlData v18)."""
    assert len(packet) == 118 and packet[:4] == b"RGme" and packet[4] == 18
    state, set_play, first_half, kicking_team = packet[10], packet[11], packet[12], packet[13]
    secs_remaining, secondary = struct.unpack_from("<hh", packet, 14)
    teams = []
    for index in range(2):
        base = 18 + 50 * index
        number, field_colour, keeper_colour, goalkeeper, score, penalty_shot = packet[base:base + 6]
        single_shots, budget = struct.unpack_from("<HH", packet, base + 6)
        teams.append({"number": number, "score": score, "budget": budget})
    return {"state": state, "set_play": set_play, "first_half": first_half, "kicking_team": kicking_team,
            "secs_remaining": secs_remaining, "players_per_team": packet[6], "teams": teams}


def test_udp_bridge_sends_gc3_packets_on_loopback(tmp_path):
    receiver = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    receiver.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    receiver.bind(("127.0.0.1", 3838))
    receiver.settimeout(60)
    match = subprocess.Popen(spl_command() + [
        "match", "--players", "2v2", "--duration", "8", "--mode", "lockstep", "--headless", "--gc-udp",
        "--teams", "7,12", "--run-dir", str(tmp_path / "run")], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        packets = []
        while len(packets) < 3:
            packets.append(receiver.recv(2048))
    finally:
        match.wait(timeout=120)
        receiver.close()
    decoded = [decode_control_data_from_the_table(p) for p in packets]
    assert {t["number"] for t in decoded[-1]["teams"]} == {7, 12}
    assert decoded[-1]["players_per_team"] == 2
    assert all(d["state"] in (0, 1, 2, 3, 4, 5) for d in decoded)
