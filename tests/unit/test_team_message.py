"""Compact team message, version 2 (teamcomm.team_message), against hand-built bytes."""

from __future__ import annotations

import dataclasses
import math
import struct

import numpy as np
import pytest

from teamcomm.team_message import (
    HEADER_BYTES,
    MAX_MESSAGE_BYTES,
    MAX_OBSERVATIONS,
    OBSERVATION_BYTES,
    TEAM_OPPONENT,
    TEAM_OWN,
    TEAM_UNKNOWN,
    RobotObservation,
    SoccerSymbol,
    TeamMessage,
    TeamMessageError,
    decode,
    encode,
    message_size,
)

# Version 2 layout (offset, struct format), written from docs/teamcomm.md.
FIELDS = {
    "version": (0, "B"), "team": (1, "B"), "player": (2, "B"), "timestamp": (3, "I"),
    "x": (7, "h"), "y": (9, "h"), "theta": (11, "h"), "quality": (13, "B"),
    "ball_x": (14, "h"), "ball_y": (16, "h"), "ball_vx": (18, "h"), "ball_vy": (20, "h"),
    "ball_age": (22, "H"), "flags": (24, "B"), "role": (25, "B"), "symbol": (26, "B"),
    "pass_target": (27, "B"), "kick_x": (28, "h"), "kick_y": (30, "h"), "count": (32, "B"),
}
OBSERVATION = {"x": (0, "h"), "y": (2, "h"), "std": (4, "B"), "age": (5, "B"), "info": (6, "B")}
HEADER = 33
ENTRY = 7

OBSERVATIONS = (
    {"x": 1200, "y": -800, "std": 7, "age": 5, "info": 2},  # opponent, 140 mm, 250 ms
    {"x": -3000, "y": 1500, "std": 20, "age": 20, "info": 5},  # own team, fallen
    {"x": 0, "y": 0, "std": 0, "age": 0, "info": 0},  # unknown
)


def hand_built(observations=OBSERVATIONS, **fields) -> bytes:
    values = {"version": 2, "team": 42, "player": 3, "timestamp": 123_456_789,
              "x": -1500, "y": 2200, "theta": 15708, "quality": 204,
              "ball_x": 3100, "ball_y": -450, "ball_vx": -1200, "ball_vy": 35,
              "ball_age": 480, "flags": 3, "role": 2, "symbol": 5, "pass_target": 4,
              "kick_x": 4500, "kick_y": -300, "count": len(observations)}
    values.update(fields)
    buf = bytearray(HEADER + ENTRY * len(observations))
    for name, (offset, fmt) in FIELDS.items():
        struct.pack_into("<" + fmt, buf, offset, values[name])
    for index, entry in enumerate(observations):
        for name, (offset, fmt) in OBSERVATION.items():
            struct.pack_into("<" + fmt, buf, HEADER + ENTRY * index + offset, entry[name])
    return bytes(buf)


SAMPLE = TeamMessage(
    team=42, player=3, timestamp_ms=123_456_789, x_mm=-1500.0, y_mm=2200.0, theta_rad=1.5708,
    pose_quality=0.8, ball_x_mm=3100.0, ball_y_mm=-450.0, ball_vx_mmps=-1200.0, ball_vy_mmps=35.0,
    ball_age_ms=480, fallen=True, role=2, soccer_symbol=SoccerSymbol.PASSING, pass_target=4,
    kick_target_mm=(4500.0, -300.0),
    observations=(RobotObservation(1200.0, -800.0, TEAM_OPPONENT, False, 140.0, 250),
                  RobotObservation(-3000.0, 1500.0, TEAM_OWN, True, 400.0, 1000),
                  RobotObservation(0.0, 0.0, TEAM_UNKNOWN, False, 0.0, 0)))
PLAIN = TeamMessage(team=1, player=1, timestamp_ms=0, x_mm=0.0, y_mm=0.0, theta_rad=0.0,
                    pose_quality=0.0)


