"""What the dashboards show, computed from the match's messages (shared by live and replay).

Everything here works on the messages' builtin form (``msgspec.to_builtins`` of a live
message equals the JSON the recorder wrote: poses as ``[x, y, theta]``, bytes as
base64), so the live dashboard and the replay show one thing one way. A value the
match does not publish is ``None`` and the pages show it as *absent*; nothing is made up.
"""

from __future__ import annotations

import base64
import bisect
import math
from dataclasses import dataclass, field
from typing import Any

from game_controller import wire
from teamcomm import team_message as tm

LIT_MS = 1000  # a team-message link stays lit (or red) this long after the event, sim ms
OVERDUE_MS = 2000  # a team message not delivered within this (or 2x the largest delay seen) is lost
ROBOT_TOPICS = ("sensors", "answer", "hello")  # per-robot keys of the runtime; any other is extra
BEHAVIOUR_TOPICS = ("behaviour", "behavior")  # robot/<t>/<p>/<one of these>: behaviour log
COVARIANCE_SIGMAS = 2.0  # the pose ellipse and heading wedge the views draw (2 sigma: 86 % in 2D)


def rid(team: int, player: int) -> str:
    return f"{team}.{player}"


def as_bytes(value: Any) -> bytes | None:
    """Bytes from a live message (bytes) or from its JSON form (base64 text)."""
    if value is None:
        return None
    if isinstance(value, (bytes, bytearray, memoryview)):
        return bytes(value)
    try:
        return base64.b64decode(value, validate=True)
    except (ValueError, TypeError):
        return None


def _name(enum_value: Any) -> str:
    return enum_value.name.lower() if hasattr(enum_value, "name") else str(enum_value)


def _colour(value: int) -> str:
    try:
        return wire.TeamColour(value).name.lower()
    except ValueError:
        return str(value)


# --------------------------------------------------------------------------- game controller
def gc_packet(packet: Any, players: tuple[int, int] | None = None) -> dict | None:
    """The GameController3 broadcast as the dashboard shows it (None when not decodable).

    Teams are listed as in the packet (team 1 first, as the simulator's game controller
    sends them); ``kicking_team`` is 1, 2 or None. ``players`` limits the player rows to
    the robots of the match (otherwise ``playersPerTeam``)."""
    raw = as_bytes(packet)
    if raw is None:
        return None
    try:
        data = wire.decode_control_data(raw)
    except wire.WireError:
        return None
    numbers = [team.team_number for team in data.teams]
    kicking = numbers.index(data.kicking_team) + 1 if data.kicking_team in numbers else None
    teams = []
    for index, team in enumerate(data.teams):
        count = players[index] if players else data.players_per_team
        teams.append({
            "team": index + 1, "number": team.team_number, "score": team.score,
            "field_player_colour": _colour(team.field_player_colour),
            "goalkeeper_colour": _colour(team.goalkeeper_colour),
            "goalkeeper": team.goalkeeper, "message_budget": team.message_budget,
            "penalty_shot": team.penalty_shot, "single_shots": team.single_shots,
            "players": [{"player": number, "penalty": _name(robot.penalty),
                         "secs_till_unpenalised": robot.secs_till_unpenalised}
                        for number, robot in enumerate(team.players[:count], start=1)],
        })
    return {
        "packet_number": data.packet_number, "state": _name(data.state),
        "set_play": _name(data.set_play), "game_phase": _name(data.game_phase),
        "competition_phase": _name(data.competition_phase), "first_half": data.first_half,
        "kicking_team": kicking, "secs_remaining": data.secs_remaining,
        "secondary_time": data.secondary_time, "teams": teams,
    }


