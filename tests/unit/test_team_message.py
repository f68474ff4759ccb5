"""Compact team message, version 1 (teamcomm.team_message)."""

from __future__ import annotations

import dataclasses
import math
import struct

import numpy as np
import pytest

from teamcomm.team_message import (
    MAX_MESSAGE_BYTES, SIZE_V1, TeamMessage, TeamMessageError, decode, encode,
)

# Version 1 layout (offset, struct format), written from the format description.
FIELDS = {
    "version": (0, "B"), "team": (1, "B"), "player": (2, "B"), "timestamp": (3, "I"),
    "x": (7, "h"), "y": (9, "h"), "theta": (11, "h"), "quality": (13, "B"),
    "ball_x": (14, "h"), "ball_y": (16, "h"), "ball_vx": (18, "h"), "ball_vy": (20, "h"),
    "ball_age": (22, "H"), "flags": (24, "B"), "role": (25, "B"),
}
LENGTH = 26


def hand_built(**fields) -> bytes:
    values = {"version": 1, "team": 42, "player": 3, "timestamp": 123_456_789,
              "x": -1500, "y": 2200, "theta": 15708, "quality": 204,
              "ball_x": 3100, "ball_y": -450, "ball_vx": -1200, "ball_vy": 35,
              "ball_age": 480, "flags": 1, "role": 2}
    values.update(fields)
    buf = bytearray(LENGTH)
    for name, (offset, fmt) in FIELDS.items():
        struct.pack_into("<" + fmt, buf, offset, values[name])
    return bytes(buf)


SAMPLE = TeamMessage(team=42, player=3, timestamp_ms=123_456_789, x_mm=-1500.0, y_mm=2200.0,
                     theta_rad=1.5708, pose_quality=0.8, ball_x_mm=3100.0, ball_y_mm=-450.0,
                     ball_vx_mmps=-1200.0, ball_vy_mmps=35.0, ball_age_ms=480, fallen=True,
                     role=2)


def test_size_within_budget():
    assert SIZE_V1 == LENGTH <= MAX_MESSAGE_BYTES == 128
    assert len(encode(SAMPLE)) == LENGTH


def test_decode_hand_built():
    message = decode(hand_built())
    assert message == SAMPLE
    assert message.version == 1


def test_encode_matches_hand_built():
    assert encode(SAMPLE) == hand_built()


def test_literal_bytes():
    raw = bytes.fromhex("01 2a 03 15cd5b07 24fa 9808 5c3d cc 1c0c 3efe 50fb 2300 e001 01 02")
    assert raw == hand_built()


def test_round_trip_and_defaults():
    assert decode(encode(SAMPLE)) == SAMPLE
    plain = TeamMessage(team=1, player=1, timestamp_ms=0, x_mm=0.0, y_mm=0.0, theta_rad=0.0,
                        pose_quality=0.0)
    assert plain.ball_age_ms == -1 and plain.role == 0 and not plain.fallen
    raw = encode(plain)
    assert raw[22:24] == b"\xff\xff"  # never seen
    assert decode(raw) == plain


def test_quantisation():
    message = dataclasses.replace(SAMPLE, x_mm=12.4, y_mm=-12.6, theta_rad=0.12345,
                                  pose_quality=0.5)
    decoded = decode(encode(message))
    assert (decoded.x_mm, decoded.y_mm) == (12.0, -13.0)
    assert decoded.theta_rad == pytest.approx(0.1234, abs=1e-9) or \
        decoded.theta_rad == pytest.approx(0.1235, abs=1e-9)
    assert abs(decoded.pose_quality - 0.5) <= 0.5 / 255


def angle_diff(a: float, b: float) -> float:
    return abs(math.remainder(a - b, 2 * math.pi))


@pytest.mark.parametrize("theta", [
    math.pi, -math.pi, math.pi - 1e-6, -math.pi + 1e-6, math.pi - 3e-5, -math.pi + 3e-5,
    math.pi + 1e-3, -math.pi - 1e-3, 3 * math.pi - 0.2, -7.0, 2 * math.pi, 0.0,
])
def test_angle_wrap(theta):
    decoded = decode(encode(dataclasses.replace(SAMPLE, theta_rad=theta))).theta_rad
    assert -math.pi <= decoded <= math.pi
    assert angle_diff(decoded, theta) <= 0.6e-4


