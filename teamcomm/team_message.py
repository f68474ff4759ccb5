"""Compact team message (SPL team communication payload, at most 128 bytes).

Version 2 layout, little-endian, packed, ``33 + 7 * n`` bytes for ``n`` robot
observations (``n`` <= 13, so at most 124 bytes); docs/teamcomm.md has the same table::

    offset size field
    0      u8   version (2)
    1      u8   team number (GameController team number, 1..255)
    2      u8   player number (1..20)
    3      u32  sim timestamp, ms
    7      i16  own pose x, mm, field frame (clamped to +-32767)
    9      i16  own pose y, mm, field frame (clamped)
    11     i16  own pose theta, 1e-4 rad, wrapped into [-pi, pi] (|value| <= 31416)
    13     u8   pose quality, 0..255 -> 0..1
    14     i16  ball x, mm, field frame (clamped; 0 when never seen)
    16     i16  ball y, mm, field frame (clamped; 0 when never seen)
    18     i16  ball vx, mm/s, field frame (clamped; 0 when never seen)
    20     i16  ball vy, mm/s, field frame (clamped; 0 when never seen)
    22     u16  ball age, ms (0xFFFF never seen; larger ages clamp to 0xFFFE)
    24     u8   flags: bit 0 fallen, bit 1 kick target present, other bits 0
    25     u8   role (team-internal code, 0 none)
    26     u8   soccer symbol (SoccerSymbol, 0 none)
    27     u8   pass target: player number 1..20 (not the sender), 0 none
    28     i16  kick target x, mm, field frame (clamped; 0 without flag bit 1)
    30     i16  kick target y, mm, field frame (clamped; 0 without flag bit 1)
    32     u8   n, number of robot observations
    33+7i  i16  observation i: x, mm, field frame (clamped)
    35+7i  i16  observation i: y, mm, field frame (clamped)
    37+7i  u8   observation i: position standard deviation, 20 mm units (clamps at 255)
    38+7i  u8   observation i: age, 50 ms units (clamps at 255 = 12.75 s)
    39+7i  u8   observation i: bits 0-1 team (0 unknown, 1 own, 2 opponent),
                bit 2 fallen, other bits 0

Version 1 (26 bytes, no intention and no observations) is no longer decoded: a team
runs one code base, so both ends always speak the same version, and a strict decoder
with a single layout is simpler to trust. A version-1 payload is rejected like any
other unknown version (``TeamMessageError``). Bytes 0..25 of version 2 are laid out as
version 1 was.

Decoding is strict: anything malformed raises ``TeamMessageError`` (a ``ValueError``) and
never any other exception type. Encoding refuses nonsense (wrong types, NaN, out-of-range
identifiers) and anything over 128 bytes; physical values that merely exceed the wire
range are clamped (see ``encode``).
"""

from __future__ import annotations

import enum
import math
import struct
from dataclasses import dataclass

VERSION = 2
MAX_MESSAGE_BYTES = 128  # SPL rules: a team message carries at most 128 bytes
MAX_PLAYER_NUMBER = 20
BALL_AGE_NEVER = -1  # in TeamMessage.ball_age_ms
WIRE_BALL_AGE_NEVER = 0xFFFF
WIRE_BALL_AGE_MAX = 0xFFFE
THETA_SCALE = 1e4  # wire units per rad
THETA_WIRE_MAX = round(math.pi * THETA_SCALE)  # 31416
ROLE_NONE = 0
NO_PASS_TARGET = 0
FLAG_FALLEN = 0x01
FLAG_KICK_TARGET = 0x02
_FLAGS = FLAG_FALLEN | FLAG_KICK_TARGET

OBSERVATION_STD_UNIT_MM = 20.0
OBSERVATION_AGE_UNIT_MS = 50
OBSERVATION_FALLEN = 0x04
OBSERVATION_TEAM_MASK = 0x03

TEAM_UNKNOWN = 0  # RobotObservation.team: jersey not recognised
TEAM_OWN = 1  # a teammate of the sender
TEAM_OPPONENT = 2

_HEADER = struct.Struct("<BBBIhhhBhhhhHBBBBhhB")
_OBSERVATION = struct.Struct("<hhBBB")
HEADER_BYTES = _HEADER.size  # 33
OBSERVATION_BYTES = _OBSERVATION.size  # 7
MAX_OBSERVATIONS = (MAX_MESSAGE_BYTES - HEADER_BYTES) // OBSERVATION_BYTES  # 13
assert (HEADER_BYTES, OBSERVATION_BYTES, MAX_OBSERVATIONS) == (33, 7, 13)

