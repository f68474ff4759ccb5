"""Rule profiles: the parameters of a competition, loaded strictly from JSON files.

A profile is ``game_controller/profiles/<name>.json`` (``champions_cup``, ``challenge_shield``,
``custom``) or any file path. The GameController3 parameters (``config/*/params.yaml``) appear
under snake_case names with seconds as numbers; ``referee`` holds the parameters of the
automatic referee (how it judges the facts), which GameController3 does not have.

Loading is strict: an unknown key, a missing key or a value of the wrong type is a
``ProfileError`` that names the key and the file. A profile may start from another one
with ``"extends": "<name or path>"`` (a path relative to the profile's folder) and override
some keys; nested objects are merged key by key.

Values ``null`` are taken from the match config (``match_runtime.config.MatchConfig``), so
that short test matches keep working with ``--duration``, ``ready_s`` and ``set_s``:

* ``players_per_team``: ``max(config.players)``;
* ``half_s``: ``config.duration_s``;
* ``set_plays.kick_off.ready_s``: ``config.ready_s``;
* ``referee.set_s``: ``config.set_s``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import msgspec
from msgspec import Struct

PROFILE_DIR = Path(__file__).resolve().parent / "profiles"
BUILTIN_PROFILES = ("champions_cup", "challenge_shield", "custom")
DEFAULT_PROFILE = "custom"

PENALTY_NAMES = (
    "illegal_ball_contact", "player_pushing", "illegal_motion_in_set", "inactive_player",
    "illegal_position", "leaving_the_field", "request_for_pickup", "local_game_stuck",
    "illegal_position_in_set", "player_stance", "illegal_motion_in_standby", "manual",
)
SET_PLAY_NAMES = ("kick_off", "kick_in", "goal_kick", "corner_kick", "pushing_free_kick",
                  "penalty_kick")


class ProfileError(ValueError):
    pass


class PenaltyParams(Struct, forbid_unknown_fields=True, frozen=True):
    duration_s: float
    incremental: bool


class Penalties(Struct, forbid_unknown_fields=True, frozen=True):
    illegal_ball_contact: PenaltyParams
    player_pushing: PenaltyParams
    illegal_motion_in_set: PenaltyParams
    inactive_player: PenaltyParams
    illegal_position: PenaltyParams
    leaving_the_field: PenaltyParams
    request_for_pickup: PenaltyParams
    local_game_stuck: PenaltyParams
    illegal_position_in_set: PenaltyParams
    player_stance: PenaltyParams
    illegal_motion_in_standby: PenaltyParams
    manual: PenaltyParams


class SetPlayParams(Struct, forbid_unknown_fields=True, frozen=True):
    duration_s: float  # restricted Playing (until "ball free")
    ready_s: float | None  # Ready before it (0: no Ready/Set); null only for kick_off


class SetPlays(Struct, forbid_unknown_fields=True, frozen=True):
    kick_off: SetPlayParams
    kick_in: SetPlayParams
    goal_kick: SetPlayParams
    corner_kick: SetPlayParams
    pushing_free_kick: SetPlayParams
    penalty_kick: SetPlayParams


class RefereeParams(Struct, forbid_unknown_fields=True, frozen=True):
    """How the automatic referee turns the world's facts into calls."""

    enabled: bool  # false: only timers and manual commands
    kick_off_team: int  # 1 or 2: kick-off of the first half
    standby_s: float  # Standby before the automatic "Ready" call (used when there is a Standby)
    set_s: float | None  # Set before the automatic "Playing" whistle
    free_kick_radius_mm: float  # opponents keep this distance during a free kick
    encroachment_grace_s: float  # time opponents have to clear that circle
    pushing_ball_radius_mm: float  # pushing within this distance of the ball: free kick
    pushing_contact_s: float  # contact this long while moving into the opponent: pushing
    pushing_min_speed_mmps: float  # a robot slower than this towards the other is not pushing
    charging_speed_mmps: float  # running into an opponent this fast: pushing at once
    fallen_s: float  # fallen this long: inactive (fallen) player
    inactive_s: float  # missing from the facts (process not answering) this long: inactive
    game_stuck_s: float  # no ball progress this long in Playing: game stuck
    ball_progress_mm: float  # ball movement that counts as progress
    global_game_stuck_distance_mm: float  # no robot this close to a stuck ball: global stuck
    motion_tolerance_mm: float  # moving more than this in Standby or Set: illegal motion
    motion_tolerance_rad: float
    motion_grace_s: float  # after entering Standby or Set, before motion is judged
    leaving_field_margin_mm: float  # centre beyond the outer line edge by more: leaving
    penalty_area_max_players: int  # per team and penalty area
    penalty_area_grace_s: float
    placement_clearance_mm: float  # robots this close to a placed ball are moved away
    robot_radius_mm: float  # footprint used for occupancy of placement spots
    penalty_shootout_if_tied: bool  # start a penalty shoot-out after a tied second half
    penalty_shot_prepare_s: float  # between penalty shots, before the next Set
    penalty_shootout_goal_side: int  # +1 / -1: the goal every penalty shot is taken on


