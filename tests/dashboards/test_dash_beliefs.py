"""The new beliefs (pose hypotheses, covariance, team ball, tracked robots) reach the
dashboards' frame form live and in the replay, and the 3D belief layers draw them."""

import json
import math
import sys
import threading
import time
import urllib.request
from pathlib import Path

import msgspec
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from replay_logs import beliefs_at, write_behaviour_log  # noqa: E402

from dashboards import model  # noqa: E402
from dashboards.live import LiveObserver  # noqa: E402
from dashboards.replay import ReplayLog, ReplayServer  # noqa: E402
from dashboards.scene3d import BELIEF_LAYERS, MAX_SHOWN, Scene3D, planar_matrix  # noqa: E402
from dashboards.web import CommandHub  # noqa: E402
from match_runtime import codec  # noqa: E402
from match_runtime import messages as m  # noqa: E402
from match_runtime.config import MatchConfig  # noqa: E402
from match_runtime.keys import KeySpace  # noqa: E402
from match_runtime.recorder import read_messages  # noqa: E402
from match_runtime.transport import open_session  # noqa: E402


def rotated_covariance(sigma_major: float, sigma_minor: float, angle: float, sigma_theta: float) -> tuple:
    c, s = math.cos(angle), math.sin(angle)
    a, b = sigma_major**2, sigma_minor**2
    return (a * c * c + b * s * s, (a - b) * c * s, 0.0, a * s * s + b * c * c, 0.0, sigma_theta**2)


def full_beliefs(x_mm: float = 1000.0, hypotheses: int = 3, team_ball=(500.0, -200.0), age_ms: int = 40):
    return m.RobotBeliefs(
        m.Pose2D(x_mm, 200.0, 0.5), 0.7, (400.0, 0.0), 20, "striker", "playing",
        pose_covariance=rotated_covariance(300.0, 100.0, 0.3, 0.2),
        hypotheses=[(x_mm + 100 * i, 200.0 - 50 * i, 0.5 + i, 0.6 / (i + 1)) for i in range(hypotheses)],
        team_ball_field_mm=team_ball, team_ball_age_ms=age_ms if team_ball else -1,
        robots=[(-1000.0, 0.0, 2), (0.0, 1500.0, 0)])


def hub_scene(hub: CommandHub) -> dict[tuple, dict]:
    """The hub's whole scene as a new browser would get it: (type, path, property) -> command."""
    stop, batches = threading.Event(), []

    def send(_event, data):
        batches.append(json.loads(data))
        stop.set()

    hub.stream(1000.0).source(send, stop)
    return {CommandHub.key(command): command for command in batches[0]}


def shown(scene: dict, path: str) -> bool:
    command = scene.get(("set_property", path, "visible"))
    return command is None or command["value"]


# --------------------------------------------------------------------------- the frame form
@pytest.mark.parametrize("angle", [0.0, 0.3, -1.2, math.pi / 2, -math.pi / 2, 2.0, math.pi, -math.pi + 1e-9])
def test_pose_spread_gives_std_and_the_two_sigma_ellipse(angle):
    spread = model.pose_spread(rotated_covariance(300.0, 100.0, angle, 0.2))
    assert spread["std"][2] == pytest.approx(0.2)
    assert spread["std"][0] == pytest.approx(math.hypot(300 * math.cos(angle), 100 * math.sin(angle)))
    major, minor, direction = spread["ellipse"]
    assert (major, minor) == (pytest.approx(2 * 300.0), pytest.approx(2 * 100.0))
    assert -math.pi / 2 <= direction <= math.pi / 2
    residual = (direction - angle + math.pi / 2) % math.pi - math.pi / 2  # an axis: the same modulo pi
    assert residual == pytest.approx(0.0, abs=1e-6)


def test_pose_spread_of_a_circle_and_of_what_is_not_published():
    circle = model.pose_spread((100.0**2, 0.0, 0.0, 100.0**2, 0.0, 0.01))
    assert circle["ellipse"][:2] == [pytest.approx(200.0), pytest.approx(200.0)]
    assert model.pose_spread((0.0,) * 6) is None  # the default of a stack that does not fill it
    assert model.pose_spread((math.nan, 0.0, 0.0, 1.0, 0.0, 1.0)) is None
    assert model.pose_spread(None) is None