def observation(i: int) -> RobotObservation:
    return RobotObservation(x_mm=100.0 * i, y_mm=-50.0 * i, team=i % 3, fallen=i % 2 == 0,
                            std_mm=20.0 * i, age_ms=50 * i)


def test_sizes():
    assert (HEADER_BYTES, OBSERVATION_BYTES, MAX_OBSERVATIONS) == (HEADER, ENTRY, 13)
    assert message_size(0) == 33 and message_size(13) == 124 <= MAX_MESSAGE_BYTES == 128
    assert len(encode(SAMPLE)) == HEADER + 3 * ENTRY == 54
    full = dataclasses.replace(SAMPLE, observations=tuple(observation(i) for i in range(13)))
    assert len(encode(full)) == 124


def test_decode_hand_built():
    message = decode(hand_built())
    assert message == SAMPLE
    assert message.version == 2 and message.soccer_symbol is SoccerSymbol.PASSING


def test_encode_matches_hand_built():
    assert encode(SAMPLE) == hand_built()


def test_literal_bytes():
    raw = bytes.fromhex(
        "02 2a 03 15cd5b07 24fa 9808 5c3d cc 1c0c 3efe 50fb 2300 e001 03 02 05 04 9411 d4fe 03"
        " b004 e0fc 07 05 02"
        " 48f4 dc05 14 14 05"
        " 0000 0000 00 00 00")
    assert raw == hand_built()


def test_round_trip_and_defaults():
    assert decode(encode(SAMPLE)) == SAMPLE
    assert (PLAIN.ball_age_ms, PLAIN.role, PLAIN.fallen, PLAIN.soccer_symbol, PLAIN.pass_target,
            PLAIN.kick_target_mm, PLAIN.observations) == (-1, 0, False, 0, 0, None, ())
    raw = encode(PLAIN)
    assert len(raw) == HEADER
    assert raw[22:24] == b"\xff\xff"  # never seen
    assert raw[24] == 0 and raw[26:33] == bytes(7)  # no flags, symbol, pass, kick, observations
    assert decode(raw) == PLAIN


def test_ball_never_seen_is_written_as_zeros():
    message = dataclasses.replace(SAMPLE, ball_age_ms=-1)
    raw = encode(message)
    assert raw[14:22] == bytes(8) and raw[22:24] == b"\xff\xff"
    decoded = decode(raw)
    assert decoded.ball_age_ms == -1 and (decoded.ball_x_mm, decoded.ball_vy_mmps) == (0.0, 0.0)


def test_quantisation():
    message = dataclasses.replace(
        SAMPLE, x_mm=12.4, y_mm=-12.6, theta_rad=0.12345, pose_quality=0.5,
        kick_target_mm=(10.6, -0.4),
        observations=(RobotObservation(1.4, 2.6, TEAM_OWN, False, std_mm=31.0, age_ms=74),))
    decoded = decode(encode(message))
    assert (decoded.x_mm, decoded.y_mm) == (12.0, -13.0)
    assert abs(decoded.theta_rad - 0.12345) <= 0.5e-4 + 1e-12
    assert abs(decoded.pose_quality - 0.5) <= 0.5 / 255
    assert decoded.kick_target_mm == (11.0, 0.0)
    assert decoded.observations == (RobotObservation(1.0, 3.0, TEAM_OWN, False, 40.0, 50),)


def angle_diff(a: float, b: float) -> float:
    return abs(math.remainder(a - b, 2 * math.pi))


@pytest.mark.parametrize("theta", [
    math.pi, -math.pi, math.pi - 1e-6, -math.pi + 1e-6, math.pi - 3e-5, -math.pi + 3e-5,
    math.pi + 1e-3, -math.pi - 1e-3, 3 * math.pi - 0.2, -7.0, 2 * math.pi, 0.0, 1e6,
])
def test_angle_wrap(theta):
    decoded = decode(encode(dataclasses.replace(SAMPLE, theta_rad=theta))).theta_rad
    assert -math.pi <= decoded <= math.pi
    assert angle_diff(decoded, theta) <= 0.6e-4