# --------------------------------------------------------------------------- team messages
def team_message(payload: Any) -> dict | None:
    """A robot's own team message, decoded (what it says about itself), or None."""
    raw = as_bytes(payload)
    if raw is None:
        return None
    try:
        message = tm.decode(raw)
    except ValueError:
        return None
    try:
        symbol = tm.SoccerSymbol(message.soccer_symbol).name.lower()
    except ValueError:
        symbol = str(message.soccer_symbol)
    return {
        "timestamp_ms": message.timestamp_ms, "pose": [message.x_mm, message.y_mm, message.theta_rad],
        "pose_quality": message.pose_quality, "soccer_symbol": None if symbol == "none" else symbol,
        "role_code": message.role or None, "pass_target": message.pass_target or None,
        "ball": None if message.ball_age_ms == tm.BALL_AGE_NEVER else [message.ball_x_mm, message.ball_y_mm],
        "kick_target": list(message.kick_target_mm) if message.kick_target_mm else None,
        "observations": len(message.observations), "bytes": len(raw),
    }


# --------------------------------------------------------------------------- behaviour log
def behaviour(message: Any) -> dict | None:
    """The behaviour content of a behaviour-log message, answer or beliefs (None if none).

    Reads what exists: ``options`` (the activation tree, root first: each an object with
    ``name`` and optionally ``depth``, ``state``, ``option_ms``, ``state_ms``, or just a
    name), else ``option_path`` (names); ``inputs`` / ``input_symbols`` and ``outputs`` /
    ``output_symbols`` (objects symbol -> value). Anything else stays in ``other``."""
    if not isinstance(message, dict):
        return None
    nested = message.get("behaviour") or message.get("behavior")
    if isinstance(nested, dict):
        return behaviour(nested)
    options_raw = message.get("options")
    if options_raw is None:
        options_raw = message.get("activation") or message.get("option_path")
    inputs = message.get("inputs", message.get("input_symbols"))
    outputs = message.get("outputs", message.get("output_symbols"))
    if options_raw is None and inputs is None and outputs is None:
        return None
    options = []
    for depth, entry in enumerate(options_raw or []):
        if isinstance(entry, str):
            options.append({"name": entry, "depth": depth})
        elif isinstance(entry, dict) and "name" in entry:
            options.append({"depth": depth, **entry})
    known = {"options", "activation", "option_path", "inputs", "input_symbols", "outputs",
             "output_symbols", "tick", "team", "player", "sim_time_ms"}
    return {
        "options": options,
        "option_path": [option["name"] for option in options],
        "inputs": inputs if isinstance(inputs, dict) else {},
        "outputs": outputs if isinstance(outputs, dict) else {},
        "other": {key: value for key, value in message.items() if key not in known},
    }


def _lists(value: Any) -> Any:
    """Tuples (live messages) as lists (their JSON form), so live and replay frames are equal."""
    return [_lists(v) for v in value] if isinstance(value, (list, tuple)) else value


def pose_spread(covariance: Any) -> dict | None:
    """Standard deviations and the ``COVARIANCE_SIGMAS`` ellipse of a pose covariance
    (xx, xy, xt, yy, yt, tt of x mm, y mm, theta rad). ``std``: [x mm, y mm, theta rad];
    ``ellipse``: [semi-major mm, semi-minor mm, major axis direction rad in (-pi/2, pi/2]]
    in the field frame. None when the robot publishes none (all zero) or it is not finite."""
    if not covariance or len(covariance) != 6 or not any(covariance):
        return None
    if not all(math.isfinite(v) for v in covariance):
        return None
    xx, xy, _xt, yy, _yt, tt = covariance
    centre, radius = (xx + yy) / 2, math.hypot((xx - yy) / 2, xy)
    return {
        "std": [math.sqrt(max(0.0, xx)), math.sqrt(max(0.0, yy)), math.sqrt(max(0.0, tt))],
        "ellipse": [COVARIANCE_SIGMAS * math.sqrt(max(0.0, centre + radius)),
                    COVARIANCE_SIGMAS * math.sqrt(max(0.0, centre - radius)), 0.5 * math.atan2(2 * xy, xx - yy)],
    }


