"""``spl replay LOG.mcap``: a match log in the browser, every robot synchronized by sim time.

A *frame* is one ``world/ground_truth`` message (one motion tick; in file order). Frame
``i`` at sim time ``T`` shows the ground truth of that message and, for every robot, the
newest message of each of its keys logged at or before ``T`` (beliefs: the newest
answer that carried beliefs; head yaw: the newest answer; its own team message; its
behaviour log), the newest game-controller packet, and the team-message links as the
``LinkTracker`` saw them up to ``T``. The live dashboard shows the same frame form.

Behaviour logs: any per-robot key other than sensors/answer/hello
(``robot/<t>/<p>/<name>``, e.g. ``robot/1/3/behaviour``) is read; a message with
``options`` / ``option_path`` / ``inputs`` / ``outputs`` (``dashboards.model.behaviour``)
fills the option activation tree and the symbol tables, any other shows as raw JSON.
A ``behaviour`` field inside a robot's answer or beliefs is read the same way.

The log is indexed once (payloads of the rarely needed messages stay JSON bytes and are
decoded when a frame is asked for); the URL is printed before loading starts.
"""

from __future__ import annotations

import bisect
import json
import logging
import signal
import threading
import time
from array import array
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import msgspec
from msgspec import Struct

from dashboards import model
from dashboards.scene3d import JERSEY_COLOURS, Scene3D
from dashboards.web import CommandHub, HttpError, LatestValue, Request, WebServer, fps_arg, json_call
from match_runtime import messages as m
from match_runtime.config import MOTION_TICK_MS
from match_runtime.keys import parse_robot_key
from match_runtime.recorder import NS_PER_MS, iter_records, relative_topic

log = logging.getLogger(__name__)

MAX_FRAMES_PER_REQUEST = 500
VIEW_FPS = 10.0


class _AnswerLite(Struct):
    tick: int
    team: int
    player: int
    motion: list[Any]  # MotionOutput (array-like): its fields in order, see HEAD_YAW
    team_message: str | None = None
    beliefs: msgspec.Raw = msgspec.Raw(b"null")
    behaviour: msgspec.Raw = msgspec.Raw(b"null")  # not in RobotAnswer yet; read when it appears


HEAD_YAW = m.MotionOutput.__struct_fields__.index("head_yaw_rad")
HEAD_PITCH = (m.MotionOutput.__struct_fields__.index("head_pitch_rad")
              if "head_pitch_rad" in m.MotionOutput.__struct_fields__ else None)


class _SensorsLite(Struct):
    tick: int
    team_messages: list[tuple[int, int, int, int, str]]


class _TruthLite(Struct):
    tick: int
    robots: list[tuple[int, int, Any, float, bool, bool]]


class _GcLite(Struct):
    tick: int
    control_packet: str | None
    score: tuple[int, int]
    state: str


@dataclass
class Series:
    """Values of one kind in sim time order (several may share a time)."""

    times: array = field(default_factory=lambda: array("q"))
    values: list = field(default_factory=list)

    def add(self, time_ms: int, value: Any) -> None:
        self.times.append(time_ms)
        self.values.append(value)

    def at(self, time_ms: int) -> tuple[int, Any] | None:
        index = bisect.bisect_right(self.times, time_ms) - 1
        return (self.times[index], self.values[index]) if index >= 0 else None

    def __len__(self) -> int:
        return len(self.times)


@dataclass
class RobotSeries:
    beliefs: Series = field(default_factory=Series)  # raw JSON of RobotBeliefs
    head_yaw: Series = field(default_factory=Series)
    team_message: Series = field(default_factory=Series)  # base64 payload
    answer_behaviour: Series = field(default_factory=Series)
    extra: dict[str, Series] = field(default_factory=dict)  # other robot/<t>/<p>/<name> keys