def test_angle_near_pi_keeps_side():
    def through(theta: float) -> float:
        return decode(encode(dataclasses.replace(SAMPLE, theta_rad=theta))).theta_rad
    assert through(math.pi - 3e-4) > 3.14 and through(-math.pi + 3e-4) < -3.14
    assert through(math.pi + 1e-3) < -3.14 and through(-math.pi - 1e-3) > 3.14  # past +-pi
    assert through(math.pi) == math.pi and through(-math.pi) == -math.pi
    assert struct.unpack_from("<h", encode(dataclasses.replace(SAMPLE, theta_rad=math.pi)), 11)[0] == 31416
    assert decode(hand_built(theta=31416)).theta_rad == math.pi  # 3.1416 > pi is clamped
    assert decode(hand_built(theta=-31416)).theta_rad == -math.pi


def test_clamping_of_physical_values():
    message = dataclasses.replace(
        SAMPLE, x_mm=1e6, y_mm=-1e6, ball_vx_mmps=40_000.0, ball_vy_mmps=-1e9, pose_quality=1.7,
        ball_age_ms=10**7, kick_target_mm=(1e9, -1e9),
        observations=(RobotObservation(1e7, -1e7, TEAM_OPPONENT, std_mm=1e6, age_ms=10**8),))
    decoded = decode(encode(message))
    assert (decoded.x_mm, decoded.y_mm) == (32767.0, -32767.0)
    assert (decoded.ball_vx_mmps, decoded.ball_vy_mmps) == (32767.0, -32767.0)
    assert decoded.pose_quality == 1.0 and decoded.ball_age_ms == 0xFFFE
    assert decoded.kick_target_mm == (32767.0, -32767.0)
    assert decoded.observations[0] == RobotObservation(32767.0, -32767.0, TEAM_OPPONENT, False,
                                                       5100.0, 12750)
    assert decode(encode(dataclasses.replace(SAMPLE, pose_quality=-0.3))).pose_quality == 0.0


def test_encoder_refuses_more_than_128_bytes():
    too_many = dataclasses.replace(SAMPLE, observations=tuple(observation(i) for i in range(14)))
    with pytest.raises(TeamMessageError, match="131 bytes, at most 128"):
        encode(too_many)


@pytest.mark.parametrize("change", [
    {"player": 0}, {"player": 21}, {"team": 0}, {"team": 256}, {"timestamp_ms": -1},
    {"timestamp_ms": 2**32}, {"x_mm": math.nan}, {"theta_rad": math.inf},
    {"pose_quality": math.nan}, {"ball_vx_mmps": -math.inf}, {"ball_age_ms": -2},
    {"role": 256}, {"role": -1}, {"version": 1}, {"version": 3}, {"fallen": 1},
    {"player": 2.0}, {"x_mm": "1"}, {"soccer_symbol": 11}, {"soccer_symbol": -1},
    {"pass_target": 3}, {"pass_target": 21}, {"pass_target": True}, {"kick_target_mm": (1.0,)},
    {"kick_target_mm": (1.0, math.nan)}, {"kick_target_mm": 5.0},
    {"observations": (RobotObservation(0.0, 0.0, team=3),)},
    {"observations": (RobotObservation(0.0, 0.0, std_mm=-1.0),)},
    {"observations": (RobotObservation(0.0, 0.0, age_ms=-1),)},
    {"observations": (RobotObservation(math.nan, 0.0),)},
    {"observations": (RobotObservation(0.0, 0.0, fallen=None),)},
    {"observations": ((0.0, 0.0),)}, {"observations": None},
])
def test_encode_refuses_nonsense(change):
    with pytest.raises(TeamMessageError):
        encode(dataclasses.replace(SAMPLE, **change))


def test_encode_refuses_non_message():
    with pytest.raises(TeamMessageError):
        encode(b"hello")  # type: ignore[arg-type]


V1 = bytes.fromhex("01 2a 03 15cd5b07 24fa 9808 5c3d cc 1c0c 3efe 50fb 2300 e001 01 02")


