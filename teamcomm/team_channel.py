"""TeamChannel: how a robot sends and receives team messages, whatever carries them.

``send(payload)`` hands over one team message (at most 128 bytes, the bytes of
``teamcomm.team_message.encode``); ``receive()`` returns what arrived since the last call
as ``Received(arrival_ms, sender, payload)`` tuples, in arrival order, where ``sender`` is
``(team, player)`` with the team as in the key space (1 or 2) and ``arrival_ms`` is the
receiver's time: sim time in simulation, the robot's own clock outside it.

Two implementations:

* ``WorldRelayChannel`` (simulation): the world is the network. It is a thin buffer the
  robot process feeds every tick: ``feed(frame.team_messages)`` with the deliveries of the
  SensorFrame, and ``take_outgoing()`` gives the message to put into this tick's
  ``RobotAnswer.team_message`` (an answer carries one: if ``send`` is called twice in a
  tick, the newer message replaces the older, counted in ``replaced``).
* ``DirectZenohChannel`` (outside simulation): publishes and subscribes on the team's
  key ``spl/<match>/team/<team>/messages`` directly; the sender's player number rides in
  the sample's attachment (2 bytes: team, player). Arrival is stamped with the robot's
  own clock. Payloads that are empty, oversize, from another team or with a malformed
  attachment are dropped and counted (``dropped``), never raised.

Neither decodes the payload: that is the TeammateDataProvider's job (strict decoder).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from typing import Callable, Iterable, NamedTuple, Protocol, runtime_checkable

from match_runtime.keys import KeySpace
from teamcomm.team_message import MAX_MESSAGE_BYTES, TeamMessageError

RobotId = tuple[int, int]
ATTACHMENT_BYTES = 2  # team, player
DEFAULT_MAX_PENDING = 256  # received messages kept until receive(); older ones are dropped


class Received(NamedTuple):
    arrival_ms: int
    sender: RobotId  # (team, player)
    payload: bytes


@runtime_checkable
class TeamChannel(Protocol):
    def send(self, payload: bytes) -> None:
        """Hand over one team message; raises TeamMessageError for non-bytes or > 128 bytes."""

    def receive(self) -> list[Received]:
        """Everything that arrived since the last call, oldest first."""


def team_messages_key(match_id: str, team: int) -> str:
    """``spl/<match>/team/<team>/messages`` (the direct channel's key)."""
    return KeySpace(match_id).team_messages(int(team))


def _checked(payload: object) -> bytes:
    if not isinstance(payload, (bytes, bytearray, memoryview)):
        raise TeamMessageError(f"team message payload: expected bytes, got {type(payload).__name__}")
    raw = bytes(payload)
    if not raw or len(raw) > MAX_MESSAGE_BYTES:
        raise TeamMessageError(f"team message payload: {len(raw)} bytes, 1..{MAX_MESSAGE_BYTES} allowed")
    return raw


class WorldRelayChannel:
    """Simulation: outgoing messages go into the robot's answer, incoming ones come inside
    ``SensorFrame.team_messages`` (``TeamMessageDelivery``), arrival = sim time."""

    def __init__(self, team: int, player: int) -> None:
        self.robot: RobotId = (team, player)
        self._outgoing: bytes | None = None
        self._incoming: list[Received] = []
        self.sent = 0  # messages taken into answers
        self.replaced = 0  # messages overwritten by a newer one within one tick
        self.dropped = 0  # deliveries that cannot be a team message (never from the world)

    # robot side
    def send(self, payload: bytes) -> None:
        raw = _checked(payload)
        if self._outgoing is not None:
            self.replaced += 1
        self._outgoing = raw

    def receive(self) -> list[Received]:
        out, self._incoming = self._incoming, []
        return out

    # process side, once per tick
    def feed(self, deliveries: Iterable) -> None:
        """The ``team_messages`` of a SensorFrame (objects with sender_team, sender_player,
        arrival_ms and payload)."""
        for delivery in deliveries:
            sender = (delivery.sender_team, delivery.sender_player)
            payload = delivery.payload
            if sender == self.robot:
                continue  # the world never relays a message to its sender
            if not isinstance(payload, bytes) or not payload or len(payload) > MAX_MESSAGE_BYTES:
                self.dropped += 1
                continue
            self._incoming.append(Received(delivery.arrival_ms, sender, payload))

    def take_outgoing(self) -> bytes | None:
        """The message for this tick's ``RobotAnswer.team_message`` (None: nothing to say)."""
        out, self._outgoing = self._outgoing, None
        if out is not None:
            self.sent += 1
        return out


def monotonic_ms() -> int:
    return time.monotonic_ns() // 1_000_000


class DirectZenohChannel:
    """Outside simulation: the team's zenoh key, no world in between.

    ``session`` is an open ``zenoh.Session``; ``clock_ms`` the robot's own clock (default
    ``time.monotonic``), used to stamp arrivals. Close it (or use ``with``) to undeclare.
    """

    def __init__(self, session, match_id: str, team: int, player: int,
                 clock_ms: Callable[[], int] = monotonic_ms,
                 max_pending: int = DEFAULT_MAX_PENDING) -> None:
        if not (1 <= team <= 255 and 1 <= player <= 255):
            raise ValueError(f"robot {team}.{player}: team and player must be 1..255")
        self.robot: RobotId = (team, player)
        self.key = team_messages_key(match_id, team)
        self.clock_ms = clock_ms
        self._attachment = bytes((team, player))
        self._lock = threading.Lock()
        self._incoming: deque[Received] = deque()
        self._max_pending = max_pending
        self.sent = 0
        self.dropped = 0  # empty, oversize, malformed attachment, another team
        self.overflowed = 0  # received but pushed out before receive() was called
        self._publisher = session.declare_publisher(self.key)
        self._subscriber = session.declare_subscriber(self.key, self._on_sample)

    def send(self, payload: bytes) -> None:
        raw = _checked(payload)
        self._publisher.put(raw, attachment=self._attachment)
        self.sent += 1

    def receive(self) -> list[Received]:
        with self._lock:
            out = list(self._incoming)
            self._incoming.clear()
        return out

    def _on_sample(self, sample) -> None:
        """zenoh's callback thread: never raises."""
        try:
            attachment = sample.attachment.to_bytes() if sample.attachment is not None else b""
            payload = sample.payload.to_bytes()
        except Exception:
            attachment, payload = b"", b""
        arrival = self.clock_ms()
        with self._lock:
            if len(attachment) != ATTACHMENT_BYTES or attachment[0] != self.robot[0] or attachment[1] == 0:
                self.dropped += 1
                return
            sender = (attachment[0], attachment[1])
            if sender == self.robot:
                return  # our own message, delivered back by the local session
            if not payload or len(payload) > MAX_MESSAGE_BYTES:
                self.dropped += 1
                return
            if len(self._incoming) >= self._max_pending:
                self._incoming.popleft()
                self.overflowed += 1
            self._incoming.append(Received(arrival, sender, payload))

    def close(self) -> None:
        for entity in (self._subscriber, self._publisher):
            try:
                entity.undeclare()
            except Exception:  # already closed with the session
                pass

    def __enter__(self) -> "DirectZenohChannel":
        return self

    def __exit__(self, *_exc) -> None:
        self.close()
