"""What a live dashboard or view knows about a running match, from the match's keys.

``LiveObserver`` subscribes to the keys any process may read (ground truth, status,
robot answers and sensor frames, game-controller answers) and keeps only the newest of
each, plus counters (cycles, team-message links). Its zenoh callbacks do the least
possible (store the payload, or decode a small part of it) and never wait for a
renderer: a lockstep match is never slowed by a viewer, frames are dropped instead.
``frame()`` builds the dashboards' frame form (``dashboards.model``) on demand.
"""

from __future__ import annotations

import logging
import threading
import time
import typing
from dataclasses import dataclass, field
from typing import Any, Callable

import msgspec
import zenoh
from msgspec import Struct

from dashboards import model
from dashboards.scene3d import JERSEY_COLOURS
from match_runtime import codec
from match_runtime import messages as m
from match_runtime.config import MOTION_TICK_MS, MatchConfig
from match_runtime.keys import KeySpace, parse_robot_key
from match_runtime.transport import query

log = logging.getLogger(__name__)

WORLD_POLL_S = 0.5  # how often the world's paused flag is asked for (QueryState)
DETAILS = ("full", "light")
CONTROL_TYPES = {cls.__name__: cls for cls in typing.get_args(m.ControlRequest)
                 if cls.__name__ not in ("ParticipantDown", "StopMatch", "QueryState")}


class _SensorsLite(Struct):
    """The part of a SensorFrame the dashboards read (msgspec skips the rest)."""

    tick: int
    sim_time_ms: int
    team_messages: list[m.TeamMessageDelivery]


_SENSORS = msgspec.msgpack.Decoder(_SensorsLite)


@dataclass
class RobotLive:
    team: int
    player: int
    last_tick: int = -1
    answers: int = 0  # distinct ticks answered (re-sent answers are not counted twice)
    cognition: int = 0  # answers that carried beliefs
    incarnation: int = 0
    beliefs: m.RobotBeliefs | None = None
    beliefs_tick: int | None = None
    head_yaw: float | None = None
    head_pitch: float | None = None
    team_message: bytes | None = None
    team_message_tick: int | None = None
    team_messages_sent: int = 0
    lagging_now: bool = False
    lagging_reports: int = 0  # status messages (one per sim second) that listed it lagging
    dropped: dict[str, int] = field(default_factory=dict)