@pytest.mark.parametrize("raw", [
    b"", b"\x02", hand_built()[:-1], hand_built() + b"\x00", hand_built() + bytes(200),
    hand_built()[:HEADER - 1], hand_built(count=2), hand_built(count=4), hand_built(count=255),
    V1, hand_built(version=1), hand_built(version=0), hand_built(version=3), hand_built(version=255),
    hand_built(team=0), hand_built(player=0), hand_built(player=21),
    hand_built(theta=31417), hand_built(theta=-31417), hand_built(x=-32768),
    hand_built(ball_vy=-32768), hand_built(kick_x=-32768), hand_built(flags=4),
    hand_built(flags=0x81), hand_built(ball_age=0xFFFF), hand_built(flags=1),
    hand_built(symbol=11), hand_built(symbol=255), hand_built(pass_target=3),
    hand_built(pass_target=21),
    hand_built(observations=({"x": 0, "y": 0, "std": 0, "age": 0, "info": 3},)),
    hand_built(observations=({"x": 0, "y": 0, "std": 0, "age": 0, "info": 8},)),
    hand_built(observations=({"x": -32768, "y": 0, "std": 0, "age": 0, "info": 0},)),
    hand_built(observations=({"x": 0, "y": -32768, "std": 0, "age": 0, "info": 0},)),
    hand_built(observations=[OBSERVATIONS[0]] * 14),  # 131 bytes
])
def test_decode_rejections(raw):
    with pytest.raises(TeamMessageError):
        decode(raw)


def test_version_1_is_rejected_with_a_hint():
    with pytest.raises(TeamMessageError, match="version 1 is no longer decoded"):
        decode(V1)


def test_decode_accepts_the_limits():
    assert decode(hand_built(ball_age=0xFFFF, ball_x=0, ball_y=0, ball_vx=0, ball_vy=0)).ball_age_ms == -1
    assert decode(hand_built(flags=1, kick_x=0, kick_y=0)).kick_target_mm is None
    assert decode(hand_built(symbol=10, pass_target=20)).pass_target == 20
    full = hand_built(observations=[OBSERVATIONS[1]] * 13)
    assert len(full) == 124 and len(decode(full).observations) == 13
    assert decode(bytearray(hand_built())) == decode(memoryview(hand_built())) == SAMPLE


def test_decode_non_bytes():
    for value in (None, "x" * 33, 33, [2] * 33):
        with pytest.raises(TeamMessageError):
            decode(value)  # type: ignore[arg-type]


def test_error_is_value_error():
    assert issubclass(TeamMessageError, ValueError)


def test_fuzz_only_team_message_error():
    rng = np.random.default_rng(7_1287)
    valid = hand_built()
    decoded = rejected = 0
    for case in range(10_000):
        kind = case % 5
        if kind == 0:  # random length, random bytes (up to oversize)
            raw = rng.integers(0, 256, int(rng.integers(0, 300)), dtype=np.uint8).tobytes()
        elif kind == 1:  # truncated / extended valid message
            cut = int(rng.integers(0, 200))
            raw = (valid + rng.integers(0, 256, 200, dtype=np.uint8).tobytes())[:cut]
        elif kind == 2:  # version 2, consistent length, random body
            count = int(rng.integers(0, MAX_OBSERVATIONS + 1))
            raw = b"\x02" + rng.integers(0, 256, HEADER - 2, dtype=np.uint8).tobytes() + bytes([count]) \
                + rng.integers(0, 256, ENTRY * count, dtype=np.uint8).tobytes()
        elif kind == 3:  # valid message with a few bytes changed
            buf = bytearray(valid)
            for _ in range(int(rng.integers(1, 4))):
                buf[int(rng.integers(0, len(buf)))] = int(rng.integers(0, 256))
            raw = bytes(buf)
        else:  # oversize: a valid start and more
            raw = valid + rng.integers(0, 256, int(rng.integers(75, 400)), dtype=np.uint8).tobytes()
        try:
            message = decode(raw)
        except TeamMessageError:
            rejected += 1
            continue
        decoded += 1
        assert decode(encode(message)) == message  # whatever decodes re-encodes
    assert decoded > 100 and rejected > 4000