class ReplayLog:
    """An indexed match log. ``load()`` fills it (progress in ``progress``, 0..1)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.frame_times = array("q")
        self.frame_raw: list[bytes] = []
        self.robots: dict[str, RobotSeries] = {}
        self.gc_packets = Series()
        self.gc_state = Series()  # (score, state) at each change
        self.controls = Series()
        self.topics: dict[str, int] = {}
        self.extra_kinds: dict[str, bool] = {}  # other per-robot keys: is it a behaviour log
        self.links = model.LinkTimeline()
        self.world_links = model.WorldLinks()
        self.match_id: str | None = None
        self.progress = 0.0
        self.ready = threading.Event()
        self.error: str | None = None
        self._decode_cached = lru_cache(maxsize=4096)(msgspec.json.decode)

    # ------------------------------------------------------------------ loading
    def robot(self, team: int, player: int) -> RobotSeries:
        return self.robots.setdefault(model.rid(team, player), RobotSeries())

    def load(self) -> "ReplayLog":
        try:
            self._load()
        except Exception as error:  # shown on the page instead of a dead server
            log.exception("loading %s failed", self.path)
            self.error = f"{type(error).__name__}: {error}"
        finally:
            self.progress = 1.0
            self.ready.set()
        return self

    def _load(self) -> None:
        answer_decoder = msgspec.json.Decoder(_AnswerLite)
        sensors_decoder = msgspec.json.Decoder(_SensorsLite)
        truth_decoder = msgspec.json.Decoder(_TruthLite)
        gc_decoder = msgspec.json.Decoder(_GcLite)
        size = max(1, self.path.stat().st_size)
        active: dict[str, bool] = {}
        last_gc: tuple | None = None
        with open(self.path, "rb") as stream:
            for count, (channel, message) in enumerate(iter_records(stream)):
                if count % 20000 == 0:
                    self.progress = min(0.99, stream.tell() / size)
                topic = relative_topic(channel.topic)
                if self.match_id is None and channel.topic.startswith("spl/"):
                    self.match_id = channel.topic.split("/")[1]
                self.topics[topic] = self.topics.get(topic, 0) + 1
                t = message.log_time // NS_PER_MS
                data = message.data
                if topic == "world/ground_truth":
                    self.frame_times.append(t)
                    self.frame_raw.append(data)
                    truth = truth_decoder.decode(data)
                    for team, player, *_rest, is_active in truth.robots:
                        active[model.rid(team, player)] = is_active
                        self.robot(team, player)
                    self.links.advance(t)
                    continue
                parsed = parse_robot_key(topic)
                if parsed is not None:
                    team, player, kind = parsed
                    series = self.robot(team, player)
                    name = model.rid(team, player)
                    if kind == "answer":
                        answer = answer_decoder.decode(data)
                        motion = answer.motion
                        series.head_yaw.add(t, (motion[HEAD_YAW] if len(motion) > HEAD_YAW else None,
                                                motion[HEAD_PITCH] if HEAD_PITCH is not None and len(motion) > HEAD_PITCH
                                                else None))
                        if bytes(answer.beliefs) != b"null":
                            series.beliefs.add(t, bytes(answer.beliefs))
                        if bytes(answer.behaviour) != b"null":
                            series.answer_behaviour.add(t, bytes(answer.behaviour))
                        if answer.team_message is not None:
                            series.team_message.add(t, answer.team_message)
                            mates = [other for other in active if other != name
                                     and other.split(".")[0] == str(team) and active[other]]
                            self.links.sent(name, answer.tick * MOTION_TICK_MS, mates)
                    elif kind == "sensors":
                        if b'"team_messages":[]' in data:
                            continue
                        for sender_team, sender_player, sent_ms, arrival_ms, _payload in \
                                sensors_decoder.decode(data).team_messages:
                            self.links.delivered(name, model.rid(sender_team, sender_player), sent_ms, arrival_ms)
                    elif kind not in model.ROBOT_TOPICS:
                        if kind not in self.extra_kinds:  # its first message says what the key is
                            self.extra_kinds[kind] = model.behaviour(msgspec.json.decode(data)) is not None
                        series.extra.setdefault(kind, Series()).add(t, data)
                elif topic == "gc/answer":
                    gc = gc_decoder.decode(data)
                    if gc.control_packet is not None:
                        self.gc_packets.add(t, gc.control_packet)
                    if (tuple(gc.score), gc.state) != last_gc:
                        last_gc = (tuple(gc.score), gc.state)
                        self.gc_state.add(t, last_gc)
                elif topic == "world/teamcomm_stats":
                    self.world_links.add(t, msgspec.json.decode(data).get("teams", {}))
                elif topic == "world/control":
                    self.controls.add(t, msgspec.json.decode(data))
        if not self.frame_times:
            raise ValueError(f"{self.path} holds no world/ground_truth message")

    # ------------------------------------------------------------------ reading
    def __len__(self) -> int:
        return len(self.frame_times)

    def behaviour_topics(self) -> list[str]:
        kinds = {kind for kind, is_behaviour in self.extra_kinds.items() if is_behaviour}
        if any(len(series.answer_behaviour) for series in self.robots.values()):
            kinds.add("answer.behaviour")
        return sorted(kinds)

    def meta(self) -> dict:
        return {
            "kind": "replay", "log": str(self.path), "match_id": self.match_id,
            "loading": not self.ready.is_set(), "progress": self.progress, "error": self.error,
            "frames": len(self), "times": list(self.frame_times) if self.ready.is_set() else [],
            "tick_ms": MOTION_TICK_MS, "robots": sorted(self.robots, key=_robot_order),
            "topics": dict(sorted(self.topics.items())), "behaviour_topics": self.behaviour_topics(),
            "controls": [{"t": t, "request": r} for t, r in zip(self.controls.times, self.controls.values)],
            "field": model.field_meta(),
        }

    def frame(self, index: int) -> dict:
        if not 0 <= index < len(self):
            raise IndexError(f"frame {index} is outside 0..{len(self) - 1}")
        t = self.frame_times[index]
        truth = self._decode_cached(self.frame_raw[index])
        truths = model.truth_robots(truth)
        packet_at = self.gc_packets.at(t)
        packet = model.gc_packet(packet_at[1]) if packet_at else None
        robots = {}
        for name in sorted(self.robots, key=_robot_order):
            series = self.robots[name]
            team, player = (int(part) for part in name.split("."))
            beliefs_at = series.beliefs.at(t)
            beliefs = self._decode_cached(beliefs_at[1]) if beliefs_at else None
            yaw_at = series.head_yaw.at(t)
            message_at = series.team_message.at(t)
            behaviour, behaviour_t, extra = None, None, {}
            answer_behaviour = series.answer_behaviour.at(t)
            if answer_behaviour is not None:
                behaviour = model.behaviour({"behaviour": self._decode_cached(answer_behaviour[1])})
                behaviour_t = answer_behaviour[0]
            for kind, kind_series in sorted(series.extra.items()):
                at = kind_series.at(t)
                if at is None:
                    continue
                decoded = self._decode_cached(at[1])
                found = model.behaviour(decoded)
                if found is not None and behaviour is None:
                    behaviour, behaviour_t = found, at[0]
                else:
                    extra[kind] = {"t": at[0], "message": decoded}
            if behaviour is None and beliefs is not None:
                behaviour = model.behaviour(beliefs)
                behaviour_t = beliefs_at[0] if behaviour is not None else None
            robots[name] = {
                "team": team, "player": player, "truth": truths.get(name),
                "belief": model.belief(beliefs), "belief_t": beliefs_at[0] if beliefs_at else None,
                "head_yaw": yaw_at[1][0] if yaw_at else None,
                "head_pitch": yaw_at[1][1] if yaw_at else None,
                "team_message": model.team_message(message_at[1]) if message_at else None,
                "team_message_t": message_at[0] if message_at else None,
                "behaviour": behaviour, "behaviour_t": behaviour_t, "extra": extra,
                "jersey_colour": _jersey(packet, team, player),
                "penalty": _penalty(packet, team, player),
            }
        state_at = self.gc_state.at(t)
        ball = truth["ball_field_mm"]
        world_links = self.world_links if self.world_links.times else None
        channel = None
        if world_links is not None:
            at = bisect.bisect_right(world_links.times, t) - 1
            if at >= 0:
                channel = (world_links.times[at], world_links.teams[at])
        return {
            "replay": True, "frame": index, "t": t, "tick": truth["tick"],
            "ball": ball if isinstance(ball, list) else [ball["x"], ball["y"], ball["z"]],
            "robots": robots, "team_balls": model.team_balls(robots), "links": self.links.at(t, world_links),
            "gc": packet,
            "channel": {"t": channel[0], "teams": channel[1]} if channel else None,
            "score": list(state_at[1][0]) if state_at else None,
            "game_state": state_at[1][1] if state_at else None,
            "world": None, "status": None,
        }


def _robot_order(name: str) -> tuple[int, int]:
    team, player = name.split(".")
    return int(team), int(player)


def _jersey(packet: dict | None, team: int, player: int) -> int | None:
    if packet is None or not 1 <= team <= len(packet["teams"]):
        return None
    block = packet["teams"][team - 1]
    return JERSEY_COLOURS.get(block["goalkeeper_colour"] if block["goalkeeper"] == player
                              else block["field_player_colour"])


def _penalty(packet: dict | None, team: int, player: int) -> dict | None:
    if packet is None or not 1 <= team <= len(packet["teams"]):
        return None
    players = packet["teams"][team - 1]["players"]
    return players[player - 1] if player <= len(players) else None


class ReplayServer:
    def __init__(self, log_path: str | Path, port: int = 0, *, meshcat: bool = False) -> None:
        self.log = ReplayLog(log_path)
        self.meshcat = meshcat
        self.hub = CommandHub()
        self.scene: Scene3D | None = None
        self.state = LatestValue()
        self.cursor = LatestValue()
        self.stop_event = threading.Event()
        self.web = WebServer(port)
        web = self.web
        web.page("/", "replay.html")
        web.page("/replay", "replay.html")
        web.page("/view", "view.html")
        web.route("GET", "/api/meta", lambda _r: {**self.log.meta(), "meshcat": self.meshcat})
        web.route("GET", "/api/frames", self._frames)
        web.route("GET", "/api/frame", lambda r: self._frame(r.int_arg("i", 0)))
        web.route("POST", "/api/cursor", self._cursor)
        web.route("GET", "/api/layers", lambda _r: dict(self._scene().layers))
        web.route("POST", "/api/layers", lambda r: json_call(self._set_layers, r))
        web.route("GET", "/scene", lambda r: self.hub.stream(fps_arg(r, VIEW_FPS)))
        web.route("GET", "/events", lambda _r: self.state.stream("frame", VIEW_FPS))

    @property
    def url(self) -> str:
        return self.web.url

    def _ready(self) -> None:
        if not self.log.ready.is_set():
            raise HttpError(503, f"still loading the log ({self.log.progress:.0%})")
        if self.log.error:
            raise HttpError(500, self.log.error)

    def _frame(self, index: int) -> dict:
        self._ready()
        try:
            return self.log.frame(index)
        except IndexError as error:
            raise HttpError(404, str(error)) from None

    def _frames(self, request: Request) -> dict:
        self._ready()
        start = max(0, request.int_arg("start", 0))
        count = min(MAX_FRAMES_PER_REQUEST, max(0, request.int_arg("count", 100)))
        end = min(len(self.log), start + count)
        return {"start": start, "frames": [self.log.frame(i) for i in range(start, end)]}

    def _cursor(self, request: Request) -> dict:
        """The page's current frame: the 3D view (``--meshcat``) follows it."""
        self._ready()
        body = request.json()
        index = body.get("frame") if isinstance(body, dict) else None
        if not isinstance(index, int) or not 0 <= index < len(self.log):
            raise HttpError(400, "expected {\"frame\": index}")
        self.cursor.set(index)
        return {"ok": True, "frame": index}

    def _scene(self) -> Scene3D:
        self._ready()
        if self.scene is None:
            raise HttpError(404, "no 3D view: replay with --meshcat")
        return self.scene

    def _set_layers(self, changes: Any) -> dict[str, bool]:
        """Switch 3D belief layers and draw the current frame again with them."""
        layers = self._scene().set_layers(changes)
        index = self.cursor.get()[1]
        if index is not None:
            self.cursor.set(index)
        return layers

    def _follow(self) -> None:
        """Draw the cursor's frame in 3D, at most ``VIEW_FPS`` times a second."""
        version = 0
        while not self.stop_event.is_set():
            new_version, index = self.cursor.wait_newer(version, 0.5)
            if new_version == version or index is None:
                continue
            version = new_version
            frame = self.log.frame(index)
            if self.scene is not None:
                self.scene.update(frame)
            self.state.set(json.dumps(frame, allow_nan=False, default=str))
            self.stop_event.wait(1.0 / VIEW_FPS)

    def start(self) -> None:
        self.web.start()
        loader = threading.Thread(target=self._load, name="replay-load", daemon=True)
        loader.start()

    def _load(self) -> None:
        self.log.load()
        if self.log.error is None:
            if self.meshcat:
                self.scene = Scene3D(self.hub)
            self.cursor.set(0)
            threading.Thread(target=self._follow, name="replay-3d", daemon=True).start()

    def stop(self) -> None:
        self.stop_event.set()

    def close(self) -> None:
        self.web.stop()


def serve_replay(log_path: str | Path, *, port: int = 0, meshcat: bool = False,
                 url_file: Path | None = None) -> int:
    server = ReplayServer(log_path, port, meshcat=meshcat)
    server.start()
    if url_file is not None:
        url_file.write_text(server.url + "\n")
    print(server.url, flush=True)
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: server.stop())
    try:
        while not server.stop_event.wait(0.5):
            pass
    finally:
        server.close()
    time.sleep(0.05)
    return 0