def test_live_and_logged_beliefs_give_one_frame_form():
    beliefs = full_beliefs()
    live = model.belief(msgspec.to_builtins(beliefs))
    logged = model.belief(msgspec.json.decode(msgspec.json.encode(beliefs)))
    assert live == logged
    json.dumps(live, allow_nan=False)
    assert live["hypotheses"] == [list(h) for h in beliefs.hypotheses] and live["hypotheses"][1][:3] == [1100, 150, 1.5]
    assert live["hypothesis_count"] == 3
    assert live["std"] == [pytest.approx(v) for v in (math.hypot(300 * math.cos(0.3), 100 * math.sin(0.3)),
                                                      math.hypot(300 * math.sin(0.3), 100 * math.cos(0.3)), 0.2)]
    assert live["ellipse"] == [pytest.approx(600.0), pytest.approx(200.0), pytest.approx(0.3)]
    assert live["team_ball"] == [500.0, -200.0] and live["team_ball_age_ms"] == 40
    assert live["robots"] == [[-1000.0, 0.0, 2], [0.0, 1500.0, 0]]
    bare = model.belief(msgspec.to_builtins(m.RobotBeliefs(m.Pose2D(0, 0, 0), 0.1, None, -1, None, "ready")))
    assert bare["hypotheses"] is bare["hypothesis_count"] is bare["std"] is bare["ellipse"] is None
    assert bare["team_ball"] is None and bare["team_ball_age_ms"] == -1 and bare["robots"] == []


def test_team_balls_are_the_freshest_of_each_team():
    def robot(team, player, team_ball, age_ms):
        return {"team": team, "player": player,
                "belief": model.belief(msgspec.to_builtins(full_beliefs(team_ball=team_ball, age_ms=age_ms)))}

    robots = {"1.1": robot(1, 1, (100.0, 0.0), 300), "1.2": robot(1, 2, (110.0, 5.0), 40),
              "1.3": robot(1, 3, (900.0, 0.0), 40), "2.1": robot(2, 1, None, -1),
              "2.2": robot(2, 2, (-50.0, 0.0), 0), "2.3": {"team": 2, "player": 3, "belief": None}}
    balls = model.team_balls(robots)
    assert balls == {"1": {"ball": [110.0, 5.0], "age_ms": 40, "robot": "1.2"},  # 1.3 is as fresh: lower player
                     "2": {"ball": [-50.0, 0.0], "age_ms": 0, "robot": "2.2"}}
    assert model.team_balls({"2.1": robot(2, 1, None, -1)}) == {}


def test_the_live_observer_frame_carries_the_published_beliefs():
    config = MatchConfig(match_id="beliefs1", players=(1, 1))
    keys = KeySpace(config.match_id)
    beliefs = full_beliefs()
    answer = m.RobotAnswer(30, 1, 1, 0, m.MotionOutput(m.Pose2D(0, 0, 0), None, 0.0), None, None, beliefs, {})
    with open_session() as session:
        observer = LiveObserver(session, config, poll_world=False, detail="full")
        try:
            publisher = session.declare_publisher(keys.robot_answer(1, 1))
            deadline = time.monotonic() + 10
            while observer.robots["1.1"].beliefs is None and time.monotonic() < deadline:
                publisher.put(codec.ROBOT_ANSWER.encode(answer))
                time.sleep(0.05)
            frame = observer.frame()
        finally:
            observer.close()
    shown_belief = frame["robots"]["1.1"]["belief"]
    assert shown_belief == model.belief(msgspec.json.decode(msgspec.json.encode(beliefs)))
    assert shown_belief["hypothesis_count"] == 3 and shown_belief["team_ball"] == [500.0, -200.0]
    assert frame["team_balls"] == {"1": {"ball": [500.0, -200.0], "age_ms": 40, "robot": "1.1"}}
    assert frame["robots"]["2.1"]["belief"] is None
    json.dumps(frame, allow_nan=False)


def test_replay_frames_show_the_logged_beliefs_of_their_time(tmp_path):
    path = write_behaviour_log(tmp_path / "beliefs.mcap")
    log = ReplayLog(path).load()
    answers = [(t, d) for topic, t, d in read_messages(path, "/answer") if d["beliefs"] is not None]
    truths = read_messages(path, "world/ground_truth")
    for index in (0, 10, 31, 59):
        frame = log.frame(index)
        belief_tick = index - index % 3
        robots = {(r[0], r[1]): m.RobotTruth(r[0], r[1], m.Pose2D(*r[2]), r[3], r[4], r[5])
                  for r in truths[belief_tick][2]["robots"]}
        for (team, player), truth in robots.items():
            other = next(r for key, r in robots.items() if key != (team, player))
            expected = beliefs_at(belief_tick, truth, other)
            shown_belief = frame["robots"][f"{team}.{player}"]["belief"]
            assert shown_belief["hypotheses"] == [list(h) for h in expected.hypotheses]
            assert shown_belief["ellipse"] == model.pose_spread(expected.pose_covariance)["ellipse"]
            assert shown_belief["robots"] == [list(r) for r in expected.robots]
        logged = next(d for t, d in reversed(answers) if t <= frame["t"] and d["team"] == 1)
        assert frame["team_balls"] == {"1": {"ball": logged["beliefs"]["team_ball_field_mm"],
                                             "age_ms": logged["beliefs"]["team_ball_age_ms"], "robot": "1.1"}}
        assert frame["robots"]["2.1"]["belief"]["team_ball"] is None  # team 2 never has one