class RuleProfile(Struct, forbid_unknown_fields=True, frozen=True):
    name: str
    players_per_team: int | None
    half_s: float | None
    half_time_break_s: float
    timeout_s: float
    timeouts_per_team: int
    referee_timeout_s: float
    messages_per_team: int
    messages_per_team_per_extra_minute: int
    max_message_bytes: int
    mercy_rule_score_difference: int
    penalty_shots: int
    sudden_death_penalty_shots: int
    penalty_shot_s: float
    delay_after_goal_s: float  # the broadcast keeps the state before a goal this long
    delay_after_playing_s: float  # the broadcast keeps Set this long after the whistle
    delay_after_ready_s: float  # GameController3 delayAfterReady: > 0 means a Standby state
    long_game: bool  # playoff: the clock stops in Ready and Set
    clock_runs_in_first_ready_set: bool  # also before the first kick-off of a half (tests)
    penalty_duration_increment_s: float
    penalties: Penalties
    set_plays: SetPlays
    referee: RefereeParams
    extends: str | None = None

    # ------------------------------------------------------------------ helpers
    def penalty(self, name: str) -> PenaltyParams:
        return getattr(self.penalties, name)

    def set_play(self, name: str) -> SetPlayParams:
        return getattr(self.set_plays, name)

    @property
    def has_standby(self) -> bool:
        return self.delay_after_ready_s > 0


# --------------------------------------------------------------------------- loading
def _profile_path(name_or_path: str | Path, base: Path | None = None) -> Path:
    text = str(name_or_path)
    if text in BUILTIN_PROFILES:
        return PROFILE_DIR / f"{text}.json"
    path = Path(text)
    if not path.is_absolute() and base is not None and not path.exists():
        path = base / path
    return path


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def _read(path: Path, chain: tuple[Path, ...]) -> dict[str, Any]:
    if path in chain:
        raise ProfileError(f"{path}: 'extends' loops back to {path.name}")
    try:
        raw = msgspec.json.decode(path.read_bytes())
    except OSError as error:
        raise ProfileError(f"{path}: {error.strerror or error}") from None
    except msgspec.DecodeError as error:
        raise ProfileError(f"{path}: not valid JSON: {error}") from None
    if not isinstance(raw, dict):
        raise ProfileError(f"{path}: expected a JSON object at the top level")
    parent = raw.get("extends")
    if parent is None:
        return raw
    if not isinstance(parent, str):
        raise ProfileError(f"{path}: 'extends' must be a profile name or a path")
    base = _read(_profile_path(parent, path.parent), chain + (path,))
    merged = _merge(base, raw)
    merged["extends"] = parent
    return merged


def load_profile(name_or_path: str | Path) -> RuleProfile:
    """Load and validate a profile (built-in name or path); raises ProfileError."""
    path = _profile_path(name_or_path)
    data = _read(path, ())
    try:
        profile = msgspec.convert(data, RuleProfile)
    except msgspec.ValidationError as error:
        raise ProfileError(f"{path}: {error}") from None
    _check(profile, path)
    return profile


def _check(profile: RuleProfile, path: Path) -> None:
    def fail(key: str, message: str) -> None:
        raise ProfileError(f"{path}: {key}: {message}")

    if profile.players_per_team is not None and not 1 <= profile.players_per_team <= 20:
        fail("players_per_team", f"{profile.players_per_team} is outside 1..20")
    if profile.half_s is not None and profile.half_s <= 0:
        fail("half_s", "must be > 0")
    for name in ("half_time_break_s", "timeout_s", "referee_timeout_s", "penalty_shot_s",
                 "delay_after_goal_s", "delay_after_playing_s", "delay_after_ready_s",
                 "penalty_duration_increment_s"):
        if getattr(profile, name) < 0:
            fail(name, "must be >= 0")
    for name in ("timeouts_per_team", "messages_per_team", "messages_per_team_per_extra_minute",
                 "max_message_bytes", "mercy_rule_score_difference", "penalty_shots",
                 "sudden_death_penalty_shots"):
        if getattr(profile, name) < 0:
            fail(name, "must be >= 0")
    for name in PENALTY_NAMES:
        if profile.penalty(name).duration_s < 0:
            fail(f"penalties.{name}.duration_s", "must be >= 0")
    for name in SET_PLAY_NAMES:
        params = profile.set_play(name)
        if params.duration_s < 0:
            fail(f"set_plays.{name}.duration_s", "must be >= 0")
        if params.ready_s is None and name != "kick_off":
            fail(f"set_plays.{name}.ready_s", "null is only allowed for kick_off")
        if params.ready_s is not None and params.ready_s < 0:
            fail(f"set_plays.{name}.ready_s", "must be >= 0")
    referee = profile.referee
    if referee.kick_off_team not in (1, 2):
        fail("referee.kick_off_team", f"{referee.kick_off_team} is not 1 or 2")
    if referee.penalty_shootout_goal_side not in (-1, 1):
        fail("referee.penalty_shootout_goal_side", "must be +1 or -1")
    for name in RefereeParams.__struct_fields__:
        value = getattr(referee, name)
        if isinstance(value, (int, float)) and not isinstance(value, bool) and value < 0 \
                and name != "penalty_shootout_goal_side":
            fail(f"referee.{name}", "must be >= 0")


class ResolvedTimes(Struct, frozen=True):
    """The values a profile leaves to the match config, resolved (ms)."""

    players_per_team: int
    half_ms: int
    kick_off_ready_ms: int
    set_ms: int


def resolve(profile: RuleProfile, config: Any) -> ResolvedTimes:
    """Fill the profile's null values from the match config; check the team sizes."""
    players = tuple(config.players)
    per_team = profile.players_per_team if profile.players_per_team is not None else max(players)
    if max(players) > per_team:
        raise ProfileError(f"profile {profile.name!r}: {max(players)} players in a team, "
                           f"the profile allows {per_team}")
    half_s = profile.half_s if profile.half_s is not None else config.duration_s
    ready_s = profile.set_plays.kick_off.ready_s
    ready_s = config.ready_s if ready_s is None else ready_s
    set_s = profile.referee.set_s if profile.referee.set_s is not None else config.set_s
    return ResolvedTimes(per_team, round(half_s * 1000), round(ready_s * 1000),
                         round(set_s * 1000))
