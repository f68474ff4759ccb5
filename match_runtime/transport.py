"""Thin zenoh adapter: session configuration and decoding subscribers.

Default topology: the supervisor (``spl match``) listens on a loopback TCP port in
peer mode; every other process connects to it and the peers find each other by gossip,
so traffic goes peer to peer. ``--router ENDPOINT`` points everything at an existing
zenoh router instead (robots on other machines).
"""

from __future__ import annotations

import json
import logging
import socket
import time
from typing import Any, Callable

import zenoh

from match_runtime.codec import Codec, DecodeError, DropCounter

log = logging.getLogger(__name__)


def free_loopback_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def session_config(connect: str | None = None, listen: str | None = None) -> zenoh.Config:
    """Peer on loopback, multicast scouting off (the sandbox and CI have no multicast)."""
    conf: dict[str, Any] = {
        "mode": "peer",
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": True}},
        "listen": {"endpoints": [listen or "tcp/127.0.0.1:0"]},
    }
    if connect:
        conf["connect"] = {"endpoints": [connect]}
    return zenoh.Config.from_json5(json.dumps(conf))


def open_session(connect: str | None = None, listen: str | None = None) -> zenoh.Session:
    zenoh.try_init_log_from_env()
    return zenoh.open(session_config(connect, listen))


def declare_publisher(session: zenoh.Session, key: str, drop_when_congested: bool = False) -> zenoh.Publisher:
    """Tick traffic must not vanish silently (zenoh's default drops when congested);
    only realtime frames to robots may, as a real network would."""
    control = zenoh.CongestionControl.DROP if drop_when_congested else zenoh.CongestionControl.BLOCK
    return session.declare_publisher(key, congestion_control=control)


def decoding_handler(
    codec: Codec, drops: DropCounter, on_message: Callable[[str, Any], None]
) -> Callable[[zenoh.Sample], None]:
    """A subscriber callback that decodes with ``codec`` and drops what does not decode.

    Exceptions from ``on_message`` are logged, never raised into zenoh's thread.
    """

    def handler(sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        try:
            message = codec.decode(sample.payload.to_bytes())
        except DecodeError as error:
            drops.drop(key, str(error))
            return
        try:
            on_message(key, message)
        except Exception:  # a bad handler must not kill zenoh's callback thread
            log.exception("handler for %s failed", key)

    return handler


QUERY_RETRY_S = 0.1


def query(session: zenoh.Session, key: str, payload: bytes, timeout_s: float = 5.0) -> bytes:
    """One request/reply over a queryable; raises TimeoutError when nobody answers.

    A session that has just opened may not know the queryable yet (declarations arrive by
    gossip): the query then ends at once without a reply, and is sent again.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        started = time.monotonic()
        for reply in session.get(key, payload=payload, timeout=max(deadline - started, 0.01)):
            if reply.ok is not None:
                return reply.ok.payload.to_bytes()
            raise RuntimeError(f"query {key} failed: {reply.err.payload.to_string()}")
        if time.monotonic() - started >= timeout_s / 2 or time.monotonic() + QUERY_RETRY_S > deadline:
            raise TimeoutError(f"no reply from {key} within {timeout_s} s")
        time.sleep(QUERY_RETRY_S)
