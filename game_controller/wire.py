"""GameController3 wire format, byte for byte (``RoboCupGameControlData.h``).

* ``RoboCupGameControlData``, struct version 18, 118 bytes: the GameController's broadcast.
* ``RoboCupGameControlReturnData``, struct version 4, 32 bytes: a robot's status answer.

Both are little-endian and packed. Decoders are strict: any malformed input raises
``WireError`` (a ``ValueError``) and never any other exception type. Encoders validate
too, so whatever they produce decodes again.

Layout of the control data (offsets in bytes)::

    0  char[4] header "RGme"        11 u8 setPlay
    4  u8 version (18)              12 u8 firstHalf
    5  u8 packetNumber              13 u8 kickingTeam (team number, 255 none)
    6  u8 playersPerTeam            14 i16 secsRemaining
    7  u8 competitionPhase          16 i16 secondaryTime
    8  u8 competitionType           18 TeamInfo teams[2], 50 bytes each
    9  u8 gamePhase
    10 u8 state

    TeamInfo: u8 teamNumber, fieldPlayerColour, goalkeeperColour, goalkeeper, score,
    penaltyShot; u16 singleShots, messageBudget; RobotInfo players[20] of
    {u8 penalty, u8 secsTillUnpenalised}.

Layout of the return data: char[4] "RGrt", u8 version (4), u8 playerNum, u8 teamNum,
u8 fallen, float pose[3] (mm, mm, rad; field frame), float ballAge (s, -1 never seen),
float ball[2] (mm, robot frame).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from enum import IntEnum

CONTROL_HEADER = b"RGme"
CONTROL_VERSION = 18
CONTROL_SIZE = 118
RETURN_HEADER = b"RGrt"
RETURN_VERSION = 4
RETURN_SIZE = 32
MAX_NUM_PLAYERS = 20  # RobotInfo slots on the wire, whatever playersPerTeam is
KICKING_TEAM_NONE = 255
DATA_PORT = 3838
RETURN_PORT = 3939

_CONTROL_HEAD = struct.Struct("<4sBBBBBBBBBBhh")  # 18 bytes
_TEAM_HEAD = struct.Struct("<BBBBBBHH")  # 10 bytes
_ROBOT = struct.Struct("<BB")  # 2 bytes
_TEAM_SIZE = _TEAM_HEAD.size + MAX_NUM_PLAYERS * _ROBOT.size  # 50
_RETURN = struct.Struct("<4sBBBB3ff2f")  # 32 bytes
assert _CONTROL_HEAD.size + 2 * _TEAM_SIZE == CONTROL_SIZE
assert _RETURN.size == RETURN_SIZE


class WireError(ValueError):
    """Malformed or out-of-range GameController data."""


class GameState(IntEnum):
    INITIAL = 0
    READY = 1
    SET = 2
    PLAYING = 3
    FINISHED = 4
    STANDBY = 5


class GamePhase(IntEnum):
    NORMAL = 0
    PENALTY_SHOOT_OUT = 1
    OVERTIME = 2
    TIMEOUT = 3  # sent together with state INITIAL


class SetPlay(IntEnum):
    NONE = 0  # also during a kick-off
    GOAL_KICK = 1
    PUSHING_FREE_KICK = 2
    CORNER_KICK = 3
    KICK_IN = 4
    PENALTY_KICK = 5


class CompetitionPhase(IntEnum):
    ROUND_ROBIN = 0
    PLAYOFF = 1


class Penalty(IntEnum):
    NONE = 0
    ILLEGAL_BALL_CONTACT = 1
    PLAYER_PUSHING = 2
    ILLEGAL_MOTION_IN_SET = 3
    INACTIVE_PLAYER = 4
    ILLEGAL_POSITION = 5
    LEAVING_THE_FIELD = 6
    REQUEST_FOR_PICKUP = 7
    LOCAL_GAME_STUCK = 8
    ILLEGAL_POSITION_IN_SET = 9
    PLAYER_STANCE = 10
    ILLEGAL_MOTION_IN_STANDBY = 11
    SUBSTITUTE = 14
    MANUAL = 15


class TeamColour(IntEnum):
    """Jersey colours (not validated on the wire: a plain u8 there)."""

    BLUE = 0
    RED = 1
    YELLOW = 2
    BLACK = 3
    WHITE = 4
    GREEN = 5
    ORANGE = 6
    PURPLE = 7
    BROWN = 8
    GRAY = 9


@dataclass(frozen=True)
class RobotInfo:
    penalty: Penalty = Penalty.NONE
    secs_till_unpenalised: int = 0


def _default_players() -> tuple[RobotInfo, ...]:
    return (RobotInfo(),) * MAX_NUM_PLAYERS


@dataclass(frozen=True)
class TeamInfo:
    """One team's block. ``players`` always holds 20 entries (shorter input is padded
    with ``RobotInfo()``; index 0 is player 1)."""

    team_number: int
    field_player_colour: int = TeamColour.BLUE
    goalkeeper_colour: int = TeamColour.YELLOW
    goalkeeper: int = 1  # player number, 0 none
    score: int = 0
    penalty_shot: int = 0
    single_shots: int = 0
    message_budget: int = 0
    players: tuple[RobotInfo, ...] = field(default_factory=_default_players)

    def __post_init__(self) -> None:
        players = tuple(self.players)
        if len(players) > MAX_NUM_PLAYERS:
            raise WireError(f"players: {len(players)} entries, at most {MAX_NUM_PLAYERS}")
        players += (RobotInfo(),) * (MAX_NUM_PLAYERS - len(players))
        object.__setattr__(self, "players", players)


@dataclass(frozen=True)
class ControlData:
    """``RoboCupGameControlData`` without header and version (constants of the format)."""

    packet_number: int
    players_per_team: int
    competition_phase: CompetitionPhase
    competition_type: int
    game_phase: GamePhase
    state: GameState
    set_play: SetPlay
    first_half: bool
    kicking_team: int  # team number, KICKING_TEAM_NONE (255) none
    secs_remaining: int
    secondary_time: int
    teams: tuple[TeamInfo, TeamInfo]


@dataclass(frozen=True)
class ReturnData:
    """``RoboCupGameControlReturnData`` without header and version."""

    player_num: int
    team_num: int
    fallen: bool
    pose: tuple[float, float, float]  # mm, mm, rad; field frame
    ball_age_s: float  # -1 never seen
    ball: tuple[float, float]  # mm, robot frame


# --------------------------------------------------------------------------- helpers
def _enum(enum_type: type[IntEnum], value: object, name: str) -> IntEnum:
    try:
        return enum_type(value)
    except (ValueError, TypeError):
        raise WireError(f"{name}: {value!r} is not a valid {enum_type.__name__}") from None


def _int(value: object, low: int, high: int, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise WireError(f"{name}: {value!r} is not an integer")
    if not low <= value <= high:
        raise WireError(f"{name}: {value} is outside {low}..{high}")
    return int(value)


def _flag(value: object, name: str) -> int:
    if isinstance(value, bool):
        return int(value)
    return _int(value, 0, 1, name)


def _finite(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise WireError(f"{name}: {value!r} is not a number")
    number = float(value)
    if not math.isfinite(number):
        raise WireError(f"{name}: {number} is not finite")
    return number


def _float32(value: object, name: str) -> float:
    number = _finite(value, name)
    try:
        packed = struct.pack("<f", number)
    except (OverflowError, struct.error):
        raise WireError(f"{name}: {number} does not fit a float32") from None
    if not math.isfinite(struct.unpack("<f", packed)[0]):
        raise WireError(f"{name}: {number} does not fit a float32")
    return number


def _check_header(what: str, header: bytes, expected_header: bytes, version: int, expected_version: int) -> None:
    if header != expected_header:
        raise WireError(f"{what}: header {header!r}, expected {expected_header!r}")
    if version != expected_version:
        raise WireError(f"{what}: version {version}, expected {expected_version}")


def _exact(data: object, size: int, what: str) -> bytes:
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise WireError(f"{what}: expected bytes, got {type(data).__name__}")
    raw = bytes(data)
    if len(raw) != size:
        raise WireError(f"{what}: {len(raw)} bytes, expected {size}")
    return raw


# --------------------------------------------------------------------------- control data
def encode_control_data(data: ControlData) -> bytes:
    """Encode to the 118 GameController3 bytes; raises WireError on out-of-range fields."""
    if not isinstance(data, ControlData):
        raise WireError(f"expected ControlData, got {type(data).__name__}")
    if len(data.teams) != 2:
        raise WireError(f"teams: {len(data.teams)} entries, expected 2")
    out = bytearray(_CONTROL_HEAD.pack(
        CONTROL_HEADER, CONTROL_VERSION,
        _int(data.packet_number, 0, 255, "packet_number"),
        _int(data.players_per_team, 1, MAX_NUM_PLAYERS, "players_per_team"),
        _enum(CompetitionPhase, data.competition_phase, "competition_phase"),
        _int(data.competition_type, 0, 255, "competition_type"),
        _enum(GamePhase, data.game_phase, "game_phase"),
        _enum(GameState, data.state, "state"),
        _enum(SetPlay, data.set_play, "set_play"),
        _flag(data.first_half, "first_half"),
        _int(data.kicking_team, 0, 255, "kicking_team"),
        _int(data.secs_remaining, -32768, 32767, "secs_remaining"),
        _int(data.secondary_time, -32768, 32767, "secondary_time"),
    ))
    for index, team in enumerate(data.teams):
        if not isinstance(team, TeamInfo):
            raise WireError(f"teams[{index}]: expected TeamInfo, got {type(team).__name__}")
        name = f"teams[{index}]"
        out += _TEAM_HEAD.pack(
            _int(team.team_number, 0, 255, f"{name}.team_number"),
            _int(team.field_player_colour, 0, 255, f"{name}.field_player_colour"),
            _int(team.goalkeeper_colour, 0, 255, f"{name}.goalkeeper_colour"),
            _int(team.goalkeeper, 0, MAX_NUM_PLAYERS, f"{name}.goalkeeper"),
            _int(team.score, 0, 255, f"{name}.score"),
            _int(team.penalty_shot, 0, 255, f"{name}.penalty_shot"),
            _int(team.single_shots, 0, 65535, f"{name}.single_shots"),
            _int(team.message_budget, 0, 65535, f"{name}.message_budget"),
        )
        for number, robot in enumerate(team.players, start=1):
            if not isinstance(robot, RobotInfo):
                raise WireError(f"{name}.players[{number - 1}]: expected RobotInfo")
            out += _ROBOT.pack(
                _enum(Penalty, robot.penalty, f"{name}.player {number} penalty"),
                _int(robot.secs_till_unpenalised, 0, 255,
                     f"{name}.player {number} secs_till_unpenalised"),
            )
    return bytes(out)


def decode_control_data(data: bytes) -> ControlData:
    """Strictly decode 118 bytes of ``RoboCupGameControlData`` version 18."""
    raw = _exact(data, CONTROL_SIZE, "control data")
    (header, version, packet_number, players_per_team, competition_phase, competition_type,
     game_phase, state, set_play, first_half, kicking_team, secs_remaining,
     secondary_time) = _CONTROL_HEAD.unpack_from(raw, 0)
    _check_header("control data", header, CONTROL_HEADER, version, CONTROL_VERSION)
    _int(players_per_team, 1, MAX_NUM_PLAYERS, "playersPerTeam")
    _flag(first_half, "firstHalf")
    teams = []
    for index in range(2):
        offset = _CONTROL_HEAD.size + index * _TEAM_SIZE
        (team_number, field_colour, keeper_colour, goalkeeper, score, penalty_shot,
         single_shots, budget) = _TEAM_HEAD.unpack_from(raw, offset)
        _int(goalkeeper, 0, MAX_NUM_PLAYERS, f"teams[{index}].goalkeeper")
        players = []
        for slot in range(MAX_NUM_PLAYERS):
            penalty, secs = _ROBOT.unpack_from(raw, offset + _TEAM_HEAD.size + slot * _ROBOT.size)
            players.append(RobotInfo(
                _enum(Penalty, penalty, f"teams[{index}].player {slot + 1} penalty"), secs))
        teams.append(TeamInfo(team_number, field_colour, keeper_colour, goalkeeper, score,
                              penalty_shot, single_shots, budget, tuple(players)))
    return ControlData(
        packet_number=packet_number,
        players_per_team=players_per_team,
        competition_phase=_enum(CompetitionPhase, competition_phase, "competitionPhase"),
        competition_type=competition_type,
        game_phase=_enum(GamePhase, game_phase, "gamePhase"),
        state=_enum(GameState, state, "state"),
        set_play=_enum(SetPlay, set_play, "setPlay"),
        first_half=bool(first_half),
        kicking_team=kicking_team,
        secs_remaining=secs_remaining,
        secondary_time=secondary_time,
        teams=(teams[0], teams[1]),
    )


# --------------------------------------------------------------------------- return data
def encode_return_data(data: ReturnData) -> bytes:
    """Encode to the 32 GameController3 return bytes; raises WireError on bad fields."""
    if not isinstance(data, ReturnData):
        raise WireError(f"expected ReturnData, got {type(data).__name__}")
    if len(data.pose) != 3 or len(data.ball) != 2:
        raise WireError("pose needs 3 values and ball 2")
    pose = [_float32(value, f"pose[{i}]") for i, value in enumerate(data.pose)]
    ball = [_float32(value, f"ball[{i}]") for i, value in enumerate(data.ball)]
    return _RETURN.pack(
        RETURN_HEADER, RETURN_VERSION,
        _int(data.player_num, 1, MAX_NUM_PLAYERS, "player_num"),
        _int(data.team_num, 0, 255, "team_num"),
        _flag(data.fallen, "fallen"),
        *pose, _float32(data.ball_age_s, "ball_age_s"), *ball,
    )


def decode_return_data(data: bytes) -> ReturnData:
    """Strictly decode 32 bytes of ``RoboCupGameControlReturnData`` version 4."""
    raw = _exact(data, RETURN_SIZE, "return data")
    header, version, player_num, team_num, fallen, *floats = _RETURN.unpack(raw)
    _check_header("return data", header, RETURN_HEADER, version, RETURN_VERSION)
    _int(player_num, 1, MAX_NUM_PLAYERS, "playerNum")
    _flag(fallen, "fallen")
    names = ("pose[0]", "pose[1]", "pose[2]", "ballAge", "ball[0]", "ball[1]")
    for name, value in zip(names, floats, strict=True):
        _finite(value, name)
    return ReturnData(
        player_num=player_num,
        team_num=team_num,
        fallen=bool(fallen),
        pose=(floats[0], floats[1], floats[2]),
        ball_age_s=floats[3],
        ball=(floats[4], floats[5]),
    )
