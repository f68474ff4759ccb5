"""Thin zenoh adapter: session configuration and decoding subscribers.

Default topology: the supervisor (``spl match``) listens on a loopback TCP port in
peer mode; every other process connects to it and the peers find each other by gossip,
so traffic goes peer to peer. ``--router ENDPOINT`` points everything at an existing
zenoh router instead (robots on other machines).

With credentials (``match_runtime/security.py``, the default of ``spl match``) the world's
session is the match's hub, a zenoh router that authenticates every session and applies
the match's access control, and every other process is a zenoh client of it.
"""

from __future__ import annotations

import json
import logging
import os
import socket
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

import zenoh

from match_runtime.codec import Codec, DecodeError, DropCounter

if TYPE_CHECKING:
    from match_runtime.security import Credentials

log = logging.getLogger(__name__)
CREDENTIALS_ENV = "SPL_CREDENTIALS"  # the same as security.CREDENTIALS_ENV


def free_loopback_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def session_config(connect: str | None = None, listen: str | None = None,
                   credentials: Credentials | str | Path | None = None) -> zenoh.Config:
    """Peer on loopback, multicast scouting off (the sandbox and CI have no multicast).

    With ``credentials`` (a ``security.Credentials`` or the path of its file): a client of
    the hub at ``connect`` (default: the endpoint in the credentials) that authenticates
    with them; a client does not listen, so ``listen`` must be None. The world's
    credentials name the hub's config instead: its session is the hub (a router).
    """
    if credentials is not None:
        from match_runtime.security import client_config, hub_session_config, load_credentials

        if isinstance(credentials, (str, Path)):
            credentials = load_credentials(credentials)
        if credentials.hub_config:  # the world: it hosts the match's hub
            return zenoh.Config.from_json5(json.dumps(hub_session_config(credentials, listen, connect)))
        if listen:
            raise ValueError("a process with credentials is a client of the hub and does not listen")
        endpoint = connect or credentials.endpoint
        if not endpoint:
            raise ValueError(f"no endpoint to connect to for {credentials.user}")
        return zenoh.Config.from_json5(json.dumps(client_config(credentials, endpoint)))
    conf: dict[str, Any] = {
        "mode": "peer",
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": True}},
        "listen": {"endpoints": [listen or "tcp/127.0.0.1:0"]},
    }
    if connect:
        conf["connect"] = {"endpoints": [connect]}
    return zenoh.Config.from_json5(json.dumps(conf))


def open_session(connect: str | None = None, listen: str | None = None,
                 credentials: Credentials | str | Path | None = None) -> zenoh.Session:
    """``credentials`` default to the file named by ``$SPL_CREDENTIALS``, if set."""
    zenoh.try_init_log_from_env()
    if credentials is None and not listen and os.environ.get(CREDENTIALS_ENV):
        credentials = os.environ[CREDENTIALS_ENV]
    return zenoh.open(session_config(connect, listen, credentials))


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
