"""The simulated wireless network between robots, per link, in sim time, seeded.

A link is one (sender, receiver) pair of robots, ``(team, player)`` with team 1 or 2 as
in the key space. A team message handed over at sim time t by the sender goes through
every link to an active teammate independently:

1. Gilbert-Elliott burst state: the link's two-state Markov chain steps once per message
   (good -> bad with ``burst_p_gb``, bad -> good with ``burst_p_bg``; it starts good), then
   the message is lost with ``burst_loss_good`` or ``burst_loss_bad`` of the new state.
   With the default ``burst_p_gb = 0`` the chain never leaves the good state.
2. Bernoulli loss ``loss``, independent of the burst state. A link that is ``down``
   loses everything.
3. Delay: ``delay_ms`` plus jitter, a zero-mean draw with standard deviation
   ``jitter_ms`` (``jitter_distribution`` "normal", or "uniform" on +-sqrt(3) jitter_ms);
   a negative total is cut to 0. With probability ``reorder`` the message is held back
   by a further ``reorder_delay_ms`` so later messages overtake it (jitter alone also
   reorders). The arrival is ``t + max(round(delay), tick_ms)``: never in the sender's
   own tick. Delivery happens inside the first receiver tick at or after the arrival.
4. Duplication: with probability ``duplicate`` a delivered message arrives a second
   time, with its own delay draw.

Randomness: every link has its own generator, seeded from (seed, sender, receiver), and
draws the same fixed number of uniforms per message whatever the parameters are, so a
link's fate depends only on the seed and on what was sent on that link, and a change of
one parameter does not shift the draws of another. The world calls ``send`` in a fixed
order (robots by team and player) and ``due`` once per tick, so lockstep runs are
reproducible message by message.

Parameters come in layers, later ones winning field by field: ``ChannelConfig.defaults``,
then ``teams[<sending team>]``, then ``links["T.P->T.Q"]`` (both from the match config,
strict JSON, see ``load_channel_config``), then every live ``ChannelChange`` given to
``apply`` in order (scope: all links, one team, or one link). A change with
``reset=True`` first puts the links of its scope back to the match config. A change
applies to messages sent after it, i.e. from the tick it is applied in (the world
applies control requests at the start of a tick, before it hands over that tick's team
messages); messages already in flight keep their fate.
"""

from __future__ import annotations

import bisect
import heapq
import itertools
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from statistics import NormalDist
from typing import Any, Iterable, Literal

import msgspec
import numpy as np
from msgspec import Struct

# Nothing of match_runtime is imported at import time (TeamMessageDelivery is imported in
# ``due``): match_runtime.messages may import ChannelChange for its control requests and
# match_runtime.config may embed ChannelConfig, without an import cycle.

RobotId = tuple[int, int]
Link = tuple[RobotId, RobotId]
TEAMS = (1, 2)
MAX_PLAYERS_PER_TEAM = 7  # as match_runtime.config (a test keeps the two equal)

JitterDistribution = Literal["normal", "uniform"]

# Delay histogram: bin i counts delays in [edges[i-1], edges[i]) sim ms, bin 0 from 0, the
# last bin everything from the last edge on (len(edges) + 1 bins).
DELAY_BIN_EDGES_MS: tuple[int, ...] = (
    20, 40, 60, 80, 100, 150, 200, 250, 300, 400, 500, 750, 1000, 2000)

_DRAWS = 7  # uniforms per message and link: GE step, GE loss, loss, jitter, reorder, dup, dup jitter
_NORMAL = NormalDist()
_SQRT3 = math.sqrt(3.0)
_LINK = re.compile(r"^(\d+)\.(\d+)->(\d+)\.(\d+)$")

_PROBABILITIES = ("loss", "duplicate", "reorder", "burst_p_gb", "burst_p_bg",
                  "burst_loss_good", "burst_loss_bad")
_DURATIONS = ("delay_ms", "jitter_ms", "reorder_delay_ms")


class ChannelConfigError(ValueError):
    """A channel configuration or change that is not valid."""


