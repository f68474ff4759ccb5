"""The simulated wireless network between robots: loss and delay in sim time, seeded.

A message handed over at sim time t reaches each receiver at t + delay unless it is
lost; delivery happens inside the first receiver tick at or after the arrival time,
never in the sender's own tick.
"""

from __future__ import annotations

import heapq
import itertools
from dataclasses import dataclass, field

import numpy as np

from match_runtime.messages import TeamMessageDelivery

RobotId = tuple[int, int]


@dataclass(frozen=True)
class LinkParams:
    loss: float = 0.0  # Bernoulli loss probability per message and receiver
    delay_ms: int = 0


@dataclass
class LinkStats:
    sent: int = 0
    delivered: int = 0
    lost: int = 0


@dataclass
class ChannelModel:
    seed: int
    params: LinkParams = LinkParams()
    _rng: np.random.Generator = field(init=False)
    _queue: list = field(init=False, default_factory=list)
    _order: itertools.count = field(init=False, default_factory=itertools.count)
    stats: dict[int, LinkStats] = field(init=False, default_factory=dict)  # per sending team

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng([self.seed, 0x7EA3])

    def send(self, sender: RobotId, receivers: list[RobotId], sent_ms: int, tick_ms: int,
             payload: bytes) -> None:
        """Queue a broadcast; receivers in a fixed order keep the random draws reproducible."""
        team_stats = self.stats.setdefault(sender[0], LinkStats())
        team_stats.sent += 1
        for receiver in sorted(receivers):
            if self._rng.random() < self.params.loss:
                team_stats.lost += 1
                continue
            arrival_ms = max(sent_ms + self.params.delay_ms, sent_ms + tick_ms)
            delivery = TeamMessageDelivery(sender[0], sender[1], sent_ms, arrival_ms, payload)
            heapq.heappush(self._queue, (arrival_ms, next(self._order), receiver, delivery))

    def due(self, now_ms: int) -> dict[RobotId, list[TeamMessageDelivery]]:
        """Every delivery that has arrived by ``now_ms``, per receiver, in arrival order."""
        out: dict[RobotId, list[TeamMessageDelivery]] = {}
        while self._queue and self._queue[0][0] <= now_ms:
            _arrival, _order, receiver, delivery = heapq.heappop(self._queue)
            out.setdefault(receiver, []).append(delivery)
            self.stats[delivery.sender_team].delivered += 1
        return out
