"""The zenoh key space of a match: every key the product uses is built here.

Every key starts with ``spl/<match_id>/`` so that parallel matches on one zenoh
network never see each other's traffic. docs/architecture.md lists the same table.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

ROOT = "spl"
MATCH_ID_PATTERN = re.compile(r"^[A-Za-z0-9_-]{1,64}$")


def check_match_id(match_id: str) -> str:
    """Reject ids that would break key expressions (``/``, ``*``, ``$``, ``#``)."""
    if not MATCH_ID_PATTERN.match(match_id):
        raise ValueError(f"match id {match_id!r} must match {MATCH_ID_PATTERN.pattern}")
    return match_id


@dataclass(frozen=True)
class KeySpace:
    """Keys of one match. Robots are addressed by team number 1/2 and player 1..7."""

    match_id: str

    def __post_init__(self) -> None:
        check_match_id(self.match_id)

    @property
    def prefix(self) -> str:
        return f"{ROOT}/{self.match_id}"

    # world -> participants
    def robot_sensors(self, team: int, player: int) -> str:
        return f"{self.prefix}/robot/{team}/{player}/sensors"

    @property
    def gc_input(self) -> str:
        return f"{self.prefix}/gc/input"

    @property
    def ground_truth(self) -> str:
        return f"{self.prefix}/world/ground_truth"

    @property
    def match_status(self) -> str:
        return f"{self.prefix}/world/status"

    @property
    def teamcomm_stats(self) -> str:
        return f"{self.prefix}/world/teamcomm_stats"

    def team_messages(self, team: int) -> str:
        """Direct team channel outside simulation (teamcomm.DirectZenohChannel)."""
        return f"{self.prefix}/team/{team}/messages"

    @property
    def world_control(self) -> str:
        """Queryable: teleport, place ball, pause, resume, step, channel settings."""
        return f"{self.prefix}/world/control"

    # participants -> world
    def robot_answer(self, team: int, player: int) -> str:
        return f"{self.prefix}/robot/{team}/{player}/answer"

    def robot_hello(self, team: int, player: int) -> str:
        return f"{self.prefix}/robot/{team}/{player}/hello"

    def robot_timings(self, team: int, player: int) -> str:
        """Log channel (wall clock): the module timings a robot's answer carries once per
        sim second, recorded by the world apart from the answer."""
        return f"{self.prefix}/robot/{team}/{player}/timings"

    @property
    def robot_answer_any(self) -> str:
        return f"{self.prefix}/robot/*/*/answer"

    @property
    def robot_hello_any(self) -> str:
        return f"{self.prefix}/robot/*/*/hello"

    @property
    def gc_answer(self) -> str:
        return f"{self.prefix}/gc/answer"

    @property
    def gc_hello(self) -> str:
        return f"{self.prefix}/gc/hello"

    @property
    def gc_control(self) -> str:
        """Queryable of the game controller: manual state changes (set-up, tests)."""
        return f"{self.prefix}/gc/control"

    @property
    def everything(self) -> str:
        return f"{self.prefix}/**"

    def relative(self, key: str) -> str:
        """Key without ``spl/<match_id>/``: what logs and digests compare across matches."""
        head = self.prefix + "/"
        return key[len(head):] if key.startswith(head) else key


ROBOT_KEY = re.compile(r"^robot/(\d+)/(\d+)/(\w+)$")


def parse_robot_key(relative_key: str) -> tuple[int, int, str] | None:
    """``robot/1/3/answer`` -> (1, 3, "answer"); anything else -> None."""
    match = ROBOT_KEY.match(relative_key)
    if match is None:
        return None
    return int(match.group(1)), int(match.group(2)), match.group(3)