def _check_fields(params: Any) -> None:
    """Range checks shared by LinkParams, LinkOverride and ChannelChange (None: not set)."""
    for name in _PROBABILITIES:
        value = getattr(params, name)
        if value is not None and not (isinstance(value, (int, float)) and not isinstance(value, bool)
                                      and 0.0 <= value <= 1.0):
            raise ChannelConfigError(f"{name}: {value!r} is not a probability in 0..1")
    for name in _DURATIONS:
        value = getattr(params, name)
        if value is not None and not (isinstance(value, (int, float)) and not isinstance(value, bool)
                                      and math.isfinite(value) and value >= 0):
            raise ChannelConfigError(f"{name}: {value!r} must be a finite number of ms >= 0")
    distribution = params.jitter_distribution
    if distribution is not None and distribution not in ("normal", "uniform"):
        raise ChannelConfigError(f"jitter_distribution: {distribution!r} is not normal or uniform")
    if params.down is not None and not isinstance(params.down, bool):
        raise ChannelConfigError(f"down: {params.down!r} is not true or false")


class LinkParams(Struct, frozen=True, forbid_unknown_fields=True):
    """Everything that decides a link's behaviour. Probabilities 0..1, sim ms."""

    loss: float = 0.0  # Bernoulli loss probability per message and receiver
    delay_ms: float = 0.0  # mean delay (the tick is the minimum)
    jitter_ms: float = 0.0  # standard deviation of the delay
    jitter_distribution: JitterDistribution = "normal"
    duplicate: float = 0.0  # probability that a delivered message arrives twice
    reorder: float = 0.0  # probability that a message is held back by reorder_delay_ms
    reorder_delay_ms: float = 100.0
    burst_p_gb: float = 0.0  # Gilbert-Elliott: good -> bad per message (0: no bursts)
    burst_p_bg: float = 1.0  # bad -> good per message; mean burst length 1 / p_bg
    burst_loss_good: float = 0.0  # loss probability in the good state
    burst_loss_bad: float = 1.0  # loss probability in the bad state
    down: bool = False  # the link loses everything

    def __post_init__(self) -> None:
        _check_fields(self)

    @property
    def stationary_loss(self) -> float:
        """Long-run loss rate of these parameters (burst and Bernoulli loss combined)."""
        if self.down:
            return 1.0
        total = self.burst_p_gb + self.burst_p_bg
        bad = self.burst_p_gb / total if total > 0 else 0.0
        burst = (1 - bad) * self.burst_loss_good + bad * self.burst_loss_bad
        return 1 - (1 - burst) * (1 - self.loss)


class LinkOverride(Struct, frozen=True, forbid_unknown_fields=True):
    """Some fields of LinkParams; None (or absent in JSON) keeps the value underneath."""

    loss: float | None = None
    delay_ms: float | None = None
    jitter_ms: float | None = None
    jitter_distribution: JitterDistribution | None = None
    duplicate: float | None = None
    reorder: float | None = None
    reorder_delay_ms: float | None = None
    burst_p_gb: float | None = None
    burst_p_bg: float | None = None
    burst_loss_good: float | None = None
    burst_loss_bad: float | None = None
    down: bool | None = None

    def __post_init__(self) -> None:
        _check_fields(self)

    def fields(self) -> dict[str, Any]:
        """The fields that are set."""
        return {name: value for name in LinkOverride.__struct_fields__
                if (value := getattr(self, name)) is not None}

    def merged_into(self, params: LinkParams) -> LinkParams:
        fields = self.fields()
        return msgspec.structs.replace(params, **fields) if fields else params