def belief(beliefs: dict | None) -> dict | None:
    """RobotBeliefs in the dashboards' form; fields the robot does not publish are None
    (an empty hypothesis list and an all-zero covariance are the defaults of a stack that
    does not fill them; an empty ``robots`` list is a real "tracks nobody")."""
    if beliefs is None:
        return None
    spread = pose_spread(beliefs.get("pose_covariance"))
    hypotheses = _lists(beliefs.get("hypotheses")) or None
    return {
        "pose": _lists(beliefs.get("pose_field")), "quality": beliefs.get("pose_quality"),
        "ball": _lists(beliefs.get("ball_field_mm")), "ball_age_ms": beliefs.get("ball_age_ms"),
        "role": beliefs.get("role"), "game_state": beliefs.get("game_state"),
        "covariance": _lists(beliefs.get("pose_covariance")) if spread else None,
        "std": spread["std"] if spread else None, "ellipse": spread["ellipse"] if spread else None,
        "hypotheses": hypotheses,  # [x mm, y mm, theta rad, weight], best first
        "hypothesis_count": len(hypotheses) if hypotheses else None,
        "team_ball": _lists(beliefs.get("team_ball_field_mm")),
        "team_ball_age_ms": beliefs.get("team_ball_age_ms"),
        "robots": _lists(beliefs.get("robots", [])),  # tracked robots: [x mm, y mm, team 0/1/2]
        "planned_path": beliefs.get("planned_path_field_mm"),  # not published yet: absent
    }


def team_balls(robots: dict[str, dict]) -> dict[str, dict]:
    """Per team ("1", "2") the team ball of its robot with the freshest one (smallest
    ``team_ball_age_ms``, then the lowest player): ``{"ball": [x, y], "age_ms", "robot"}``.
    Teammates share one team ball, so the views draw one marker per team."""
    best: dict[str, tuple[int, int, dict]] = {}
    for name, robot in robots.items():
        shown = robot.get("belief")
        if not shown or shown.get("team_ball") is None or (shown.get("team_ball_age_ms") or 0) < 0:
            continue
        entry = (shown.get("team_ball_age_ms") or 0, robot["player"],
                 {"ball": shown["team_ball"], "age_ms": shown.get("team_ball_age_ms"), "robot": name})
        team = str(robot["team"])
        if team not in best or entry[:2] < best[team][:2]:
            best[team] = entry
    return {team: entry[2] for team, entry in sorted(best.items())}


def truth_robots(truth: dict | None) -> dict[str, dict]:
    if truth is None:
        return {}
    out = {}
    for robot in truth.get("robots", []):
        team, player, pose, height, fallen, active = robot
        out[rid(team, player)] = {"pose": pose, "height_m": height, "fallen": fallen, "active": active}
    return out


# --------------------------------------------------------------------------- team links
@dataclass
class LinkStats:
    sent: int = 0  # messages the sender handed over while the receiver was on the field
    delivered: int = 0
    lost: int = 0  # not delivered within the overdue time
    delay_last_ms: int | None = None
    delay_sum_ms: int = 0
    last_delivery_ms: int | None = None
    last_loss_ms: int | None = None

    def view(self, now_ms: int, world: tuple[dict, int | None, int | None] | None = None) -> dict:
        """Observed counts, the world's own statistics of the link (``world``: its newest
        ``TeamcommStats`` entry and when its lost count last went up), and the state the
        views colour the link with: ``lit`` (delivered within LIT_MS), ``lost`` (lost
        within LIT_MS: by the world's count when it publishes one, else not delivered
        within the overdue time) or ``idle``."""
        judged = self.delivered + self.lost
        delivery_ms = self.last_delivery_ms
        if delivery_ms is None and world is not None:  # nothing observed: the world's count rose
            delivery_ms = world[2]
        lit = delivery_ms is not None and 0 <= now_ms - delivery_ms < LIT_MS
        loss_ms = self.last_loss_ms if world is None else world[1]
        red = loss_ms is not None and 0 <= now_ms - loss_ms < LIT_MS
        delivered_ms = delivery_ms if delivery_ms is not None else -1
        return {
            "sent": self.sent, "delivered": self.delivered, "lost": self.lost,
            "loss": self.lost / judged if judged else None,
            "delay_last_ms": self.delay_last_ms,
            "delay_mean_ms": self.delay_sum_ms / self.delivered if self.delivered else None,
            "world": world[0] if world is not None else None,
            "state": "lost" if red and (not lit or loss_ms >= delivered_ms) else "lit" if lit else "idle",
        }


