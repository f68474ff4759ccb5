"""Key-space security of a match: who may publish what, enforced by zenoh and checked again by the world.

Mechanism (the default of ``spl match``; ``--insecure`` turns it off):

* The supervisor creates one credential per process of the match (``supervisor``,
  ``world``, ``gc``, ``robot-<team>-<player>``, ``control`` for views, dashboards and
  ``spl inject``), random passwords, written with mode 0600 into ``<run dir>/security/``
  (mode 0700) next to the user/password dictionary and the hub's zenoh config.
* The world hosts the match's zenoh hub: its session is a zenoh **router** that admits
  only sessions authenticating with a user and password of the dictionary
  (``transport.auth.usrpwd``) and applies ``access_control`` with
  ``default_permission: deny`` to what each authenticated user sends (ingress): a robot
  may put only ``robot/<its team>/<its player>/answer|hello`` (and its team's direct
  channel ``team/<its team>/messages``) and subscribe only to its own sensors and the
  match status; the game controller may put only ``gc/answer|hello``; only the world (the
  router's own session) puts ``robot/*/*/sensors``, ``gc/input`` and ``world/**``;
  ``control`` may subscribe to everything and query ``world/control``/``gc/control``; the
  supervisor may do anything inside the match. Every other process is a zenoh **client**
  of the world, so every message passes the checks, and the world talks to each robot
  directly: no extra hop per tick (in a peer mesh peers talk directly to each other and
  every peer would need every password; a separate router process costs a hop).
* The world checks again what reaches it (sender identity in the message against the
  key it came on), counts and logs refusals (``security.rejected`` in the summary).

Zenoh drops denied messages silently; the world's zenoh log goes through the supervisor
(into ``world.log``), which counts denied messages (``acl_denied``) and refused sessions
(``auth_failed``) and logs them. Zenoh names the sender and key of a denial only at trace
level, which also logs every allowed message; ``SPL_HUB_RUST_LOG`` overrides the hub's
log filter for a forensic run (e.g. ``zenoh::net::routing::interceptor=trace``).
"""

from __future__ import annotations

import json
import logging
import os
import re
import secrets
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterable

from match_runtime.config import ConfigError
from match_runtime.keys import KeySpace

log = logging.getLogger(__name__)

ROLES = ("supervisor", "world", "gc", "robot", "control")
CREDENTIALS_ENV = "SPL_CREDENTIALS"  # fallback for open_session when no credentials are passed
HUB_LOG_ENV = "SPL_HUB_RUST_LOG"
# "Msg intercepted!" is zenoh's one line per message its access control drops (target
# zenoh::net::routing::interceptor); the access_control target itself logs every check,
# allowed ones included, so it stays off. Refused authentications are debug lines of accept.
HUB_LOG_FILTER = ("warn,zenoh::net::routing::interceptor=trace,"
                  "zenoh::net::routing::interceptor::access_control=off,"
                  "zenoh_transport::unicast::establishment::accept=debug")
CONNECT_TIMEOUT_MS = 60_000  # a client waits this long for the hub (the world starts in parallel)

_ALL_MESSAGES = ["put", "delete", "declare_subscriber", "query", "declare_queryable", "reply"]
_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_DENIED = "Msg intercepted!"
_AUTH_FAILED = re.compile(r"UsrPwd extension - (.*?)(?: at /|$)")
_ACCEPTED = re.compile(r"New transport link accepted from (\w+)")


class CredentialsError(ConfigError):
    """A credentials file that cannot be used (``spl``: a configuration error, exit 2)."""


@dataclass(frozen=True)
class Credentials:
    """One process's zenoh identity in one match."""

    match_id: str
    user: str
    password: str
    role: str
    team: int = 0
    player: int = 0
    endpoint: str | None = None  # the hub, so that ``--connect`` can be left out
    hub_config: str | None = None  # world only: the zenoh router config it serves the match with

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=2) + "\n"


def robot_user(team: int, player: int) -> str:
    return f"robot-{team}-{player}"