class ChannelChange(LinkOverride, tag=True, frozen=True, forbid_unknown_fields=True):
    """A live change of the channel (``spl inject``, the control key, the dashboard).

    Scope: every link (neither ``team`` nor ``link``), the links of one sending team
    (``team``: 1 or 2), or one link (``link``: ``"1.2->1.4"``, sender -> receiver).
    ``reset`` first returns the scope's links to the match config. Burst loss is switched
    off with ``burst_p_gb=0``.
    """

    team: int | None = None
    link: str | None = None
    reset: bool = False

    def __post_init__(self) -> None:
        _check_fields(self)
        if self.team is not None and self.link is not None:
            raise ChannelConfigError("team and link: give one scope, not both")
        if self.team is not None and (isinstance(self.team, bool) or self.team not in TEAMS):
            raise ChannelConfigError(f"team: {self.team!r} is not 1 or 2")
        if self.link is not None:
            parse_link(self.link)

    @property
    def scope(self) -> str:
        if self.link is not None:
            return f"link {self.link}"
        return f"team {self.team}" if self.team is not None else "all links"

    def covers(self, link: Link) -> bool:
        if self.link is not None:
            return parse_link(self.link) == link
        return self.team is None or link[0][0] == self.team

    def describe(self) -> str:
        """One line for the match log: ``all links: loss=0.5 delay_ms=200``."""
        parts = (["reset"] if self.reset else []) + [f"{k}={v}" for k, v in self.fields().items()]
        return f"{self.scope}: {' '.join(parts) or 'no change'}"


def parse_link(text: str) -> Link:
    """``"1.2->1.4"`` -> ((1, 2), (1, 4)); a link joins two robots of one team."""
    match = _LINK.match(text) if isinstance(text, str) else None
    if match is None:
        raise ChannelConfigError(f"link {text!r}: expected SENDER->RECEIVER as T.P->T.P, e.g. 1.2->1.4")
    sender = (int(match.group(1)), int(match.group(2)))
    receiver = (int(match.group(3)), int(match.group(4)))
    for team, player in (sender, receiver):
        if team not in TEAMS or not 1 <= player <= MAX_PLAYERS_PER_TEAM:
            raise ChannelConfigError(f"link {text!r}: robot {team}.{player} does not exist "
                             f"(team 1 or 2, player 1..{MAX_PLAYERS_PER_TEAM})")
    if sender[0] != receiver[0] or sender == receiver:
        raise ChannelConfigError(f"link {text!r}: team messages go between two robots of one team")
    return sender, receiver


def link_name(link: Link) -> str:
    (st, sp), (rt, rp) = link
    return f"{st}.{sp}->{rt}.{rp}"


def parse_burst_option(text: str) -> dict[str, float]:
    """``--burst P_GB,P_BG[,LOSS_GOOD[,LOSS_BAD]]`` -> ChannelChange fields."""
    names = ("burst_p_gb", "burst_p_bg", "burst_loss_good", "burst_loss_bad")
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        values = []
    if not 2 <= len(values) <= 4:
        raise ChannelConfigError(f"--burst {text!r}: expected P_GB,P_BG[,LOSS_GOOD[,LOSS_BAD]]")
    return dict(zip(names, values))


class ChannelConfig(Struct, frozen=True, forbid_unknown_fields=True):
    """The match config's channel block: defaults, then per-team and per-link overrides."""

    defaults: LinkParams = LinkParams()
    teams: dict[int, LinkOverride] = {}  # sending team 1 or 2
    links: dict[str, LinkOverride] = {}  # "1.2->1.4"

    def __post_init__(self) -> None:
        for team in self.teams:
            if team not in TEAMS:
                raise ChannelConfigError(f"teams: {team!r} is not 1 or 2")
        for name in self.links:
            parse_link(name)

    def params_for(self, link: Link) -> LinkParams:
        params = self.defaults
        team = self.teams.get(link[0][0])
        if team is not None:
            params = team.merged_into(params)
        override = self.links.get(link_name(link))
        return override.merged_into(params) if override is not None else params


class _RawChannelConfig(Struct, forbid_unknown_fields=True):
    defaults: msgspec.Raw = msgspec.Raw(b"{}")
    teams: dict[str, msgspec.Raw] = {}
    links: dict[str, msgspec.Raw] = {}


def _decode(raw: bytes, kind: type, where: str, source: str) -> Any:
    try:
        return msgspec.json.decode(raw, type=kind)
    except msgspec.ValidationError as error:
        raise ChannelConfigError(f"{source}: {where}: {error}") from None