def link_key(name: str) -> tuple[str, str] | None:
    """``"1.2->1.4"`` -> ("1.2", "1.4")."""
    parts = name.split("->")
    return (parts[0], parts[1]) if len(parts) == 2 else None


class WorldLinks:
    """The world's per-link channel statistics (``world/teamcomm_stats``, once a sim
    second) over time: the newest entry at a time and when a link's lost count last rose."""

    def __init__(self) -> None:
        self.times: list[int] = []
        self.entries: list[dict[tuple[str, str], tuple[dict, int | None, int | None]]] = []
        self.teams: list[dict[str, dict]] = []

    def add(self, time_ms: int, teams: dict) -> None:
        previous = self.entries[-1] if self.entries else {}
        entry = {}
        team_totals = {}
        for team, block in (teams or {}).items():
            if not isinstance(block, dict):
                continue
            team_totals[str(team)] = {k: v for k, v in block.items() if k != "links"}
            for name, stats in (block.get("links") or {}).items():
                key = link_key(name)
                if key is None:
                    continue
                before = previous.get(key)
                last_loss = before[1] if before else None
                last_delivery = before[2] if before else None
                if stats.get("lost", 0) > (before[0].get("lost", 0) if before else 0):
                    last_loss = time_ms
                if stats.get("delivered", 0) > (before[0].get("delivered", 0) if before else 0):
                    last_delivery = time_ms
                summary = {k: v for k, v in stats.items() if k != "delay_histogram"}
                entry[key] = (summary, last_loss, last_delivery)
        self.times.append(time_ms)
        self.entries.append(entry)
        self.teams.append(team_totals)

    def at(self, time_ms: int) -> tuple[dict[tuple[str, str], tuple[dict, int | None, int | None]], dict] | None:
        index = bisect.bisect_right(self.times, time_ms) - 1
        return (self.entries[index], self.teams[index]) if index >= 0 else None


def merge_links(observed: dict[tuple[str, str], LinkStats], now_ms: int,
                world: WorldLinks | None) -> list[dict]:
    at = world.at(now_ms) if world is not None else None
    world_entries = at[0] if at is not None else None
    keys = set(observed) | set(world_entries or {})
    out = []
    for key in sorted(keys):
        stats = observed.get(key) or LinkStats()
        entry = world_entries.get(key) if world_entries is not None else None
        if world_entries is not None and entry is None:
            entry = ({}, None, None)
        out.append({"from": key[0], "to": key[1], **stats.view(now_ms, entry)})
    return out