def _write_private(path: Path, text: str) -> None:
    """Create or replace ``path`` with mode 0600 (never readable by others, not even briefly)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    try:
        os.fchmod(fd, 0o600)
        os.write(fd, text.encode())
    finally:
        os.close(fd)


def load_credentials(path: str | Path) -> Credentials:
    """Read a credentials file; refuses one that others may read (like ssh does with keys)."""
    path = Path(path)
    try:
        mode = path.stat().st_mode
        data = json.loads(path.read_text())
        credentials = Credentials(**data)
    except (OSError, ValueError, TypeError) as error:
        raise CredentialsError(f"cannot read credentials {path}: {error}") from None
    if mode & 0o077:
        raise CredentialsError(f"credentials {path} are accessible by others (mode {mode & 0o777:o}); chmod 600 it")
    if credentials.role not in ROLES:
        raise CredentialsError(f"credentials {path}: unknown role {credentials.role!r}")
    return credentials


@dataclass
class MatchCredentials:
    """Every credential of one match, and where they are on disk."""

    match_id: str
    folder: Path
    endpoint: str
    by_user: dict[str, Credentials] = field(default_factory=dict)

    def path(self, user: str) -> Path:
        return self.folder / f"{user}.json"

    @property
    def dictionary_file(self) -> Path:
        return self.folder / "dictionary.txt"

    @property
    def hub_config_file(self) -> Path:
        return self.folder / "hub.json"

    def robot_path(self, team: int, player: int) -> Path:
        return self.path(robot_user(team, player))

    def __getitem__(self, user: str) -> Credentials:
        return self.by_user[user]


def generate_credentials(match_id: str, robots: Iterable[tuple[int, int]], folder: Path,
                         endpoint: str) -> MatchCredentials:
    """New random credentials for every process of a match, written into ``folder`` (0700)."""
    folder.mkdir(parents=True, exist_ok=True)
    os.chmod(folder, 0o700)
    result = MatchCredentials(match_id, folder, endpoint)
    identities = [("supervisor", "supervisor", 0, 0), ("world", "world", 0, 0), ("gc", "gc", 0, 0),
                  ("control", "control", 0, 0)]
    identities += [(robot_user(team, player), "robot", team, player) for team, player in robots]
    for user, role, team, player in identities:
        hub = str(result.hub_config_file) if role == "world" else None
        credentials = Credentials(match_id, user, secrets.token_hex(24), role, team, player, endpoint, hub)
        result.by_user[user] = credentials
        _write_private(result.path(user), credentials.to_json())
    _write_private(result.dictionary_file,
                   "".join(f"{c.user}:{c.password}\n" for c in result.by_user.values()))
    return result


# ---------------------------------------------------------------------- zenoh configuration
def client_config(credentials: Credentials, connect: str) -> dict[str, Any]:
    """A zenoh client of the hub that authenticates as ``credentials``; opening waits (and
    retries) until the hub listens, so every process of a match can start at once."""
    return {
        "mode": "client",
        "connect": {"endpoints": [connect], "timeout_ms": CONNECT_TIMEOUT_MS,
                    "retry": {"period_init_ms": 50, "period_max_ms": 500, "period_increase_factor": 1.5}},
        "scouting": {"multicast": {"enabled": False}},
        "transport": {"auth": {"usrpwd": {"user": credentials.user, "password": credentials.password}}},
    }


def access_control(keys: KeySpace, robots: Iterable[tuple[int, int]]) -> dict[str, Any]:
    """The hub's ACL: deny by default, allow each user what its role sends (ingress).

    Rules use exact keys where they can (cheapest to match); a wildcard key expression in
    a message is not covered by an allow rule that it is larger than, so a robot putting
    on ``robot/*/*/answer`` or subscribing to ``**`` is denied too.
    """
    p = keys.prefix
    robots = sorted(robots)
    rules: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []

    def allow(rule_id: str, messages: list[str], key_exprs: list[str], flows: tuple[str, ...] = ("ingress",)) -> str:
        rules.append({"id": rule_id, "permission": "allow", "flows": list(flows), "messages": messages,
                      "key_exprs": key_exprs})
        return rule_id

    # what the hub forwards to anyone authenticated was already checked when it came in
    egress = allow("egress", _ALL_MESSAGES, [f"{p}/**"], flows=("egress",))
    grants: dict[str, list[str]] = {
        "supervisor": [allow("supervisor", _ALL_MESSAGES, [f"{p}/**"])],
        "world": [
            allow("world-put", ["put"], [keys.robot_sensors(t, n) for t, n in robots]
                  + [keys.gc_input, f"{p}/world/**"]),
            allow("world-subscribe", ["declare_subscriber"], [f"{p}/**"]),
            allow("world-control", ["declare_queryable", "reply"], [keys.world_control]),
        ],
        "gc": [
            allow("gc-put", ["put"], [keys.gc_answer, keys.gc_hello]),
            allow("gc-subscribe", ["declare_subscriber"], [keys.gc_input, keys.match_status]),
            allow("gc-control", ["declare_queryable", "reply"], [keys.gc_control]),
        ],
        "control": [
            allow("control-subscribe", ["declare_subscriber"], [f"{p}/**"]),
            allow("control-query", ["query"], [keys.world_control, keys.gc_control]),
        ],
    }
    for team, player in robots:
        user = robot_user(team, player)
        grants[user] = [
            allow(f"{user}-put", ["put"], [keys.robot_answer(team, player), keys.robot_hello(team, player),
                                           keys.team_messages(team)]),
            allow(f"{user}-subscribe", ["declare_subscriber"],
                  [keys.robot_sensors(team, player), keys.match_status, keys.team_messages(team)]),
        ]
    subjects = [{"id": user, "usernames": [user]} for user in grants]
    for user, rule_ids in grants.items():
        policies.append({"id": user, "subjects": [user], "rules": rule_ids + [egress]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def hub_config(listen: str, credentials: MatchCredentials, acl: dict[str, Any]) -> dict[str, Any]:
    """The hub: a zenoh router on ``listen`` that admits only the match's users."""
    return {
        "mode": "router",
        "listen": {"endpoints": [listen]},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "transport": {"auth": {"usrpwd": {"dictionary_file": str(credentials.dictionary_file)}}},
        "access_control": acl,
    }


