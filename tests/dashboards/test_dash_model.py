"""Unit tests of what the dashboards compute: GC packets, team links, behaviour logs, 3D commands."""

import json

import msgspec
import pytest

from dashboards import model
from dashboards.scene3d import Scene3D, field_commands, robot_commands
from dashboards.web import CommandHub, LatestValue
from game_controller import wire
from teamcomm import team_message as tm


def test_gc_packet_decodes_the_broadcast():
    players = tuple(wire.RobotInfo(wire.Penalty.PLAYER_PUSHING, 30) if n == 2 else wire.RobotInfo()
                    for n in range(1, 21))
    data = wire.ControlData(
        packet_number=7, players_per_team=5, competition_phase=wire.CompetitionPhase.ROUND_ROBIN,
        competition_type=0, game_phase=wire.GamePhase.NORMAL, state=wire.GameState.PLAYING,
        set_play=wire.SetPlay.CORNER_KICK, first_half=False, kicking_team=9, secs_remaining=412,
        secondary_time=17,
        teams=(wire.TeamInfo(5, score=2, message_budget=1100, players=players), wire.TeamInfo(9, score=1)))
    packet = wire.encode_control_data(data)
    for form in (packet, msgspec.json.decode(msgspec.json.encode(packet))):  # live bytes, log base64
        shown = model.gc_packet(form, players=(3, 3))
        assert shown["state"] == "playing" and shown["set_play"] == "corner_kick"
        assert shown["kicking_team"] == 2 and shown["first_half"] is False
        assert shown["secs_remaining"] == 412 and shown["secondary_time"] == 17
        assert [t["score"] for t in shown["teams"]] == [2, 1]
        assert len(shown["teams"][0]["players"]) == 3
        assert shown["teams"][0]["players"][1] == {"player": 2, "penalty": "player_pushing",
                                                    "secs_till_unpenalised": 30}
    assert model.gc_packet(b"garbage") is None
    assert model.gc_packet(None) is None


def test_team_message_soccer_symbol_and_absent_fields():
    payload = tm.encode(tm.TeamMessage(team=1, player=3, timestamp_ms=1000, x_mm=1.0, y_mm=2.0, theta_rad=0.5,
                                       pose_quality=0.5, soccer_symbol=tm.SoccerSymbol.DRIBBLING))
    shown = model.team_message(payload)
    assert shown["soccer_symbol"] == "dribbling" and shown["ball"] is None
    none = model.team_message(tm.encode(tm.TeamMessage(1, 3, 0, 0.0, 0.0, 0.0, 0.5)))
    assert none["soccer_symbol"] is None  # SoccerSymbol.NONE: nothing published
    assert model.team_message(b"\x00") is None


def test_behaviour_reads_what_exists():
    assert model.behaviour({"pose_field": [0, 0, 0]}) is None
    shown = model.behaviour({"options": [{"name": "play_soccer", "state": "play"}, {"name": "striker", "depth": 1},
                                         "go_to_ball"],
                             "inputs": {"ball.distance": 812.0}, "outputs": {"walk.speed": 200}, "note": "x"})
    assert shown["option_path"] == ["play_soccer", "striker", "go_to_ball"]
    assert shown["options"][0] == {"depth": 0, "name": "play_soccer", "state": "play"}
    assert shown["inputs"] == {"ball.distance": 812.0} and shown["outputs"] == {"walk.speed": 200}
    assert shown["other"] == {"note": "x"}
    assert model.behaviour({"behaviour": {"option_path": ["a", "b"]}})["option_path"] == ["a", "b"]
    assert model.behaviour({"option_path": ["keeper"]})["inputs"] == {}


def test_link_tracker_delivered_lost_and_late():
    tracker = model.LinkTracker()
    tracker.sent("1.1", 100, ["1.2", "1.3"])
    tracker.delivered("1.2", "1.1", 100, 110)
    tracker.advance(500)
    view = {(v["from"], v["to"]): v for v in tracker.view(500)}
    assert view[("1.1", "1.2")]["state"] == "lit" and view[("1.1", "1.2")]["delay_last_ms"] == 10
    assert view[("1.1", "1.3")]["lost"] == 0  # not overdue yet
    tracker.advance(100 + model.OVERDUE_MS + 10)
    view = {(v["from"], v["to"]): v for v in tracker.view(100 + model.OVERDUE_MS + 10)}
    assert view[("1.1", "1.3")]["lost"] == 1 and view[("1.1", "1.3")]["state"] == "lost"
    assert view[("1.1", "1.3")]["loss"] == 1.0
    tracker.delivered("1.3", "1.1", 100, 2500)  # only late: not lost after all
    assert tracker.links[("1.1", "1.3")].lost == 0 and tracker.links[("1.1", "1.3")].delivered == 1
    # a delivery seen before its send (live subscriptions race) is not counted lost later
    tracker.delivered("1.2", "1.1", 3000, 3010)
    tracker.sent("1.1", 3000, ["1.2"])
    tracker.advance(9000)
    assert tracker.links[("1.1", "1.2")].lost == 0