def parse_channel_config(data: bytes | str, source: str = "<channel config>") -> ChannelConfig:
    """Strict: an unknown key or a bad value is an error naming the file and the key."""
    raw = data.encode() if isinstance(data, str) else data
    try:
        top = msgspec.json.decode(raw, type=_RawChannelConfig)
    except msgspec.ValidationError as error:
        raise ChannelConfigError(f"{source}: {error}") from None
    except msgspec.DecodeError as error:
        raise ChannelConfigError(f"{source}: not valid JSON: {error}") from None
    defaults = _decode(top.defaults, LinkParams, "defaults", source)
    teams: dict[int, LinkOverride] = {}
    for key, value in top.teams.items():
        if key not in ("1", "2"):
            raise ChannelConfigError(f"{source}: teams: key {key!r} is not team 1 or 2")
        teams[int(key)] = _decode(value, LinkOverride, f"teams.{key}", source)
    links: dict[str, LinkOverride] = {}
    for key, value in top.links.items():
        try:
            parse_link(key)
        except ChannelConfigError as error:
            raise ChannelConfigError(f"{source}: links: {error}") from None
        links[key] = _decode(value, LinkOverride, f"links.{key}", source)
    return ChannelConfig(defaults=defaults, teams=teams, links=links)


def load_channel_config(path: Path | str) -> ChannelConfig:
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as error:
        raise ChannelConfigError(f"{path}: {error.strerror}") from None
    return parse_channel_config(data, str(path))


def check_change(change: Any) -> ChannelChange:
    """A ChannelChange (validated when it was built or decoded), or ChannelConfigError."""
    if not isinstance(change, ChannelChange):
        raise ChannelConfigError(f"expected ChannelChange, got {type(change).__name__}")
    return change


# --------------------------------------------------------------------------- statistics
@dataclass
class LinkStats:
    """One link. ``delivered`` counts first copies, ``duplicated`` the extra ones, so
    ``sent == delivered + lost + in_flight``."""

    sent: int = 0
    delivered: int = 0
    lost: int = 0
    duplicated: int = 0
    reordered: int = 0  # arrived after a message sent later on this link
    in_flight: int = 0  # first copies not arrived yet
    delay_counts: list[int] = field(default_factory=lambda: [0] * (len(DELAY_BIN_EDGES_MS) + 1))
    _delay_sum: float = 0.0
    _delay_sq_sum: float = 0.0

    def add_delay(self, delay_ms: int) -> None:
        self.delay_counts[bisect.bisect_right(DELAY_BIN_EDGES_MS, delay_ms)] += 1
        self._delay_sum += delay_ms
        self._delay_sq_sum += delay_ms * delay_ms

    @property
    def arrivals(self) -> int:
        return self.delivered + self.duplicated

    @property
    def delay_mean_ms(self) -> float | None:
        return self._delay_sum / self.arrivals if self.arrivals else None

    @property
    def delay_std_ms(self) -> float | None:
        n = self.arrivals
        if n < 2:
            return None
        mean = self._delay_sum / n
        return math.sqrt(max(0.0, (self._delay_sq_sum - n * mean * mean) / (n - 1)))

    def summary(self) -> dict[str, Any]:
        mean, std = self.delay_mean_ms, self.delay_std_ms
        return {"sent": self.sent, "delivered": self.delivered, "lost": self.lost,
                "duplicated": self.duplicated, "reordered": self.reordered,
                "in_flight": self.in_flight,
                "delay_mean_ms": None if mean is None else round(mean, 3),
                "delay_std_ms": None if std is None else round(std, 3),
                "delay_histogram": {"edges_ms": list(DELAY_BIN_EDGES_MS),
                                    "counts": list(self.delay_counts)}}


@dataclass
class TeamStats:
    """One sending team: its links added up, plus what only the world knows."""

    budget_used: int = 0  # messages the team's robots handed over (one per broadcast)
    sent: int = 0  # link transmissions: one per message and receiving teammate
    delivered: int = 0
    lost: int = 0
    duplicated: int = 0
    rejected: int = 0  # messages the world's security check refused (record_rejected)

    def summary(self) -> dict[str, int]:
        return {"sent": self.sent, "delivered": self.delivered, "lost": self.lost,
                "duplicated": self.duplicated, "budget_used": self.budget_used,
                "rejected": self.rejected}