_I16 = 32767
_U32 = 0xFFFFFFFF


class TeamMessageError(ValueError):
    """A team message that cannot be encoded or decoded."""


class SoccerSymbol(enum.IntEnum):
    """What the sender is doing now (Nao Devils' soccer symbols), so mates can support it."""

    NONE = 0
    SEARCHING_BALL = 1
    GOING_TO_BALL = 2
    DRIBBLING = 3
    KICKING = 4
    PASSING = 5  # see TeamMessage.pass_target
    RECEIVING_PASS = 6
    POSITIONING = 7
    DEFENDING = 8
    GUARDING_GOAL = 9
    STANDING = 10


@dataclass(frozen=True)
class RobotObservation:
    """One entry of the sender's percept buffer: a robot it saw. Field frame, mm, ms."""

    x_mm: float
    y_mm: float
    team: int = TEAM_UNKNOWN  # TEAM_UNKNOWN, TEAM_OWN (the sender's team) or TEAM_OPPONENT
    fallen: bool = False
    std_mm: float = 0.0  # position standard deviation; wire: 20 mm steps, at most 5100
    age_ms: int = 0  # since last seen, at sending; wire: 50 ms steps, at most 12750


@dataclass(frozen=True)
class TeamMessage:
    """One robot's broadcast to its team. Field frame, mm, mm/s, rad, sim ms."""

    team: int
    player: int
    timestamp_ms: int
    x_mm: float
    y_mm: float
    theta_rad: float
    pose_quality: float  # 0..1
    ball_x_mm: float = 0.0
    ball_y_mm: float = 0.0
    ball_vx_mmps: float = 0.0
    ball_vy_mmps: float = 0.0
    ball_age_ms: int = BALL_AGE_NEVER  # ms since the ball was last seen, -1 never
    fallen: bool = False
    role: int = ROLE_NONE
    soccer_symbol: int = SoccerSymbol.NONE
    pass_target: int = NO_PASS_TARGET  # player number of the intended receiver, 0 none
    kick_target_mm: tuple[float, float] | None = None  # where the sender intends to kick
    observations: tuple[RobotObservation, ...] = ()  # at most MAX_OBSERVATIONS
    version: int = VERSION


def message_size(observations: int) -> int:
    """Bytes of a version-2 message with that many robot observations."""
    return HEADER_BYTES + OBSERVATION_BYTES * observations