# --------------------------------------------------------------------------- the 3D layers
def frame_of(beliefs: m.RobotBeliefs | None, team_balls: dict | None = None) -> dict:
    robot = {"team": 1, "player": 1, "truth": {"pose": [0, 0, 0], "fallen": False}, "head_yaw": None,
             "belief": model.belief(msgspec.to_builtins(beliefs)) if beliefs else None}
    frame = {"ball": [0.0, 0.0, 50.0], "links": [], "robots": {"1.1": robot}}
    frame["team_balls"] = model.team_balls(frame["robots"]) if team_balls is None else team_balls
    return frame


def test_belief_layers_draw_hypotheses_ellipse_and_team_ball():
    hub = CommandHub()
    scene3d = Scene3D(hub)
    beliefs = full_beliefs()
    scene3d.update(frame_of(beliefs))
    scene = hub_scene(hub)
    for index, (x, y, theta, weight) in enumerate(beliefs.hypotheses):
        slot = f"/meshcat/hypotheses/1_1/{index}"
        assert ("set_object", slot, None) in scene and shown(scene, slot)
        assert scene[("set_transform", slot, None)]["matrix"] == planar_matrix(x / 1000, y / 1000, theta, 0.012)
        alpha = scene[("set_property", slot, "color")]["value"][3]
        assert alpha == pytest.approx(0.15 + 0.85 * weight, abs=0.026)  # opacity by weight (steps of 0.05)
    major, minor, angle = model.belief(msgspec.to_builtins(beliefs))["ellipse"]
    ellipse = scene[("set_transform", "/meshcat/covariance/1_1/ellipse", None)]["matrix"]
    assert ellipse == planar_matrix(1.0, 0.2, angle, 0.008, major / 1000, minor / 1000)
    assert math.hypot(ellipse[0], ellipse[1]) == pytest.approx(0.6, abs=1e-3)  # 2 sigma of 300 mm
    ring = scene[("set_transform", "/meshcat/team_ball/1", None)]["matrix"]
    assert ring[12:14] == [0.5, -0.2]
    assert not shown(scene, "/meshcat/tracked_robots")  # off at start
    assert not any(key[1].startswith("/meshcat/tracked_robots/") for key in scene if key[0] == "set_object")


def test_belief_layers_reuse_their_objects_and_hide_the_spares():
    hub = CommandHub()
    scene3d = Scene3D(hub)
    scene3d.update(frame_of(full_beliefs(hypotheses=3)))
    objects = set(hub.scene_paths())
    scene3d.update(frame_of(full_beliefs(x_mm=-500.0, hypotheses=1)))
    assert set(hub.scene_paths()) == objects  # moved and hidden, not created
    scene = hub_scene(hub)
    assert shown(scene, "/meshcat/hypotheses/1_1/0")
    assert not shown(scene, "/meshcat/hypotheses/1_1/1") and not shown(scene, "/meshcat/hypotheses/1_1/2")
    assert scene[("set_transform", "/meshcat/hypotheses/1_1/0", None)]["matrix"][12] == -0.5
    scene3d.update(frame_of(full_beliefs(hypotheses=MAX_SHOWN + 5)))
    slots = [p for p in hub.scene_paths() if p.startswith("/meshcat/hypotheses/1_1/")]
    assert len(slots) == MAX_SHOWN  # the best MAX_SHOWN
    scene3d.update(frame_of(None))  # no beliefs: everything of the robot hidden
    scene = hub_scene(hub)
    assert not any(shown(scene, slot) for slot in slots)
    assert not shown(scene, "/meshcat/covariance/1_1") and not shown(scene, "/meshcat/team_ball/1")