@dataclass
class _LinkState:
    rng: np.random.Generator
    bad: bool = False  # Gilbert-Elliott state
    sequence: int = 0  # messages sent on the link
    latest_arrived: int = 0  # highest sequence number that arrived


# --------------------------------------------------------------------------- the model
class ChannelModel:
    """The team-message network of one match (used by the world server).

    ``ChannelModel(seed, LinkParams(...))`` sets the defaults of every link;
    ``config=ChannelConfig(...)`` brings per-team and per-link overrides (``params``,
    when given too, replaces ``config.defaults``).
    """

    def __init__(self, seed: int, params: LinkParams | None = None,
                 config: ChannelConfig | None = None, teams: Iterable[int] = TEAMS) -> None:
        self.seed = int(seed)
        config = config if config is not None else ChannelConfig()
        if params is not None:
            config = msgspec.structs.replace(config, defaults=params)
        self.config = config
        self.changes: list[tuple[int | None, ChannelChange]] = []  # (sim ms or None, change)
        self.stats: dict[int, TeamStats] = {team: TeamStats() for team in teams}
        self.link_stats: dict[Link, LinkStats] = {}
        self._links: dict[Link, _LinkState] = {}
        self._params: dict[Link, LinkParams] = {}  # cache, cleared on every change
        self._queue: list[tuple] = []
        self._order = itertools.count()

    # ------------------------------------------------------------------ parameters
    def params_for(self, sender: RobotId, receiver: RobotId) -> LinkParams:
        """The parameters a message sent now on this link meets."""
        link = (tuple(sender), tuple(receiver))
        params = self._params.get(link)
        if params is None:
            params = self.config.params_for(link)
            for _at, change in self.changes:
                if change.covers(link):
                    if change.reset:
                        params = self.config.params_for(link)
                    params = change.merged_into(params)
            self._params[link] = params
        return params

    @property
    def params(self) -> LinkParams:
        """The defaults with the live changes to every link applied (teams and links
        may differ: see ``params_for``)."""
        params = self.config.defaults
        for _at, change in self.changes:
            if change.team is None and change.link is None:
                if change.reset:
                    params = self.config.defaults
                params = change.merged_into(params)
        return params

    @params.setter
    def params(self, value: LinkParams) -> None:
        """Compatibility: set every field of every link (a change to all links)."""
        if not isinstance(value, LinkParams):
            raise ChannelConfigError(f"expected LinkParams, got {type(value).__name__}")
        self.apply(ChannelChange(**msgspec.structs.asdict(value)))

    def apply(self, change: ChannelChange, now_ms: int | None = None) -> str:
        """Apply a live change to the messages sent from now on; returns its description."""
        check_change(change)
        self.changes.append((now_ms, change))
        self._params.clear()
        return change.describe()

    # ------------------------------------------------------------------ traffic
    def _link(self, link: Link) -> tuple[_LinkState, LinkStats]:
        state = self._links.get(link)
        if state is None:
            (st, sp), (rt, rp) = link
            seed = self.seed & 0xFFFF_FFFF_FFFF_FFFF
            state = self._links[link] = _LinkState(np.random.default_rng([seed, 0x7EA3, st, sp, rt, rp]))
            self.link_stats[link] = LinkStats()
        return state, self.link_stats[link]

    def _team(self, team: int) -> TeamStats:
        stats = self.stats.get(team)
        if stats is None:
            stats = self.stats[team] = TeamStats()
        return stats

    @staticmethod
    def _delay(params: LinkParams, u: float) -> float:
        jitter = params.jitter_ms
        if jitter == 0:
            return float(params.delay_ms)
        if params.jitter_distribution == "uniform":
            offset = jitter * _SQRT3 * (2.0 * u - 1.0)
        else:
            offset = jitter * _NORMAL.inv_cdf(min(max(u, 1e-12), 1.0 - 1e-12))
        return max(0.0, params.delay_ms + offset)

    def send(self, sender: RobotId, receivers: list[RobotId], sent_ms: int, tick_ms: int,
             payload: bytes) -> None:
        """Hand over one broadcast of ``sender`` at sim time ``sent_ms`` to ``receivers``.

        Receivers are served in sorted order (the draws are per link anyway)."""
        sender = tuple(sender)
        team = self._team(sender[0])
        team.budget_used += 1
        for receiver in sorted(tuple(r) for r in receivers):
            link = (sender, receiver)
            state, stats = self._link(link)
            params = self.params_for(sender, receiver)
            u_step, u_burst, u_loss, u_jitter, u_reorder, u_dup, u_dup_jitter = \
                state.rng.random(_DRAWS).tolist()
            if state.bad:
                state.bad = not u_step < params.burst_p_bg
            else:
                state.bad = u_step < params.burst_p_gb
            state.sequence += 1
            stats.sent += 1
            team.sent += 1
            burst_loss = params.burst_loss_bad if state.bad else params.burst_loss_good
            if params.down or u_burst < burst_loss or u_loss < params.loss:
                stats.lost += 1
                team.lost += 1
                continue
            delay = self._delay(params, u_jitter)
            if u_reorder < params.reorder:
                delay += params.reorder_delay_ms
            self._schedule(link, state.sequence, sent_ms, tick_ms, delay, payload, False)
            stats.in_flight += 1
            if u_dup < params.duplicate:
                self._schedule(link, state.sequence, sent_ms, tick_ms,
                               self._delay(params, u_dup_jitter), payload, True)

    def _schedule(self, link: Link, sequence: int, sent_ms: int, tick_ms: int, delay: float,
                  payload: bytes, duplicate: bool) -> None:
        arrival_ms = sent_ms + max(int(tick_ms), int(round(delay)))
        heapq.heappush(self._queue, (arrival_ms, next(self._order), link, sequence, duplicate,
                                     sent_ms, payload))

    def due(self, now_ms: int) -> dict[RobotId, list]:
        """Every delivery that has arrived by ``now_ms``, per receiver, in arrival order
        (``TeamMessageDelivery``; a duplicate is a second, equal-looking delivery)."""
        from match_runtime.messages import TeamMessageDelivery

        out: dict[RobotId, list] = {}
        while self._queue and self._queue[0][0] <= now_ms:
            arrival_ms, _order, link, sequence, duplicate, sent_ms, payload = heapq.heappop(self._queue)
            (sender, receiver) = link
            state, stats = self._links[link], self.link_stats[link]
            team = self.stats[sender[0]]
            if duplicate:
                stats.duplicated += 1
                team.duplicated += 1
            else:
                stats.delivered += 1
                stats.in_flight -= 1
                team.delivered += 1
            if sequence < state.latest_arrived:
                stats.reordered += 1
            state.latest_arrived = max(state.latest_arrived, sequence)
            stats.add_delay(arrival_ms - sent_ms)
            out.setdefault(receiver, []).append(
                TeamMessageDelivery(sender[0], sender[1], sent_ms, arrival_ms, payload))
        return out

    @property
    def in_flight(self) -> int:
        """Deliveries (copies included) not arrived yet."""
        return len(self._queue)

    # ------------------------------------------------------------------ statistics
    def record_rejected(self, team: int, count: int = 1) -> None:
        """The world refused ``count`` messages claiming to come from ``team`` (security
        check); they never reach the channel and do not use the team's budget here."""
        self._team(team).rejected += count

    def summary(self) -> dict[str, Any]:
        """The summary JSON's ``teamcomm``: per sending team (``"1"``, ``"2"``) its counts
        and ``links`` (``"1.2->1.4"``: counts, delay mean/std, delay histogram)."""
        out: dict[str, Any] = {}
        for team in sorted(self.stats):
            entry: dict[str, Any] = self.stats[team].summary()
            entry["links"] = {link_name(link): stats.summary()
                              for link, stats in sorted(self.link_stats.items()) if link[0][0] == team}
            out[str(team)] = entry
        return out


def match_channel_config(config: Any) -> ChannelConfig:
    """The match's channel: its ``channel`` block, with ``--loss``/``--delay`` on every link."""
    channel = config.channel
    if config.loss or config.delay_ms:
        defaults = msgspec.structs.replace(channel.defaults, loss=config.loss, delay_ms=float(config.delay_ms))
        channel = msgspec.structs.replace(channel, defaults=defaults)
    return channel