def test_angle_near_pi_keeps_side():
    assert decode(encode(dataclasses.replace(SAMPLE, theta_rad=math.pi - 3e-4))).theta_rad > 3.14
    assert decode(encode(dataclasses.replace(SAMPLE, theta_rad=-math.pi + 3e-4))).theta_rad < -3.14
    # just past +pi lands near -pi and vice versa
    assert decode(encode(dataclasses.replace(SAMPLE, theta_rad=math.pi + 1e-3))).theta_rad < -3.14
    assert decode(encode(dataclasses.replace(SAMPLE, theta_rad=-math.pi - 1e-3))).theta_rad > 3.14
    assert decode(encode(dataclasses.replace(SAMPLE, theta_rad=math.pi))).theta_rad == math.pi
    assert decode(encode(dataclasses.replace(SAMPLE, theta_rad=-math.pi))).theta_rad == -math.pi


def test_clamping_of_physical_values():
    message = dataclasses.replace(SAMPLE, x_mm=1e6, y_mm=-1e6, ball_vx_mmps=40_000.0,
                                  ball_vy_mmps=-1e9, pose_quality=1.7, ball_age_ms=10**7)
    decoded = decode(encode(message))
    assert (decoded.x_mm, decoded.y_mm) == (32767.0, -32767.0)
    assert (decoded.ball_vx_mmps, decoded.ball_vy_mmps) == (32767.0, -32767.0)
    assert decoded.pose_quality == 1.0
    assert decoded.ball_age_ms == 0xFFFE
    assert decode(encode(dataclasses.replace(SAMPLE, pose_quality=-0.3))).pose_quality == 0.0


@pytest.mark.parametrize("change", [
    {"player": 0}, {"player": 21}, {"team": 0}, {"team": 256}, {"timestamp_ms": -1},
    {"timestamp_ms": 2**32}, {"x_mm": math.nan}, {"theta_rad": math.inf},
    {"pose_quality": math.nan}, {"ball_vx_mmps": -math.inf}, {"ball_age_ms": -2},
    {"role": 256}, {"role": -1}, {"version": 2}, {"fallen": 1}, {"player": 2.0},
    {"x_mm": "1"},
])
def test_encode_refuses_nonsense(change):
    with pytest.raises(TeamMessageError):
        encode(dataclasses.replace(SAMPLE, **change))


def test_encode_refuses_non_message():
    with pytest.raises(TeamMessageError):
        encode(b"hello")  # type: ignore[arg-type]


@pytest.mark.parametrize("raw", [
    b"", hand_built()[:-1], hand_built() + b"\x00", hand_built() + bytes(200),
    hand_built(version=0), hand_built(version=2), hand_built(version=255),
    hand_built(team=0), hand_built(player=0), hand_built(player=21),
    hand_built(theta=31417), hand_built(theta=-31417), hand_built(x=-32768),
    hand_built(ball_vy=-32768), hand_built(flags=2), hand_built(flags=0x81),
])
def test_decode_rejections(raw):
    with pytest.raises(TeamMessageError):
        decode(raw)


def test_decode_non_bytes():
    for value in (None, "x" * 26, 26, [1] * 26):
        with pytest.raises(TeamMessageError):
            decode(value)  # type: ignore[arg-type]


def test_error_is_value_error():
    assert issubclass(TeamMessageError, ValueError)


def test_fuzz_only_team_message_error():
    rng = np.random.default_rng(7_1287)
    valid = hand_built()
    decoded = rejected = 0
    for case in range(10_000):
        kind = case % 4
        if kind == 0:  # random length, random bytes (up to oversize)
            raw = rng.integers(0, 256, int(rng.integers(0, 300)), dtype=np.uint8).tobytes()
        elif kind == 1:  # truncated / extended valid message
            cut = int(rng.integers(0, 200))
            raw = (valid + rng.integers(0, 256, 200, dtype=np.uint8).tobytes())[:cut]
        elif kind == 2:  # version 1, random body of the right length
            raw = b"\x01" + rng.integers(0, 256, LENGTH - 1, dtype=np.uint8).tobytes()
        else:  # valid message with a few bytes changed
            buf = bytearray(valid)
            for _ in range(int(rng.integers(1, 4))):
                buf[int(rng.integers(0, LENGTH))] = int(rng.integers(0, 256))
            raw = bytes(buf)
        try:
            message = decode(raw)
        except TeamMessageError:
            rejected += 1
            continue
        decoded += 1
        assert decode(encode(message)) == message  # whatever decodes re-encodes
    assert decoded > 100 and rejected > 2500