class LiveObserver:
    """``detail="full"`` (the dashboard): every per-tick key (answers, sensor frames, GC
    answers) for cycle counts, head yaw, own team messages, observed links and the GC
    packet. ``detail="light"`` (the 3D view): no per-tick key at all, so a lockstep match
    pays nothing per tick for it: ground truth and beliefs come from the world's
    ``QueryState`` reply, asked for at the redraw rate (``poll_hz``), links from the
    world's once-a-second channel statistics; head yaw and the GC packet are absent."""

    def __init__(self, session: zenoh.Session, config: MatchConfig, *, poll_world: bool = True,
                 detail: str = "full") -> None:
        if detail not in DETAILS:
            raise ValueError(f"detail {detail!r} is not one of {DETAILS}")
        self.detail = detail
        self.poll_hz = 1.0 / WORLD_POLL_S
        self.session = session
        self.config = config
        self.keys = KeySpace(config.match_id)
        self.drops = codec.DropCounter()
        self._lock = threading.Lock()
        self._truth_raw: bytes | None = None
        self._truth: m.GroundTruth | None = None
        self._truth_source: bytes | None = None  # the payload ``_truth`` was decoded from
        self.status: m.MatchStatus | None = None
        self.gc: m.GcAnswer | None = None
        self.gc_packet: bytes | None = None
        self.gc_packet_tick: int | None = None
        self.world: dict[str, Any] | None = None  # paused flag and the like, from QueryState
        self.robots: dict[str, RobotLive] = {model.rid(t, p): RobotLive(t, p) for t, p in config.robots()}
        self.links = model.LinkTracker()
        self.world_links = model.WorldLinks()  # the world's channel statistics, when it publishes them
        self._active: dict[str, bool] = {}
        self._stop = threading.Event()
        keys = self.keys
        self._world_state: m.WorldState | None = None
        self._subs = [self._subscribe(keys.match_status, self._on_status)]
        if detail == "full":
            self._subs += [
                self._subscribe(keys.ground_truth, self._on_truth),
                self._subscribe(keys.gc_answer, self._on_gc),
                self._subscribe(keys.robot_answer_any, self._on_answer),
                self._subscribe(f"{keys.prefix}/robot/*/*/sensors", self._on_sensors),
            ]
        self._stats_codec = getattr(codec, "TEAMCOMM_STATS", None)
        if self._stats_codec is not None:
            self._subs.append(self._subscribe(f"{keys.prefix}/world/teamcomm_stats", self._on_teamcomm_stats))
        self._poller = None
        if poll_world:
            self._poller = threading.Thread(target=self._poll_world, name="world-poll", daemon=True)
            self._poller.start()

    # ------------------------------------------------------------------ zenoh callbacks
    def _subscribe(self, key: str, on_payload: Callable[[str, bytes], None]) -> zenoh.Subscriber:
        def handler(sample: zenoh.Sample) -> None:
            topic = str(sample.key_expr)
            try:
                on_payload(topic, sample.payload.to_bytes())
            except (codec.DecodeError, msgspec.DecodeError, msgspec.ValidationError) as error:
                self.drops.drop(topic, str(error))
            except Exception:  # never raise into zenoh's thread
                log.exception("handler for %s failed", topic)

        return self.session.declare_subscriber(key, handler)

    def _on_truth(self, _key: str, payload: bytes) -> None:
        self._truth_raw = payload  # decoded when a frame is drawn: most are never looked at

    def _on_status(self, _key: str, payload: bytes) -> None:
        status = codec.MATCH_STATUS.decode(payload)
        with self._lock:
            self.status = status
            for name, robot in self.robots.items():
                robot.lagging_now = name in status.lagging
                robot.lagging_reports += robot.lagging_now

    def _on_teamcomm_stats(self, _key: str, payload: bytes) -> None:
        stats = self._stats_codec.decode(payload)
        with self._lock:
            self.world_links.add(stats.sim_time_ms, msgspec.to_builtins(stats.teams))

    def _on_gc(self, _key: str, payload: bytes) -> None:
        answer = codec.GC_ANSWER.decode(payload)
        with self._lock:
            self.gc = answer
            if answer.control_packet is not None:
                self.gc_packet, self.gc_packet_tick = answer.control_packet, answer.tick

    def _on_answer(self, key: str, payload: bytes) -> None:
        answer = codec.ROBOT_ANSWER.decode(payload)
        name = model.rid(answer.team, answer.player)
        parsed = parse_robot_key(self.keys.relative(key))
        with self._lock:
            robot = self.robots.get(name)
            if robot is None or parsed is None or parsed[:2] != (answer.team, answer.player):
                return
            if answer.tick <= robot.last_tick and answer.incarnation == robot.incarnation:
                return  # an answer re-sent for a re-sent input
            robot.last_tick, robot.incarnation = answer.tick, answer.incarnation
            robot.answers += 1
            robot.head_yaw = answer.motion.head_yaw_rad
            robot.head_pitch = getattr(answer.motion, "head_pitch_rad", None)
            robot.dropped = answer.dropped
            if answer.beliefs is not None:
                robot.cognition += 1
                robot.beliefs, robot.beliefs_tick = answer.beliefs, answer.tick
            if answer.team_message is not None:
                robot.team_message, robot.team_message_tick = answer.team_message, answer.tick
                robot.team_messages_sent += 1
                mates = [other for other, r in self.robots.items()
                         if r.team == answer.team and other != name and self._active.get(other, True)]
                self.links.sent(name, answer.tick * MOTION_TICK_MS, mates)

    def _on_sensors(self, key: str, payload: bytes) -> None:
        if len(payload) < 2 or payload[0] != codec.SENSOR_FRAME.schema_id or payload[1] != codec.SENSOR_FRAME.version:
            raise codec.DecodeError("not a SensorFrame")
        frame = _SENSORS.decode(memoryview(payload)[2:])
        if not frame.team_messages:
            return
        parsed = parse_robot_key(self.keys.relative(key))
        if parsed is None:
            return
        receiver = model.rid(parsed[0], parsed[1])
        with self._lock:
            for delivery in frame.team_messages:
                self.links.delivered(receiver, model.rid(delivery.sender_team, delivery.sender_player),
                                     delivery.sent_ms, delivery.arrival_ms)

    def _poll_world(self) -> None:
        request = codec.CONTROL_REQUEST.encode(m.QueryState())
        while not self._stop.wait(1.0 / self.poll_hz):
            try:
                state = codec.WORLD_STATE.decode(query(self.session, self.keys.world_control, request, 1.0))
            except (TimeoutError, RuntimeError, codec.DecodeError):
                continue
            except Exception:  # the session is closing
                if self._stop.is_set():
                    return
                log.exception("world poll failed")
                continue
            with self._lock:
                self.world = {"paused": state.paused, "score": list(state.score), "game_state": state.game_state}
                self._world_state = state

    def robot_names(self) -> list[str]:
        with self._lock:
            return list(self.robots)

    def close(self) -> None:
        self._stop.set()
        for sub in self._subs:
            try:
                sub.undeclare()
            except Exception:
                pass

    # ------------------------------------------------------------------ reading
    def truth(self) -> m.GroundTruth | None:
        if self.detail == "light":
            return self._world_state.truth if self._world_state is not None else None
        raw = self._truth_raw
        if raw is not None and (self._truth is None or raw is not self._truth_source):
            try:
                self._truth = codec.GROUND_TRUTH.decode(raw)
                self._truth_source = raw
            except codec.DecodeError as error:
                self.drops.drop(self.keys.ground_truth, str(error))
        return self._truth

    def tick(self) -> int | None:
        truth = self.truth()
        return truth.tick if truth is not None else None

    def frame(self) -> dict:
        """Everything the pages show, in the frame form of ``dashboards.model``."""
        truth = self.truth()
        with self._lock:
            if truth is not None:
                self._active = {model.rid(r.team, r.player): r.active for r in truth.robots}
                if self._active and set(self._active) != set(self.robots):  # no config given: as the world says
                    self.robots = {name: self.robots.get(name) or RobotLive(*map(int, name.split(".")))
                                   for name in sorted(self._active, key=lambda n: tuple(map(int, n.split("."))))}
                self.links.advance(truth.sim_time_ms)
            gc = msgspec.to_builtins(self.gc) if self.gc is not None else None
            if gc is None and self.detail == "light" and self._world_state is not None:
                gc = {"score": list(self._world_state.score), "state": self._world_state.game_state}
            counts = tuple(sum(1 for r in self.robots.values() if r.team == team) for team in (1, 2))
            packet = model.gc_packet(self.gc_packet, counts)
            truths = model.truth_robots(msgspec.to_builtins(truth)) if truth is not None else {}
            robots = {}
            world_beliefs = self._world_state.beliefs if self.detail == "light" and self._world_state else {}
            for name, robot in self.robots.items():
                if self.detail == "light" and name in world_beliefs:
                    robot.beliefs = world_beliefs[name]
                beliefs = msgspec.to_builtins(robot.beliefs) if robot.beliefs is not None else None
                robots[name] = {
                    "team": robot.team, "player": robot.player,
                    "truth": truths.get(name),
                    "belief": model.belief(beliefs), "belief_tick": robot.beliefs_tick,
                    "head_yaw": robot.head_yaw, "head_pitch": robot.head_pitch,
                    "team_message": model.team_message(robot.team_message),
                    "team_message_tick": robot.team_message_tick,
                    "behaviour": model.behaviour(beliefs),
                    "jersey_colour": _jersey(packet, robot.team, robot.player),
                    "penalty": _penalty(packet, robot.team, robot.player),
                    "cycles": {"answers": robot.answers, "cognition": robot.cognition,
                               "last_tick": robot.last_tick if robot.last_tick >= 0 else None,
                               "behind_ticks": (truth.tick - 1 - robot.last_tick
                                                if truth is not None and robot.last_tick >= 0 else None),
                               "lagging_now": robot.lagging_now, "lagging_reports": robot.lagging_reports,
                               "cycle_ms": None,  # not published by the robots yet: absent
                               "incarnation": robot.incarnation},
                    "team_messages_sent": robot.team_messages_sent,
                    "dropped": robot.dropped,
                }
            status = msgspec.to_builtins(self.status) if self.status is not None else None
            world_links = self.world_links if self.world_links.times else None
            links = self.links.view(truth.sim_time_ms, world_links) if truth is not None else []
            channel = None
            if world_links is not None:
                channel = {"t": world_links.times[-1], "teams": world_links.teams[-1]}
            world = dict(self.world) if self.world is not None else None
        return {
            "match_id": self.config.match_id, "mode": self.config.mode, "detail": self.detail,
            "t": truth.sim_time_ms if truth is not None else None,
            "tick": truth.tick if truth is not None else None,
            "ball": [truth.ball_field_mm.x, truth.ball_field_mm.y, truth.ball_field_mm.z] if truth else None,
            "robots": robots, "team_balls": model.team_balls(robots), "links": links, "gc": packet,
            "gc_packet_tick": self.gc_packet_tick,
            "score": gc["score"] if gc else None, "game_state": gc["state"] if gc else None,
            "status": status, "world": world,
            "channel": channel,  # the world's channel statistics (None while it publishes none)
            "drops": self.drops.counts(),
            "wall_time": time.time(),
        }


def _team_block(packet: dict | None, team: int) -> dict | None:
    if packet is None or not 1 <= team <= len(packet["teams"]):
        return None
    return packet["teams"][team - 1]


def _jersey(packet: dict | None, team: int, player: int) -> int | None:
    block = _team_block(packet, team)
    if block is None:
        return None
    colour = block["goalkeeper_colour"] if block["goalkeeper"] == player else block["field_player_colour"]
    return JERSEY_COLOURS.get(colour)


def _penalty(packet: dict | None, team: int, player: int) -> dict | None:
    block = _team_block(packet, team)
    if block is None or player > len(block["players"]):
        return None
    return block["players"][player - 1]
