"""GameController3 wire format: RoboCupGameControlData v18 and ReturnData v4."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from game_controller.wire import (
    CONTROL_SIZE, RETURN_SIZE, CompetitionPhase, ControlData, GamePhase, GameState, Penalty,
    ReturnData, RobotInfo, SetPlay, TeamInfo, WireError, decode_control_data,
    decode_return_data, encode_control_data, encode_return_data,
)

# Field table of RoboCupGameControlData v18 (offset, struct format), written from
# RoboCupGameControlData.h / spl-facts.md, independent of the module under test.
CONTROL_FIELDS = {
    "header": (0, "4s"), "version": (4, "B"), "packetNumber": (5, "B"),
    "playersPerTeam": (6, "B"), "competitionPhase": (7, "B"), "competitionType": (8, "B"),
    "gamePhase": (9, "B"), "state": (10, "B"), "setPlay": (11, "B"), "firstHalf": (12, "B"),
    "kickingTeam": (13, "B"), "secsRemaining": (14, "h"), "secondaryTime": (16, "h"),
}
TEAMS_OFFSET, TEAM_SIZE = 18, 50
TEAM_FIELDS = {
    "teamNumber": (0, "B"), "fieldPlayerColour": (1, "B"), "goalkeeperColour": (2, "B"),
    "goalkeeper": (3, "B"), "score": (4, "B"), "penaltyShot": (5, "B"),
    "singleShots": (6, "H"), "messageBudget": (8, "H"),
}
PLAYERS_OFFSET = 10  # inside TeamInfo; 20 x {u8 penalty, u8 secsTillUnpenalised}

RETURN_FIELDS = {
    "header": (0, "4s"), "version": (4, "B"), "playerNum": (5, "B"), "teamNum": (6, "B"),
    "fallen": (7, "B"), "pose0": (8, "f"), "pose1": (12, "f"), "pose2": (16, "f"),
    "ballAge": (20, "f"), "ball0": (24, "f"), "ball1": (28, "f"),
}


def put(buf: bytearray, offset: int, fmt: str, value) -> None:
    struct.pack_into("<" + fmt, buf, offset, value)


def hand_control(**fields) -> bytearray:
    """118 bytes built field by field at explicit offsets."""
    values = {
        "header": b"RGme", "version": 18, "packetNumber": 7, "playersPerTeam": 5,
        "competitionPhase": 1, "competitionType": 0, "gamePhase": 0, "state": 3,
        "setPlay": 4, "firstHalf": 1, "kickingTeam": 42, "secsRemaining": 543,
        "secondaryTime": -3,
    }
    values.update(fields)
    buf = bytearray(118)
    for name, (offset, fmt) in CONTROL_FIELDS.items():
        put(buf, offset, fmt, values[name])
    for index, (number, score, budget) in enumerate(((17, 2, 1187), (42, 1, 900))):
        base = TEAMS_OFFSET + index * TEAM_SIZE
        team = {"teamNumber": number, "fieldPlayerColour": index, "goalkeeperColour": 2 + index,
                "goalkeeper": 1, "score": score, "penaltyShot": 0, "singleShots": 0x0102,
                "messageBudget": budget}
        for name, (offset, fmt) in TEAM_FIELDS.items():
            put(buf, base + offset, fmt, team[name])
        for slot in range(20):
            penalty, secs = (0, 0) if slot < 5 else (14, 0)
            if index == 1 and slot == 2:
                penalty, secs = 2, 37  # player 3 of the second team: pushing, 37 s
            buf[base + PLAYERS_OFFSET + 2 * slot] = penalty
            buf[base + PLAYERS_OFFSET + 2 * slot + 1] = secs
    return buf


def hand_return(**fields) -> bytearray:
    values = {"header": b"RGrt", "version": 4, "playerNum": 3, "teamNum": 42, "fallen": 1,
              "pose0": 1500.0, "pose1": -250.5, "pose2": 0.5, "ballAge": -1.0,
              "ball0": 320.0, "ball1": -40.25}
    values.update(fields)
    buf = bytearray(32)
    for name, (offset, fmt) in RETURN_FIELDS.items():
        put(buf, offset, fmt, values[name])
    return buf


def sample_control() -> ControlData:
    players = tuple(RobotInfo(Penalty.NONE if n < 5 else Penalty.SUBSTITUTE) for n in range(20))
    second = list(players)
    second[2] = RobotInfo(Penalty.PLAYER_PUSHING, 37)
    return ControlData(
        packet_number=7, players_per_team=5, competition_phase=CompetitionPhase.PLAYOFF,
        competition_type=0, game_phase=GamePhase.NORMAL, state=GameState.PLAYING,
        set_play=SetPlay.KICK_IN, first_half=True, kicking_team=42, secs_remaining=543,
        secondary_time=-3,
        teams=(TeamInfo(17, 0, 2, 1, 2, 0, 0x0102, 1187, players),
               TeamInfo(42, 1, 3, 1, 1, 0, 0x0102, 900, tuple(second))),
    )


def sample_return() -> ReturnData:
    return ReturnData(player_num=3, team_num=42, fallen=True, pose=(1500.0, -250.5, 0.5),
                      ball_age_s=-1.0, ball=(320.0, -40.25))


# --------------------------------------------------------------------------- sizes, vectors
def test_sizes():
    assert CONTROL_SIZE == 118 and RETURN_SIZE == 32
    assert len(encode_control_data(sample_control())) == 118
    assert len(encode_return_data(sample_return())) == 32


def test_decode_hand_built_control_data():
    data = decode_control_data(bytes(hand_control()))
    assert data.packet_number == 7
    assert data.players_per_team == 5
    assert data.competition_phase is CompetitionPhase.PLAYOFF
    assert data.game_phase is GamePhase.NORMAL
    assert data.state is GameState.PLAYING
    assert data.set_play is SetPlay.KICK_IN
    assert data.first_half is True
    assert data.kicking_team == 42
    assert data.secs_remaining == 543 and data.secondary_time == -3
    first, second = data.teams
    assert (first.team_number, first.score, first.message_budget) == (17, 2, 1187)
    assert (second.team_number, second.score, second.message_budget) == (42, 1, 900)
    assert first.field_player_colour == 0 and second.goalkeeper_colour == 3
    assert first.single_shots == 0x0102
    assert len(first.players) == 20
    assert second.players[2] == RobotInfo(Penalty.PLAYER_PUSHING, 37)
    assert first.players[4].penalty is Penalty.NONE
    assert first.players[5].penalty is Penalty.SUBSTITUTE
    assert data == sample_control()


def test_encode_matches_hand_built_control_data():
    assert encode_control_data(sample_control()) == bytes(hand_control())


def test_control_literal_prefix():
    raw = encode_control_data(sample_control())
    assert raw[:18] == bytes.fromhex("52476d65 12 07 05 01 00 00 03 04 01 2a 1f02 fdff")


def test_decode_hand_built_return_data():
    data = decode_return_data(bytes(hand_return()))
    assert data == sample_return()
    assert encode_return_data(sample_return()) == bytes(hand_return())


def test_return_literal_bytes():
    raw = bytes.fromhex("52477274 04 03 2a 01" "0080bb44" "00807ac3" "0000003f"
                        "000080bf" "0000a043" "000021c2")
    assert decode_return_data(raw) == sample_return()


def test_round_trips():
    assert decode_control_data(encode_control_data(sample_control())) == sample_control()
    assert decode_return_data(encode_return_data(sample_return())) == sample_return()
    short = TeamInfo(team_number=5, players=(RobotInfo(Penalty.MANUAL, 3),))
    assert len(short.players) == 20
    data = ControlData(0, 1, CompetitionPhase.ROUND_ROBIN, 0, GamePhase.TIMEOUT,
                       GameState.INITIAL, SetPlay.NONE, False, 255, -5, 0, (short, short))
    assert decode_control_data(encode_control_data(data)) == data


# --------------------------------------------------------------------------- rejections
@pytest.mark.parametrize("length", [0, 1, 117, 119, 236])
def test_control_wrong_length(length):
    raw = (bytes(hand_control()) * 2)[:length]
    with pytest.raises(WireError):
        decode_control_data(raw)


@pytest.mark.parametrize("fields", [
    {"header": b"RGmf"}, {"header": b"RGrt"}, {"version": 17}, {"version": 19},
    {"state": 6}, {"state": 255}, {"gamePhase": 4}, {"setPlay": 6}, {"setPlay": 255},
    {"competitionPhase": 2}, {"firstHalf": 2}, {"playersPerTeam": 0}, {"playersPerTeam": 21},
])
def test_control_rejections(fields):
    with pytest.raises(WireError):
        decode_control_data(bytes(hand_control(**fields)))


def test_control_rejects_bad_penalty_and_goalkeeper():
    buf = hand_control()
    buf[TEAMS_OFFSET + PLAYERS_OFFSET] = 12  # no penalty 12 in GameController3
    with pytest.raises(WireError):
        decode_control_data(bytes(buf))
    buf = hand_control()
    buf[TEAMS_OFFSET + TEAM_SIZE + TEAM_FIELDS["goalkeeper"][0]] = 21
    with pytest.raises(WireError):
        decode_control_data(bytes(buf))


@pytest.mark.parametrize("length", [0, 4, 31, 33, 64])
def test_return_wrong_length(length):
    with pytest.raises(WireError):
        decode_return_data((bytes(hand_return()) * 2)[:length])


@pytest.mark.parametrize("fields", [
    {"header": b"RGme"}, {"version": 3}, {"version": 5}, {"fallen": 2}, {"fallen": 255},
    {"playerNum": 0}, {"playerNum": 21}, {"playerNum": 255},
    *[{name: value} for name in ("pose0", "pose1", "pose2", "ballAge", "ball0", "ball1")
      for value in (math.nan, math.inf, -math.inf)],
])
def test_return_rejections(fields):
    with pytest.raises(WireError):
        decode_return_data(bytes(hand_return(**fields)))


def test_return_rejects_signalling_nan_bits():
    buf = hand_return()
    buf[8:12] = bytes.fromhex("0100807f")  # float32 signalling NaN
    with pytest.raises(WireError):
        decode_return_data(bytes(buf))


def test_non_bytes_input_is_wire_error():
    for value in (None, "RGme", 118, [0] * 118):
        with pytest.raises(WireError):
            decode_control_data(value)  # type: ignore[arg-type]
        with pytest.raises(WireError):
            decode_return_data(value)  # type: ignore[arg-type]


def test_encoder_refuses_out_of_range():
    sample = sample_control()
    import dataclasses
    for change in ({"packet_number": 256}, {"players_per_team": 0}, {"kicking_team": -1},
                   {"secs_remaining": 40000}, {"state": 9}):
        with pytest.raises(WireError):
            encode_control_data(dataclasses.replace(sample, **change))
    ret = sample_return()
    for change in ({"player_num": 0}, {"player_num": 21}, {"pose": (math.nan, 0.0, 0.0)},
                   {"ball_age_s": math.inf}, {"ball": (1e39, 0.0)}, {"team_num": 256}):
        with pytest.raises(WireError):
            encode_return_data(dataclasses.replace(ret, **change))
    with pytest.raises(WireError):
        TeamInfo(team_number=1, players=(RobotInfo(),) * 21)


def test_wire_error_is_value_error():
    assert issubclass(WireError, ValueError)


# --------------------------------------------------------------------------- fuzz
def _fuzz_inputs(rng: np.random.Generator, valid: bytes, count: int):
    for case in range(count):
        kind = case % 4
        if kind == 0:  # random bytes of random length
            yield rng.integers(0, 256, size=int(rng.integers(0, 2 * len(valid) + 8)),
                               dtype=np.uint8).tobytes()
        elif kind == 1:  # truncated or extended valid packet
            cut = int(rng.integers(0, len(valid) + 8))
            yield (valid + rng.integers(0, 256, 8, dtype=np.uint8).tobytes())[:cut]
        elif kind == 2:  # valid packet with a few random bytes changed
            buf = bytearray(valid)
            for _ in range(int(rng.integers(1, 5))):
                buf[int(rng.integers(0, len(buf)))] = int(rng.integers(0, 256))
            yield bytes(buf)
        else:  # valid header and version, random body
            head = 5
            yield valid[:head] + rng.integers(0, 256, len(valid) - head, dtype=np.uint8).tobytes()


@pytest.mark.parametrize("decoder,valid", [
    (decode_control_data, bytes(hand_control())),
    (decode_return_data, bytes(hand_return())),
])
def test_fuzz_only_wire_error(decoder, valid):
    rng = np.random.default_rng(20240518)
    decoded = rejected = 0
    for raw in _fuzz_inputs(rng, valid, 10_000):
        try:
            decoder(raw)
            decoded += 1
        except WireError:
            rejected += 1
    assert decoded + rejected == 10_000
    assert rejected > 2500 and decoded > 0


# --------------------------------------------------------------------------- more vectors
def test_decode_hand_built_standby_timeout_shootout_and_no_kicking_team():
    data = decode_control_data(bytes(hand_control(state=5, kickingTeam=255, setPlay=0)))
    assert data.state is GameState.STANDBY and data.kicking_team == 255
    data = decode_control_data(bytes(hand_control(state=0, gamePhase=3, secondaryTime=300)))
    assert data.state is GameState.INITIAL and data.game_phase is GamePhase.TIMEOUT
    assert data.secondary_time == 300
    buf = hand_control(gamePhase=1, firstHalf=0, secsRemaining=-7)
    put(buf, TEAMS_OFFSET + TEAM_FIELDS["penaltyShot"][0], "B", 3)
    put(buf, TEAMS_OFFSET + TEAM_FIELDS["singleShots"][0], "H", 0b101)
    data = decode_control_data(bytes(buf))
    assert data.game_phase is GamePhase.PENALTY_SHOOT_OUT and data.first_half is False
    assert data.secs_remaining == -7
    assert data.teams[0].penalty_shot == 3 and data.teams[0].single_shots == 0b101


def test_message_budget_is_little_endian_u16():
    buf = hand_control()
    base = TEAMS_OFFSET + TEAM_FIELDS["messageBudget"][0]
    buf[base:base + 2] = bytes([0xB0, 0x04])  # 1200
    assert decode_control_data(bytes(buf)).teams[0].message_budget == 1200
    buf[base:base + 2] = bytes([0xFF, 0xFF])
    assert decode_control_data(bytes(buf)).teams[0].message_budget == 65535


@pytest.mark.parametrize("penalty", [p for p in Penalty])
def test_every_penalty_id_decodes(penalty):
    buf = hand_control()
    slot = TEAMS_OFFSET + TEAM_SIZE + PLAYERS_OFFSET + 2 * 6  # second team, player 7
    buf[slot], buf[slot + 1] = int(penalty), 255
    robot = decode_control_data(bytes(buf)).teams[1].players[6]
    assert robot == RobotInfo(penalty, 255)


@pytest.mark.parametrize("value", [12, 13, 16, 255])
def test_unknown_penalty_ids_are_rejected(value):
    buf = hand_control()
    buf[TEAMS_OFFSET + TEAM_SIZE + PLAYERS_OFFSET + 2 * 19] = value  # player 20 of team 2
    with pytest.raises(WireError):
        decode_control_data(bytes(buf))


def test_return_data_player_20_and_negative_values():
    data = decode_return_data(bytes(hand_return(playerNum=20, teamNum=255, fallen=0, pose0=-4500.0,
                                                ballAge=12.5)))
    assert data.player_num == 20 and data.team_num == 255 and data.fallen is False
    assert data.pose[0] == -4500.0 and data.ball_age_s == 12.5


def test_10000_truncated_or_extended_packets_are_all_rejected():
    rng = np.random.default_rng(7)
    for decoder, valid in ((decode_control_data, bytes(hand_control())),
                           (decode_return_data, bytes(hand_return()))):
        for _ in range(10_000):
            length = int(rng.integers(0, 2 * len(valid) + 2))
            if length == len(valid):
                length += 1
            raw = (valid * 3)[:length]
            with pytest.raises(WireError):
                decoder(raw)


def test_10000_random_packets_of_the_exact_size_never_raise_anything_else():
    rng = np.random.default_rng(11)
    for decoder, size, header in ((decode_control_data, 118, b"RGme\x12"), (decode_return_data, 32, b"RGrt\x04")):
        rejected = 0
        for index in range(10_000):
            raw = rng.integers(0, 256, size=size, dtype=np.uint8).tobytes()
            if index % 2:
                raw = header + raw[5:]  # good header, random body
            try:
                decoder(raw)
            except WireError:
                rejected += 1
        assert rejected >= 5_000  # every packet with a random header is rejected
