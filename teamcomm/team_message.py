"""Compact team message (SPL team communication payload, at most 128 bytes).

Version 1 layout, little-endian, packed, 26 bytes::

    offset size field
    0      u8   version (1)
    1      u8   team number (GameController team number, 1..255)
    2      u8   player number (1..20)
    3      u32  sim timestamp, ms
    7      i16  own pose x, mm (clamped to +-32767)
    9      i16  own pose y, mm (clamped to +-32767)
    11     i16  own pose theta, 1e-4 rad, wrapped into [-pi, pi] (|value| <= 31416)
    13     u8   pose quality, 0..255 -> 0..1
    14     i16  ball x, mm, field frame (clamped)
    16     i16  ball y, mm, field frame (clamped)
    18     i16  ball vx, mm/s, field frame (clamped)
    20     i16  ball vy, mm/s, field frame (clamped)
    22     u16  ball age, ms (0xFFFF never seen; larger ages clamp to 0xFFFE)
    24     u8   flags: bit 0 fallen, other bits must be 0
    25     u8   role (0 none)

The first byte is the version: ``decode`` dispatches on it, so a later version (percept
buffers, intentions) adds a layout and a decoder entry without touching version 1.
Decoding is strict: anything malformed raises ``TeamMessageError`` (a ``ValueError``) and
never any other exception type.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

VERSION = 1
MAX_MESSAGE_BYTES = 128  # SPL rules: a team message carries at most 128 bytes
MAX_PLAYER_NUMBER = 20
BALL_AGE_NEVER = -1  # in TeamMessage.ball_age_ms
WIRE_BALL_AGE_NEVER = 0xFFFF
WIRE_BALL_AGE_MAX = 0xFFFE
THETA_SCALE = 1e4  # wire units per rad
THETA_WIRE_MAX = round(math.pi * THETA_SCALE)  # 31416
ROLE_NONE = 0
FLAG_FALLEN = 0x01

_V1 = struct.Struct("<BBBIhhhBhhhhHBB")
SIZE_V1 = _V1.size  # 26
assert SIZE_V1 <= MAX_MESSAGE_BYTES

_I16 = 32767
_U32 = 0xFFFFFFFF


class TeamMessageError(ValueError):
    """A team message that cannot be encoded or decoded."""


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
    version: int = VERSION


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


def _i16(value: object, name: str) -> int:
    """Round to the nearest integer, clamped to the i16 range (physically meaningful)."""
    return int(min(max(round(_number(value, name)), -_I16), _I16))


def wrap_angle(theta: float) -> float:
    """Wrap into [-pi, pi] (+pi and -pi both stay as they are)."""
    return math.remainder(theta, 2 * math.pi)


def _theta_to_wire(theta: object) -> int:
    wrapped = wrap_angle(_number(theta, "theta_rad"))
    return int(min(max(round(wrapped * THETA_SCALE), -THETA_WIRE_MAX), THETA_WIRE_MAX))


def _theta_from_wire(value: int) -> float:
    return min(max(value / THETA_SCALE, -math.pi), math.pi)


# --------------------------------------------------------------------------- codec
def encode(message: TeamMessage) -> bytes:
    """Encode; raises TeamMessageError for nonsense values or a payload over 128 bytes.

    Clamped rather than refused: positions and velocities (to the i16 range), pose
    quality (to 0..1), ball age (to 0xFFFE ms); theta is wrapped into [-pi, pi].
    """
    if not isinstance(message, TeamMessage):
        raise TeamMessageError(f"expected TeamMessage, got {type(message).__name__}")
    if message.version != VERSION:
        raise TeamMessageError(f"version: {message.version!r}, this encoder writes {VERSION}")
    quality = min(max(_number(message.pose_quality, "pose_quality"), 0.0), 1.0)
    age = _int(message.ball_age_ms, BALL_AGE_NEVER, 2**63, "ball_age_ms")
    wire_age = WIRE_BALL_AGE_NEVER if age == BALL_AGE_NEVER else min(age, WIRE_BALL_AGE_MAX)
    if not isinstance(message.fallen, bool):
        raise TeamMessageError(f"fallen: {message.fallen!r} is not a bool")
    payload = _V1.pack(
        VERSION,
        _int(message.team, 1, 255, "team"),
        _int(message.player, 1, MAX_PLAYER_NUMBER, "player"),
        _int(message.timestamp_ms, 0, _U32, "timestamp_ms"),
        _i16(message.x_mm, "x_mm"),
        _i16(message.y_mm, "y_mm"),
        _theta_to_wire(message.theta_rad),
        round(quality * 255),
        _i16(message.ball_x_mm, "ball_x_mm"),
        _i16(message.ball_y_mm, "ball_y_mm"),
        _i16(message.ball_vx_mmps, "ball_vx_mmps"),
        _i16(message.ball_vy_mmps, "ball_vy_mmps"),
        wire_age,
        FLAG_FALLEN if message.fallen else 0,
        _int(message.role, 0, 255, "role"),
    )
    if len(payload) > MAX_MESSAGE_BYTES:  # guards later, longer versions
        raise TeamMessageError(f"{len(payload)} bytes, at most {MAX_MESSAGE_BYTES}")
    return payload


def _decode_v1(raw: bytes) -> TeamMessage:
    if len(raw) != SIZE_V1:
        raise TeamMessageError(f"version 1: {len(raw)} bytes, expected {SIZE_V1}")
    (_, team, player, timestamp, x, y, theta, quality, ball_x, ball_y, ball_vx, ball_vy,
     age, flags, role) = _V1.unpack(raw)
    _int(team, 1, 255, "team")
    _int(player, 1, MAX_PLAYER_NUMBER, "player")
    _int(theta, -THETA_WIRE_MAX, THETA_WIRE_MAX, "theta")
    for name, value in (("x", x), ("y", y), ("ball_x", ball_x), ("ball_y", ball_y),
                        ("ball_vx", ball_vx), ("ball_vy", ball_vy)):
        _int(value, -_I16, _I16, name)  # -32768 is never written
    if flags & ~FLAG_FALLEN:
        raise TeamMessageError(f"flags: unknown bits in {flags:#04x}")
    return TeamMessage(
        team=team, player=player, timestamp_ms=timestamp,
        x_mm=float(x), y_mm=float(y), theta_rad=_theta_from_wire(theta),
        pose_quality=quality / 255,
        ball_x_mm=float(ball_x), ball_y_mm=float(ball_y),
        ball_vx_mmps=float(ball_vx), ball_vy_mmps=float(ball_vy),
        ball_age_ms=BALL_AGE_NEVER if age == WIRE_BALL_AGE_NEVER else age,
        fallen=bool(flags & FLAG_FALLEN), role=role, version=VERSION,
    )


_DECODERS = {1: _decode_v1}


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
        raise TeamMessageError(f"unknown version {raw[0]}")
    return decoder(raw)