def test_a_layer_that_is_off_sends_nothing_and_draws_when_switched_on():
    hub = CommandHub()
    scene3d = Scene3D(hub)
    assert scene3d.layers == BELIEF_LAYERS
    scene3d.update(frame_of(full_beliefs()))
    assert scene3d.set_layers({"hypotheses": False, "covariance": False, "team_ball": False}) == {
        "hypotheses": False, "covariance": False, "team_ball": False, "tracked_robots": False}
    before = hub_scene(hub)
    assert not shown(before, "/meshcat/hypotheses")
    moved = frame_of(msgspec.structs.replace(full_beliefs(), hypotheses=[(-2000.0, 0.0, 1.0, 1.0)],
                                             pose_covariance=rotated_covariance(900.0, 50.0, 1.0, 0.5),
                                             team_ball_field_mm=(-900.0, 0.0)))
    assert scene3d.update(moved) == 0  # the body and the pose belief did not move, the layers are off
    assert hub_scene(hub) == before
    scene3d.set_layers({"tracked_robots": True})
    scene3d.update(moved)
    scene = hub_scene(hub)
    assert shown(scene, "/meshcat/tracked_robots")
    blocks = [scene[("set_transform", f"/meshcat/tracked_robots/1_1/{i}", None)]["matrix"][12:14] for i in (0, 1)]
    assert blocks == [[-1.0, 0.0], [0.0, 1.5]]
    assert scene[("set_property", "/meshcat/tracked_robots/1_1/0", "color")]["value"][:3] == pytest.approx(
        [0xd6 / 255, 0x2f / 255, 0x1f / 255])  # team 2's colour
    assert scene[("set_transform", "/meshcat/hypotheses/1_1/0", None)] == before[
        ("set_transform", "/meshcat/hypotheses/1_1/0", None)]  # still off: not moved
    with pytest.raises(ValueError):
        scene3d.set_layers({"particles": True})
    with pytest.raises(ValueError):
        scene3d.set_layers({"hypotheses": "yes"})


def test_belief_layers_are_throttled_but_drawn_at_once_when_switched_on():
    hub = CommandHub()
    scene3d = Scene3D(hub, belief_interval_s=3600.0)
    scene3d.update(frame_of(full_beliefs()))
    first = hub_scene(hub)[("set_transform", "/meshcat/hypotheses/1_1/0", None)]
    moved = frame_of(full_beliefs(x_mm=-2000.0))
    moved["robots"]["1.1"]["truth"]["pose"] = [100, 0, 0]
    scene3d.update(moved)
    scene = hub_scene(hub)
    assert scene[("set_transform", "/meshcat/hypotheses/1_1/0", None)] == first  # within the interval
    assert scene[("set_transform", "/meshcat/robots/1_1/body", None)]["matrix"][12] == 0.1  # the body is not
    scene3d.set_layers({"hypotheses": False})
    scene3d.set_layers({"hypotheses": True})
    scene3d.update(moved)
    assert hub_scene(hub)[("set_transform", "/meshcat/hypotheses/1_1/0", None)]["matrix"][12] == -2.0


def post_json(url: str, body) -> tuple[int, dict]:
    request = urllib.request.Request(url, data=json.dumps(body).encode(), headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(request) as reply:
            return reply.status, json.load(reply)
    except urllib.error.HTTPError as error:
        return error.code, json.load(error)


def test_replay_layers_api_switches_the_3d_layers(tmp_path):
    path = write_behaviour_log(tmp_path / "beliefs.mcap")
    server = ReplayServer(path, meshcat=True)
    plain = ReplayServer(path)
    server.start()
    plain.start()
    try:
        assert server.log.ready.wait(10) and plain.log.ready.wait(10)
        deadline = time.monotonic() + 10
        while server.scene is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert json.load(urllib.request.urlopen(server.url + "api/layers")) == BELIEF_LAYERS
        status, layers = post_json(server.url + "api/layers", {"tracked_robots": True})
        assert status == 200 and layers["tracked_robots"] is True
        assert server.scene.layers["tracked_robots"] is True
        deadline = time.monotonic() + 10  # the current frame is drawn again with the layer on
        while "/meshcat/tracked_robots/1_1/0" not in server.hub.scene_paths() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert "/meshcat/tracked_robots/1_1/0" in server.hub.scene_paths()
        assert post_json(server.url + "api/layers", {"tracked_robots": 1})[0] == 400
        assert post_json(plain.url + "api/layers", {"hypotheses": False})[0] == 404  # no 3D view
    finally:
        for each in (server, plain):
            each.stop()
            each.close()