def test_world_link_stats_override_the_red_state():
    world = model.WorldLinks()
    link = {"sent": 4, "delivered": 4, "lost": 0, "delay_mean_ms": 10.0}
    world.add(1000, {"1": {"sent": 4, "delivered": 4, "lost": 0, "links": {"1.1->1.2": link}}})
    world.add(2000, {"1": {"sent": 6, "delivered": 4, "lost": 2, "links": {"1.1->1.2": {**link, "lost": 2}}}})
    timeline = model.LinkTimeline()
    at_1500 = timeline.at(1500, world)
    assert at_1500[0]["world"]["lost"] == 0 and at_1500[0]["state"] == "lit"  # its delivered count rose
    at_2500 = timeline.at(2500, world)
    assert at_2500[0]["world"]["lost"] == 2 and at_2500[0]["state"] == "lost"
    assert timeline.at(3500, world)[0]["state"] == "idle"


def test_command_hub_keeps_the_scene_and_coalesces():
    hub = CommandHub()
    hub.push([{"type": "set_object", "path": "/a", "object": {}},
              {"type": "set_transform", "path": "/a", "matrix": [1]},
              {"type": "set_transform", "path": "/a", "matrix": [2]},
              {"type": "set_object", "path": "/b/c", "object": {}}])
    assert hub.scene_paths() == ["/a", "/b/c"]
    hub.push([{"type": "delete", "path": "/b"}])
    assert hub.scene_paths() == ["/a"]
    sent = []
    stop = __import__("threading").Event()

    def send(event, data):
        sent.append((event, json.loads(data)))
        stop.set()

    hub.stream(1000.0).source(send, stop)
    assert sent[0][0] == "commands"
    assert [c["matrix"] for c in sent[0][1] if c["type"] == "set_transform"] == [[2]]


def test_latest_value_stream_sends_only_the_newest():
    value = LatestValue()
    for n in range(5):
        value.set({"n": n})
    stop = __import__("threading").Event()
    got = []

    def send(event, data):
        got.append(json.loads(data))
        stop.set()

    value.stream("frame", 100.0).source(send, stop)
    assert got == [{"n": 4}]


def test_scene_commands_are_json_and_only_changes_are_sent():
    for command in field_commands() + robot_commands("/meshcat/robots/1_1", 1, 1, 0x1f5fd6):
        json.dumps(command, allow_nan=False)
    hub = CommandHub()
    scene = Scene3D(hub)
    frame = {"ball": [100.0, 0.0, 50.0], "links": [{"from": "1.1", "to": "1.2", "state": "lit"}],
             "robots": {"1.1": {"truth": {"pose": [0, 0, 0], "fallen": False}, "belief": {"pose": [10, 0, 0], "ball": None},
                                "head_yaw": 0.3},
                        "1.2": {"truth": {"pose": [1000, 0, 0], "fallen": False}, "belief": None, "head_yaw": None}}}
    assert scene.update(frame) > 50
    assert scene.update(frame) == 0  # nothing changed: nothing sent
    moved = json.loads(json.dumps(frame))
    moved["robots"]["1.1"]["truth"]["pose"] = [5, 0, 0]
    assert 1 <= scene.update(moved) <= 3  # the body and the link ends
    paths = hub.scene_paths()
    assert "/meshcat/ball" in paths and "/meshcat/robots/1_1/body/torso" in paths
    assert "/meshcat/robots/1_1/body/head/camera_top" in paths and "/meshcat/links/1_1-1_2/bar" in paths


@pytest.mark.parametrize("number", [1, 7, 12])
def test_number_texture_is_a_png(number):
    from dashboards.scene3d import number_png

    assert number_png(number, 0xd62f1f)[:8] == b"\x89PNG\r\n\x1a\n"
