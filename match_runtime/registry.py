"""Running matches on this machine, so ``spl inject`` can find one by its match id.

``spl match`` writes ``<runtime dir>/spl-sim/matches/<match id>.json`` with its zenoh
endpoint, pid and (secured match) the path of its ``control`` credentials while it runs; entries of processes that are gone are ignored.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path


def registry_dir() -> Path:
    base = os.environ.get("XDG_RUNTIME_DIR") or tempfile.gettempdir()
    return Path(base) / f"spl-sim-{os.getuid()}" / "matches"


@dataclass(frozen=True)
class RunningMatch:
    match_id: str
    endpoint: str
    pid: int
    credentials: str | None = None  # file of the match's control credentials (spl inject)


def register(match: RunningMatch) -> Path:
    folder = registry_dir()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{match.match_id}.json"
    path.write_text(json.dumps({"match_id": match.match_id, "endpoint": match.endpoint, "pid": match.pid,
                                "credentials": match.credentials}))
    return path


def unregister(match_id: str) -> None:
    (registry_dir() / f"{match_id}.json").unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def running_matches() -> list[RunningMatch]:
    found = []
    for path in sorted(registry_dir().glob("*.json")):
        try:
            entry = RunningMatch(**json.loads(path.read_text()))
        except (OSError, ValueError, TypeError):
            continue
        if _alive(entry.pid):
            found.append(entry)
    return found


def find_match(match_id: str | None) -> RunningMatch:
    """The match with this id, or the only running one; a clear error otherwise."""
    matches = running_matches()
    if match_id is not None:
        for match in matches:
            if match.match_id == match_id:
                return match
        raise LookupError(f"no running match {match_id!r} (running: {[m.match_id for m in matches] or 'none'})")
    if len(matches) != 1:
        raise LookupError(f"{len(matches)} matches are running ({[m.match_id for m in matches]}); name one with --match")
    return matches[0]
