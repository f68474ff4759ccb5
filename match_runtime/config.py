"""Match configuration: what ``spl match`` passes to every process it starts.

Loaded strictly: an unknown key or a value of the wrong type is an error that names the
key and the file.
"""

from __future__ import annotations

from pathlib import Path

import msgspec
from msgspec import Struct

from world_sim.channel import ChannelConfig

MOTION_TICK_MS = 10
COGNITION_EVERY_TICKS = 3
MAX_PLAYERS_PER_TEAM = 7


class ConfigError(ValueError):
    pass


class MatchConfig(Struct, forbid_unknown_fields=True, frozen=True):
    match_id: str = "default"
    players: tuple[int, int] = (5, 5)
    duration_s: float = 600.0  # sim seconds
    seed: int = 1
    mode: str = "realtime"  # "lockstep" or "realtime"
    speed: float = 1.0  # realtime pacing factor
    deadline_ms: int = 5000  # lockstep: wall-clock wait for a tick's answers
    startup_timeout_s: float = 120.0  # wall-clock wait for every participant's hello
    loss: float = 0.0  # team-message Bernoulli loss on every link (over channel.defaults)
    delay_ms: int = 0  # team-message delay on every link (over channel.defaults)
    channel: ChannelConfig = ChannelConfig()  # defaults, per-team and per-link overrides
    gc_delay_ms: int = 0  # game-controller packet delay
    team_numbers: tuple[int, int] = (1, 2)  # GameController team numbers
    perception: str = "oracle"  # "oracle" (noisy percepts from the snapshot) or "vision" (rendered images)
    physics: str = "kinematic"  # "kinematic" (rigid bodies moved by the walk plan) or "dynamic" (articulated Nao)
    rules: str = "custom"  # game-controller rule profile: champions_cup, challenge_shield, custom or a path
    gc_udp: bool = False  # GameController3 UDP bridge on loopback (3838 out, 3939 in)
    ready_s: float = 30.0  # Ready before a kick-off (SPL: 45 s; a robot walking back from the
    # far goal after a goal needs about 25 s to reach its own half)
    set_s: float = 2.0
    start_paused: bool = False  # scenario tests step the match themselves
    log_path: str | None = None
    summary_json: str | None = None

    def __post_init__(self) -> None:
        for count in self.players:
            if not 1 <= count <= MAX_PLAYERS_PER_TEAM:
                raise ConfigError(f"players: {count} per team is outside 1..{MAX_PLAYERS_PER_TEAM}")
        if self.mode not in ("lockstep", "realtime"):
            raise ConfigError(f"mode: {self.mode!r} is not lockstep or realtime")
        if not self.speed > 0:
            raise ConfigError(f"speed: {self.speed} must be > 0")
        if not 0.0 <= self.loss <= 1.0:
            raise ConfigError(f"loss: {self.loss} is outside 0..1")
        if self.delay_ms < 0 or self.gc_delay_ms < 0:
            raise ConfigError("delay_ms and gc_delay_ms must be >= 0")
        if self.duration_s <= 0:
            raise ConfigError(f"duration_s: {self.duration_s} must be > 0")
        if self.physics not in ("kinematic", "dynamic"):
            raise ConfigError(f"physics: {self.physics!r} is not kinematic or dynamic")
        if self.perception not in ("oracle", "vision"):
            raise ConfigError(f"perception: {self.perception!r} is not one of oracle, vision")

    @property
    def total_ticks(self) -> int:
        return round(self.duration_s * 1000 / MOTION_TICK_MS)

    def robots(self) -> list[tuple[int, int]]:
        """(team, player) of every robot, team 1 first."""
        return [(team, player) for team, count in ((1, self.players[0]), (2, self.players[1]))
                for player in range(1, count + 1)]


def parse_players(text: str) -> tuple[int, int]:
    """``"5v5"`` -> (5, 5)."""
    try:
        left, right = text.lower().split("v")
        return int(left), int(right)
    except ValueError:
        raise ConfigError(f"--players {text!r}: expected NvM, e.g. 5v5") from None


def parse_teams(text: str) -> tuple[int, int]:
    """``"5,12"`` -> (5, 12): GameController team numbers, 1..255 and different."""
    try:
        first, second = (int(part) for part in text.split(","))
    except ValueError:
        raise ConfigError(f"--teams {text!r}: expected two team numbers A,B, e.g. 5,12") from None
    if not (1 <= first <= 255 and 1 <= second <= 255) or first == second:
        raise ConfigError(f"--teams {text!r}: team numbers must be 1..255 and different")
    return first, second


def save_config(config: MatchConfig, path: Path) -> None:
    path.write_bytes(msgspec.json.encode(config))


def load_config(path: Path) -> MatchConfig:
    try:
        return msgspec.json.decode(path.read_bytes(), type=MatchConfig)
    except msgspec.ValidationError as error:
        raise ConfigError(f"{path}: {error}") from None
    except msgspec.DecodeError as error:
        raise ConfigError(f"{path}: not valid JSON: {error}") from None
    except OSError as error:
        raise ConfigError(f"{path}: {error.strerror}") from None