def write_hub_config(credentials: MatchCredentials, keys: KeySpace, robots: Iterable[tuple[int, int]]) -> Path:
    config = hub_config(credentials.endpoint, credentials, access_control(keys, robots))
    _write_private(credentials.hub_config_file, json.dumps(config, indent=2) + "\n")
    return credentials.hub_config_file


def hub_session_config(credentials: Credentials, listen: str | None = None,
                       connect: str | None = None) -> dict[str, Any]:
    """The world's session: the match's hub (``listen`` overrides the config's endpoint)."""
    if not credentials.hub_config:
        raise CredentialsError(f"credentials of {credentials.user} name no hub config")
    try:
        config = json.loads(Path(credentials.hub_config).read_text())
    except (OSError, ValueError) as error:
        raise CredentialsError(f"cannot read the hub config {credentials.hub_config}: {error}") from None
    if listen:
        config["listen"] = {"endpoints": [listen]}
    if connect and connect not in config["listen"]["endpoints"]:
        config["connect"] = {"endpoints": [connect]}
    return config


# ---------------------------------------------------------------------- the hub's log
@dataclass
class HubCounts:
    acl_denied: int = 0  # messages the hub's access control dropped
    auth_failed: int = 0  # sessions refused: no, unknown or wrong credentials
    sessions: int = 0  # sessions admitted
    auth_failures: dict[str, int] = field(default_factory=dict)  # by zenoh's reason

    def summary(self) -> dict[str, Any]:
        return {"acl_denied": self.acl_denied, "auth_failed": self.auth_failed, "sessions": self.sessions,
                "auth_failures": dict(sorted(self.auth_failures.items()))}


def hub_log_env() -> dict[str, str]:
    """Environment of the hub's process: zenoh logs exactly what the monitor counts."""
    return {"RUST_LOG": os.environ.get(HUB_LOG_ENV, HUB_LOG_FILTER), "NO_COLOR": "1"}


class HubLogMonitor:
    """Reads the output of the process hosting the hub (the world): writes every line to
    ``log_path`` and counts denials and refused sessions, logging them (the first of a
    kind at once, then at most one line per second)."""

    def __init__(self, log_path: Path) -> None:
        self.log_path = log_path
        self.counts = HubCounts()
        self._lock = threading.Lock()
        self._last_report = 0.0
        self._reported = HubCounts()
        self._reader: threading.Thread | None = None

    def attach(self, stream) -> None:
        self._reader = threading.Thread(target=self._read, args=(stream,), name="hub-log", daemon=True)
        self._reader.start()

    def _read(self, stream) -> None:
        with open(self.log_path, "ab", buffering=0) as out:
            for raw in stream:
                out.write(raw)
                self.note(_ANSI.sub("", raw.decode(errors="replace")))
        stream.close()

    def note(self, line: str) -> None:
        """Count one line of the hub's log."""
        with self._lock:
            if _DENIED in line:
                self.counts.acl_denied += 1
            elif (found := _AUTH_FAILED.search(line)) is not None:
                reason = found.group(1).strip().rstrip(".")
                self.counts.auth_failed += 1
                self.counts.auth_failures[reason] = self.counts.auth_failures.get(reason, 0) + 1
            elif _ACCEPTED.search(line) is not None:
                self.counts.sessions += 1
                return
            else:
                return
            self._report()

    def _report(self, final: bool = False) -> None:
        now = time.monotonic()
        new_denied = self.counts.acl_denied - self._reported.acl_denied
        new_auth = self.counts.auth_failed - self._reported.auth_failed
        if not (new_denied or new_auth):
            return
        first = (self._reported.acl_denied == 0 and new_denied) or (self._reported.auth_failed == 0 and new_auth)
        if not (final or first or now - self._last_report >= 1.0):
            return
        log.warning("key-space security: the hub denied %d message(s) and refused %d session(s) so far "
                    "(+%d, +%d); see %s", self.counts.acl_denied, self.counts.auth_failed, new_denied, new_auth,
                    self.log_path)
        self._last_report = now
        self._reported = HubCounts(self.counts.acl_denied, self.counts.auth_failed)

    def join(self, timeout_s: float = 2.0) -> None:
        if self._reader is not None:
            self._reader.join(timeout_s)

    def summary(self) -> dict[str, Any]:
        with self._lock:
            self._report(final=True)
            return self.counts.summary()
