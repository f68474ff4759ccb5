"""MCAP match log: every message on every key, stamped with sim time, written as it goes.

Messages are stored as JSON with a JSON schema per channel so Foxglove shows their
fields. Channels whose content depends on the wall clock (progress status) carry the
channel metadata ``clock=wall``; the log digest leaves them out, so two lockstep runs
with one seed have the same digest.
"""

from __future__ import annotations

import hashlib
import struct
from pathlib import Path
from typing import Any, BinaryIO

import msgspec
from mcap.exceptions import McapError
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from match_runtime.keys import ROOT
from match_runtime.messages import schema_json

NS_PER_MS = 1_000_000
WALL_CLOCK = {"clock": "wall"}
SIM_CLOCK = {"clock": "sim"}


class MatchRecorder:
    """Writes one MCAP file; call ``flush`` about once a sim second, ``close`` at the end."""

    def __init__(self, path: str | Path, match_id: str) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._stream: BinaryIO = open(self.path, "wb")
        self._writer = Writer(self._stream, compression=CompressionType.ZSTD, chunk_size=512 * 1024)
        self._writer.start(profile="", library="spl-sim")
        self._writer.add_metadata("match", {"match_id": match_id})
        self._encoder = msgspec.json.Encoder()
        self._schemas: dict[type, int] = {}
        self._channels: dict[str, int] = {}
        self._sequence = 0
        self.closed = False

    def _channel(self, key: str, message_type: type, wall_clock: bool) -> int:
        channel = self._channels.get(key)
        if channel is None:
            schema = self._schemas.get(message_type)
            if schema is None:
                schema = self._writer.register_schema(
                    name=message_type.__name__, encoding="jsonschema", data=schema_json(message_type))
                self._schemas[message_type] = schema
            channel = self._writer.register_channel(
                topic=key, message_encoding="json", schema_id=schema,
                metadata=WALL_CLOCK if wall_clock else SIM_CLOCK)
            self._channels[key] = channel
        return channel

    def record(self, key: str, sim_time_ms: int, message: Any, wall_clock: bool = False) -> None:
        if self.closed:
            return
        channel = self._channel(key, type(message), wall_clock)
        stamp = sim_time_ms * NS_PER_MS
        self._sequence += 1
        self._writer.add_message(channel_id=channel, log_time=stamp, publish_time=stamp,
                                 data=self._encoder.encode(message), sequence=self._sequence)

    def flush(self) -> None:
        if not self.closed:
            self._writer.flush()

    def close(self) -> None:
        if not self.closed:
            self._writer.finish()
            self._stream.close()
            self.closed = True


def relative_topic(topic: str) -> str:
    """``spl/<match>/robot/1/2/answer`` -> ``robot/1/2/answer``."""
    parts = topic.split("/", 2)
    return parts[2] if len(parts) == 3 and parts[0] == ROOT else topic


def iter_records(stream: BinaryIO):
    """(channel, message) of an open MCAP stream in file order; a log cut short by a
    crash (no footer, or cut inside a record) yields what was flushed."""
    channels: dict[int, Channel] = {}
    try:
        for record in StreamReader(stream).records:
            if isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                yield channels[record.channel_id], record
    except (McapError, EOFError, struct.error):
        return


def iter_log(path: str | Path):
    """``iter_records`` of a log file."""
    with open(path, "rb") as stream:
        yield from iter_records(stream)


def log_digest(path: str | Path) -> str:
    """SHA-256 over (topic without match id, sim time, payload) of every sim-clock message.

    Leaves out the wall-clock channels and the file's header and metadata, so it
    compares match content only.
    """
    digest = hashlib.sha256()
    for channel, message in iter_log(path):
        if channel.metadata.get("clock") == "wall":
            continue
        topic = relative_topic(channel.topic).encode()
        digest.update(len(topic).to_bytes(4, "little") + topic)
        digest.update(message.log_time.to_bytes(8, "little"))
        digest.update(len(message.data).to_bytes(4, "little") + message.data)
    return digest.hexdigest()


def read_messages(path: str | Path, topic_suffix: str | None = None) -> list[tuple[str, int, dict]]:
    """(relative topic, sim ms, decoded JSON) of the log's messages, in file order."""
    out = []
    for channel, message in iter_log(path):
        topic = relative_topic(channel.topic)
        if topic_suffix is None or topic.endswith(topic_suffix):
            out.append((topic, message.log_time // NS_PER_MS, msgspec.json.decode(message.data)))
    return out