@dataclass
class LinkTracker:
    """Team-message links between teammates, as observed on the match's keys.

    ``sent`` comes from the sender's answer (``team_message``), ``delivered`` from the
    receiver's sensor frame (``team_messages``); a message still not delivered after
    ``OVERDUE_MS`` (or twice the largest delay seen) counts as lost. Feed events in sim
    time order and call ``advance`` with the current sim time."""

    links: dict[tuple[str, str], LinkStats] = field(default_factory=dict)
    _pending: dict[tuple[str, int], tuple[set[str], int]] = field(default_factory=dict)
    _lost: dict[tuple[str, int, str], int] = field(default_factory=dict)  # for late deliveries
    _early: set[tuple[str, int, str]] = field(default_factory=set)
    max_delay_ms: int = 0

    def link(self, sender: str, receiver: str) -> LinkStats:
        return self.links.setdefault((sender, receiver), LinkStats())

    @property
    def overdue_ms(self) -> int:
        return max(OVERDUE_MS, 2 * self.max_delay_ms)

    def sent(self, sender: str, sent_ms: int, receivers: list[str]) -> None:
        waiting = set()
        for receiver in receivers:
            self.link(sender, receiver).sent += 1
            if (sender, sent_ms, receiver) in self._early:
                self._early.discard((sender, sent_ms, receiver))
            else:
                waiting.add(receiver)
        if waiting:
            self._pending[(sender, sent_ms)] = (waiting, sent_ms)

    def delivered(self, receiver: str, sender: str, sent_ms: int, arrival_ms: int) -> None:
        stats = self.link(sender, receiver)
        delay = arrival_ms - sent_ms
        stats.delivered += 1
        stats.delay_last_ms = delay
        stats.delay_sum_ms += delay
        stats.last_delivery_ms = arrival_ms
        self.max_delay_ms = max(self.max_delay_ms, delay)
        pending = self._pending.get((sender, sent_ms))
        if pending is not None and receiver in pending[0]:
            pending[0].discard(receiver)
            if not pending[0]:
                del self._pending[(sender, sent_ms)]
        elif self._lost.pop((sender, sent_ms, receiver), None) is not None:
            stats.lost -= 1  # it was only late
        else:
            self._early.add((sender, sent_ms, receiver))  # seen before its send (live races)

    def advance(self, now_ms: int) -> None:
        limit = now_ms - self.overdue_ms
        for key in [k for k, (_r, sent) in self._pending.items() if sent < limit]:
            receivers, sent_ms = self._pending.pop(key)
            for receiver in receivers:
                stats = self.link(key[0], receiver)
                stats.lost += 1
                stats.last_loss_ms = now_ms
                self._lost[(key[0], sent_ms, receiver)] = now_ms
        forget = now_ms - 10 * self.overdue_ms
        if len(self._lost) > 10000:
            self._lost = {k: t for k, t in self._lost.items() if t > forget}
        if len(self._early) > 10000:
            self._early = {k for k in self._early if k[1] > forget}

    def view(self, now_ms: int, world: WorldLinks | None = None) -> list[dict]:
        return merge_links(self.links, now_ms, world)


class LinkTimeline:
    """Link states at any sim time of a log (replay): the tracker runs once over the whole
    log and every link keeps a copy of its stats at each of its changes."""

    def __init__(self) -> None:
        self.tracker = LinkTracker()
        self._times: dict[tuple[str, str], list[int]] = {}
        self._stats: dict[tuple[str, str], list[LinkStats]] = {}

    def _keep(self, time_ms: int, keys: list[tuple[str, str]]) -> None:
        for key in keys:
            times = self._times.setdefault(key, [])
            stats = self._stats.setdefault(key, [])
            copy = LinkStats(**vars(self.tracker.links[key]))
            if times and times[-1] == time_ms:
                stats[-1] = copy
            else:
                times.append(time_ms)
                stats.append(copy)

    def sent(self, sender: str, sent_ms: int, receivers: list[str]) -> None:
        self.tracker.sent(sender, sent_ms, receivers)
        self._keep(sent_ms, [(sender, receiver) for receiver in receivers])

    def delivered(self, receiver: str, sender: str, sent_ms: int, arrival_ms: int) -> None:
        self.tracker.delivered(receiver, sender, sent_ms, arrival_ms)
        self._keep(arrival_ms, [(sender, receiver)])

    def advance(self, now_ms: int) -> None:
        before = {key: stats.lost for key, stats in self.tracker.links.items()}
        self.tracker.advance(now_ms)
        self._keep(now_ms, [key for key, stats in self.tracker.links.items() if stats.lost != before.get(key)])

    def at(self, time_ms: int, world: WorldLinks | None = None) -> list[dict]:
        observed = {}
        for key in self._times:
            index = bisect.bisect_right(self._times[key], time_ms) - 1
            if index >= 0:
                observed[key] = self._stats[key][index]
        return merge_links(observed, time_ms, world)


def field_meta(field_dims: Any = None) -> dict:
    """The field's dimensions and line segments for the pages' 2D field view."""
    from dataclasses import asdict

    from match_runtime.field import FIELD

    field_dims = field_dims or FIELD
    return {**asdict(field_dims), "half_length_mm": field_dims.half_length_mm,
            "half_width_mm": field_dims.half_width_mm,
            "line_segments": [[list(a), list(b)] for a, b in field_dims.line_segments()]}