# --------------------------------------------------------------------------- helpers
def _int(value: object, low: int, high: int, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise TeamMessageError(f"{name}: {value!r} is not an integer")
    if not low <= value <= high:
        raise TeamMessageError(f"{name}: {value} is outside {low}..{high}")
    return int(value)


def _number(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TeamMessageError(f"{name}: {value!r} is not a number")
    number = float(value)
    if not math.isfinite(number):
        raise TeamMessageError(f"{name}: {number} is not finite")
    return number


def _bool(value: object, name: str) -> bool:
    if not isinstance(value, bool):
        raise TeamMessageError(f"{name}: {value!r} is not a bool")
    return value


def _i16(value: object, name: str) -> int:
    """Round to the nearest integer, clamped to the i16 range (physically meaningful)."""
    return int(min(max(round(_number(value, name)), -_I16), _I16))


def _u8_steps(value: object, unit: float, name: str) -> int:
    """A non-negative quantity in ``unit`` steps, clamped to 0..255."""
    number = _number(value, name)
    if number < 0:
        raise TeamMessageError(f"{name}: {number} is negative")
    return int(min(round(number / unit), 255))


def wrap_angle(theta: float) -> float:
    """Wrap into [-pi, pi] (+pi and -pi both stay as they are)."""
    return math.remainder(theta, 2 * math.pi)


def _theta_to_wire(theta: object) -> int:
    wrapped = wrap_angle(_number(theta, "theta_rad"))
    return int(min(max(round(wrapped * THETA_SCALE), -THETA_WIRE_MAX), THETA_WIRE_MAX))


def _theta_from_wire(value: int) -> float:
    return min(max(value / THETA_SCALE, -math.pi), math.pi)


def _encode_observation(index: int, obs: object) -> bytes:
    name = f"observations[{index}]"
    if not isinstance(obs, RobotObservation):
        raise TeamMessageError(f"{name}: expected RobotObservation, got {type(obs).__name__}")
    team = _int(obs.team, TEAM_UNKNOWN, TEAM_OPPONENT, f"{name}.team")
    info = team | (OBSERVATION_FALLEN if _bool(obs.fallen, f"{name}.fallen") else 0)
    age = _int(obs.age_ms, 0, 2**63, f"{name}.age_ms")
    return _OBSERVATION.pack(
        _i16(obs.x_mm, f"{name}.x_mm"), _i16(obs.y_mm, f"{name}.y_mm"),
        _u8_steps(obs.std_mm, OBSERVATION_STD_UNIT_MM, f"{name}.std_mm"),
        min(round(age / OBSERVATION_AGE_UNIT_MS), 255), info)


# --------------------------------------------------------------------------- codec
def encode(message: TeamMessage) -> bytes:
    """Encode; raises TeamMessageError for nonsense values or a payload over 128 bytes.

    Clamped rather than refused: positions and velocities (to the i16 range), pose
    quality (to 0..1), ball age (to 0xFFFE ms), observation std and age (to 255 steps);
    theta is wrapped into [-pi, pi]. A ball never seen is written as zeros.
    """
    if not isinstance(message, TeamMessage):
        raise TeamMessageError(f"expected TeamMessage, got {type(message).__name__}")
    if message.version != VERSION:
        raise TeamMessageError(f"version: {message.version!r}, this encoder writes {VERSION}")
    observations = message.observations
    if not isinstance(observations, (tuple, list)):
        raise TeamMessageError(f"observations: expected a tuple, got {type(observations).__name__}")
    size = message_size(len(observations))
    if size > MAX_MESSAGE_BYTES:
        raise TeamMessageError(
            f"{len(observations)} robot observations make {size} bytes, at most "
            f"{MAX_MESSAGE_BYTES} ({MAX_OBSERVATIONS} observations)")
    player = _int(message.player, 1, MAX_PLAYER_NUMBER, "player")
    quality = min(max(_number(message.pose_quality, "pose_quality"), 0.0), 1.0)
    age = _int(message.ball_age_ms, BALL_AGE_NEVER, 2**63, "ball_age_ms")
    if age == BALL_AGE_NEVER:
        wire_age, ball = WIRE_BALL_AGE_NEVER, (0, 0, 0, 0)
    else:
        wire_age = min(age, WIRE_BALL_AGE_MAX)
        ball = (_i16(message.ball_x_mm, "ball_x_mm"), _i16(message.ball_y_mm, "ball_y_mm"),
                _i16(message.ball_vx_mmps, "ball_vx_mmps"), _i16(message.ball_vy_mmps, "ball_vy_mmps"))
    flags = FLAG_FALLEN if _bool(message.fallen, "fallen") else 0
    pass_target = _int(message.pass_target, NO_PASS_TARGET, MAX_PLAYER_NUMBER, "pass_target")
    if pass_target == player:
        raise TeamMessageError(f"pass_target: {pass_target} is the sender itself")
    kick = message.kick_target_mm
    if kick is None:
        kick_wire = (0, 0)
    else:
        if not isinstance(kick, (tuple, list)) or len(kick) != 2:
            raise TeamMessageError(f"kick_target_mm: {kick!r} is not an (x, y) pair")
        kick_wire = (_i16(kick[0], "kick_target_mm[0]"), _i16(kick[1], "kick_target_mm[1]"))
        flags |= FLAG_KICK_TARGET
    symbol = _int(message.soccer_symbol, 0, max(SoccerSymbol), "soccer_symbol")
    header = _HEADER.pack(
        VERSION,
        _int(message.team, 1, 255, "team"),
        player,
        _int(message.timestamp_ms, 0, _U32, "timestamp_ms"),
        _i16(message.x_mm, "x_mm"),
        _i16(message.y_mm, "y_mm"),
        _theta_to_wire(message.theta_rad),
        round(quality * 255),
        *ball,
        wire_age,
        flags,
        _int(message.role, 0, 255, "role"),
        symbol,
        pass_target,
        *kick_wire,
        len(observations),
    )
    payload = header + b"".join(_encode_observation(i, o) for i, o in enumerate(observations))
    if len(payload) > MAX_MESSAGE_BYTES:  # cannot happen after the size check; a last guard
        raise TeamMessageError(f"{len(payload)} bytes, at most {MAX_MESSAGE_BYTES}")
    return payload


def _check_i16(value: int, name: str) -> None:
    if value == -_I16 - 1:  # -32768 is never written (clamping is symmetric)
        raise TeamMessageError(f"{name}: -32768 is not a valid value")


def _decode_observation(raw: bytes, offset: int, index: int) -> RobotObservation:
    x, y, std, age, info = _OBSERVATION.unpack_from(raw, offset)
    name = f"observation {index}"
    _check_i16(x, f"{name} x")
    _check_i16(y, f"{name} y")
    if info & ~(OBSERVATION_TEAM_MASK | OBSERVATION_FALLEN):
        raise TeamMessageError(f"{name}: unknown bits in {info:#04x}")
    team = info & OBSERVATION_TEAM_MASK
    if team > TEAM_OPPONENT:
        raise TeamMessageError(f"{name}: team code {team} is not 0, 1 or 2")
    return RobotObservation(x_mm=float(x), y_mm=float(y), team=team,
                            fallen=bool(info & OBSERVATION_FALLEN),
                            std_mm=std * OBSERVATION_STD_UNIT_MM,
                            age_ms=age * OBSERVATION_AGE_UNIT_MS)


def _decode_v2(raw: bytes) -> TeamMessage:
    if len(raw) < HEADER_BYTES:
        raise TeamMessageError(f"version 2: {len(raw)} bytes, at least {HEADER_BYTES}")
    (_, team, player, timestamp, x, y, theta, quality, ball_x, ball_y, ball_vx, ball_vy,
     age, flags, role, symbol, pass_target, kick_x, kick_y, count) = _HEADER.unpack_from(raw)
    if len(raw) != message_size(count):
        raise TeamMessageError(
            f"version 2 with {count} observations: {len(raw)} bytes, expected {message_size(count)}")
    _int(team, 1, 255, "team")
    _int(player, 1, MAX_PLAYER_NUMBER, "player")
    _int(theta, -THETA_WIRE_MAX, THETA_WIRE_MAX, "theta")
    for name, value in (("x", x), ("y", y), ("ball_x", ball_x), ("ball_y", ball_y),
                        ("ball_vx", ball_vx), ("ball_vy", ball_vy), ("kick_x", kick_x),
                        ("kick_y", kick_y)):
        _check_i16(value, name)
    if flags & ~_FLAGS:
        raise TeamMessageError(f"flags: unknown bits in {flags:#04x}")
    if age == WIRE_BALL_AGE_NEVER and (ball_x, ball_y, ball_vx, ball_vy) != (0, 0, 0, 0):
        raise TeamMessageError("ball never seen, but its position or velocity is not 0")
    if not flags & FLAG_KICK_TARGET and (kick_x, kick_y) != (0, 0):
        raise TeamMessageError("no kick target, but its position is not 0")
    if symbol > max(SoccerSymbol):
        raise TeamMessageError(f"soccer symbol {symbol} is unknown (0..{max(SoccerSymbol)})")
    _int(pass_target, NO_PASS_TARGET, MAX_PLAYER_NUMBER, "pass_target")
    if pass_target == player:
        raise TeamMessageError(f"pass target {pass_target} is the sender itself")
    observations = tuple(_decode_observation(raw, message_size(i), i) for i in range(count))
    return TeamMessage(
        team=team, player=player, timestamp_ms=timestamp,
        x_mm=float(x), y_mm=float(y), theta_rad=_theta_from_wire(theta),
        pose_quality=quality / 255,
        ball_x_mm=float(ball_x), ball_y_mm=float(ball_y),
        ball_vx_mmps=float(ball_vx), ball_vy_mmps=float(ball_vy),
        ball_age_ms=BALL_AGE_NEVER if age == WIRE_BALL_AGE_NEVER else age,
        fallen=bool(flags & FLAG_FALLEN), role=role, soccer_symbol=SoccerSymbol(symbol),
        pass_target=pass_target,
        kick_target_mm=(float(kick_x), float(kick_y)) if flags & FLAG_KICK_TARGET else None,
        observations=observations, version=VERSION,
    )


_DECODERS = {VERSION: _decode_v2}


def decode(data: bytes) -> TeamMessage:
    """Strictly decode a team message; raises TeamMessageError only."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise TeamMessageError(f"expected bytes, got {type(data).__name__}")
    raw = bytes(data)
    if not raw:
        raise TeamMessageError("empty team message")
    if len(raw) > MAX_MESSAGE_BYTES:
        raise TeamMessageError(f"{len(raw)} bytes, at most {MAX_MESSAGE_BYTES}")
    decoder = _DECODERS.get(raw[0])
    if decoder is None:
        hint = " (version 1 is no longer decoded)" if raw[0] == 1 else ""
        raise TeamMessageError(f"unknown version {raw[0]}{hint}")
    return decoder(raw)
