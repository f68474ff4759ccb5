"""The one serializer for internal messages: a 2-byte header then msgpack.

Header byte 0 names the schema, byte 1 its version. A payload whose header, version
or body does not match is a ``DecodeError``; transports catch it, drop the payload and
count it (see ``DropCounter``) so a bad packet never reaches a cycle.
"""

from __future__ import annotations

import logging
import threading
from typing import Any, Generic, TypeVar

import msgspec

from match_runtime import messages as m

T = TypeVar("T")
log = logging.getLogger(__name__)


class DecodeError(ValueError):
    """A payload that is not a valid message of the expected schema and version."""


class Codec(Generic[T]):
    def __init__(self, schema_id: int, version: int, message_type: Any, name: str) -> None:
        self.schema_id = schema_id
        self.version = version
        self.message_type = message_type
        self.name = name
        self._header = bytes((schema_id, version))
        self._encoder = msgspec.msgpack.Encoder()
        self._decoder = msgspec.msgpack.Decoder(message_type)

    def encode(self, message: T) -> bytes:
        return self._header + self._encoder.encode(message)

    def decode(self, payload: bytes) -> T:
        if len(payload) < 2:
            raise DecodeError(f"{self.name}: payload of {len(payload)} bytes has no header")
        if payload[0] != self.schema_id:
            raise DecodeError(f"{self.name}: schema id {payload[0]} != {self.schema_id}")
        if payload[1] != self.version:
            raise DecodeError(f"{self.name}: version {payload[1]} != {self.version}")
        try:
            return self._decoder.decode(payload[2:])
        except (msgspec.DecodeError, msgspec.ValidationError, ValueError, TypeError) as error:
            raise DecodeError(f"{self.name}: {error}") from None


HELLO = Codec(1, 1, m.Hello, "Hello")
SENSOR_FRAME = Codec(2, 1, m.SensorFrame, "SensorFrame")
ROBOT_ANSWER = Codec(3, 1, m.RobotAnswer, "RobotAnswer")
GC_INPUT = Codec(4, 2, m.GcInput, "GcInput")
GC_ANSWER = Codec(5, 2, m.GcAnswer, "GcAnswer")
GROUND_TRUTH = Codec(6, 1, m.GroundTruth, "GroundTruth")
MATCH_STATUS = Codec(7, 1, m.MatchStatus, "MatchStatus")
CONTROL_REQUEST = Codec(8, 3, m.ControlRequest, "ControlRequest")
CONTROL_REPLY = Codec(9, 1, m.ControlReply, "ControlReply")
WORLD_STATE = Codec(10, 1, m.WorldState, "WorldState")
TEAMCOMM_STATS = Codec(11, 1, m.TeamcommStats, "TeamcommStats")

ALL_CODECS = (
    HELLO, SENSOR_FRAME, ROBOT_ANSWER, GC_INPUT, GC_ANSWER, GROUND_TRUTH, MATCH_STATUS,
    CONTROL_REQUEST, CONTROL_REPLY, WORLD_STATE, TEAMCOMM_STATS,
)


class DropCounter:
    """Counts dropped payloads per key and logs the first drop of each key once."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._counts: dict[str, int] = {}

    def drop(self, key: str, reason: str) -> None:
        with self._lock:
            first = key not in self._counts
            self._counts[key] = self._counts.get(key, 0) + 1
        if first:
            log.warning("dropping malformed message on %s: %s (further drops on this key are counted, not logged)", key, reason)

    def counts(self) -> dict[str, int]:
        with self._lock:
            return dict(self._counts)

    def total(self) -> int:
        with self._lock:
            return sum(self._counts.values())
