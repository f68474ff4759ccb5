"""GameStateProvider, TeammateDataProvider, TeamMessageProvider and GcReturnProvider:
decoding (bad input counted and ignored), budget-aware sending, the 2 Hz return data."""

from __future__ import annotations

import math

import pytest

from game_controller import wire
from match_runtime.config import MatchConfig
from match_runtime.messages import Pose2D, TeamMessageDelivery
from robot_agent.framework import Inputs, Module, ModuleContext
from robot_agent.modules.cognition.game_state_provider import GameStateProvider
from robot_agent.modules.cognition.gc_return_provider import GcReturnProvider
from robot_agent.modules.cognition.team_message_provider import TeamMessageProvider
from robot_agent.modules.cognition.teammate_data_provider import TeammateDataProvider
from robot_agent.representations import (
    BallModel,
    BehaviourStatus,
    FallDownState,
    FrameInfo,
    GameControllerPackets,
    GameState,
    ReceivedTeamMessages,
    RobotMap,
    RobotPose,
)
from teamcomm import team_message

CONFIG = MatchConfig(team_numbers=(17, 42), players=(5, 5))
CONTEXT = ModuleContext(team=2, player=3, config=CONFIG)  # GameController team number 42


def _run(module: Module, board: dict):
    return module.provide(Inputs(board, type(module).REQUIRES, "test"))


def control_packet(state=wire.GameState.PLAYING, kicking=42, numbers=(17, 42), penalty=0,
                   budget=1200, score=(1, 2)) -> bytes:
    players = [wire.RobotInfo()] * 20
    players[2] = wire.RobotInfo(wire.Penalty(penalty), 30 if penalty else 0)
    teams = (wire.TeamInfo(numbers[0], score=score[0], message_budget=budget),
             wire.TeamInfo(numbers[1], score=score[1], message_budget=budget, players=tuple(players)))
    return wire.encode_control_data(wire.ControlData(
        packet_number=1, players_per_team=5, competition_phase=wire.CompetitionPhase.ROUND_ROBIN,
        competition_type=0, game_phase=wire.GamePhase.NORMAL, state=state,
        set_play=wire.SetPlay.NONE, first_half=True, kicking_team=kicking, secs_remaining=500,
        secondary_time=0, teams=teams))


# --------------------------------------------------------------------------- game state
def test_game_state_from_the_packet_for_this_robot():
    module = GameStateProvider.create(CONTEXT)
    state = _run(module, {GameControllerPackets: GameControllerPackets(packets=(
        control_packet(penalty=wire.Penalty.PLAYER_PUSHING),)), FrameInfo: FrameInfo(tick=3, time_ms=30)})
    assert state.state == "playing" and state.kicking_team == 2 and state.own_team_index == 1
    assert (state.own_score, state.opponent_score) == (2, 1)
    assert state.penalized and state.penalty == 2 and state.secs_till_unpenalised == 30
    assert state.message_budget == 1200 and state.secs_remaining == 500 and state.last_packet_ms == 30
    opponent_kicks = _run(module, {GameControllerPackets: GameControllerPackets(packets=(
        control_packet(kicking=17, state=wire.GameState.READY),)), FrameInfo: FrameInfo()})
    assert opponent_kicks.kicking_team == 1 and opponent_kicks.state == "ready"


def test_bad_and_foreign_packets_are_counted_or_ignored():
    module = GameStateProvider.create(CONTEXT)
    good = control_packet(state=wire.GameState.SET)
    broken = b"RGme" + bytes(10)
    wrong_header = b"XXXX" + good[4:]
    foreign = control_packet(state=wire.GameState.FINISHED, numbers=(3, 4))
    state = _run(module, {GameControllerPackets: GameControllerPackets(
        packets=(good, broken, wrong_header, foreign)), FrameInfo: FrameInfo()})
    assert state.state == "set" and state.dropped_packets == 2 and state.packets_received == 1
    state = _run(module, {GameControllerPackets: GameControllerPackets(packets=(b"",)),
                          FrameInfo: FrameInfo()})
    assert state.state == "set" and state.dropped_packets == 3


# --------------------------------------------------------------------------- team messages
def _delivery(message: team_message.TeamMessage | bytes, arrival_ms: int = 100) -> TeamMessageDelivery:
    payload = message if isinstance(message, bytes) else team_message.encode(message)
    return TeamMessageDelivery(2, 1, arrival_ms - 10, arrival_ms, payload)


def _message(player=1, timestamp_ms=90, team=42, **fields) -> team_message.TeamMessage:
    return team_message.TeamMessage(team=team, player=player, timestamp_ms=timestamp_ms, x_mm=-1000.0,
                                    y_mm=200.0, theta_rad=0.5, pose_quality=0.8, **fields)


def test_teammate_data_decodes_counts_bad_and_keeps_the_latest():
    module = TeammateDataProvider.create(CONTEXT)
    deliveries = (_delivery(_message(player=1, ball_x_mm=500.0, ball_age_ms=200)),
                  _delivery(_message(player=4, timestamp_ms=50)),
                  _delivery(_message(player=4, timestamp_ms=40)),  # older, arrives late
                  _delivery(_message(player=3)),  # this robot itself
                  _delivery(_message(player=2, team=17)),  # the other team
                  _delivery(b"\x01garbage"), _delivery(b""))
    data = _run(module, {ReceivedTeamMessages: ReceivedTeamMessages(messages=deliveries),
                         FrameInfo: FrameInfo(time_ms=100)})
    assert [mate.player for mate in data.teammates] == [1, 4]
    first = data.teammates[0]
    assert first.ball_field_mm == (500.0, 0.0) and first.ball_age_ms == 200
    assert first.pose_field == Pose2D(-1000.0, 200.0, pytest.approx(0.5, abs=1e-4))
    assert data.teammates[1].sent_ms == 50 and data.teammates[1].ball_field_mm is None
    assert data.dropped_messages == 2
    later = _run(module, {ReceivedTeamMessages: ReceivedTeamMessages(), FrameInfo: FrameInfo(time_ms=20_000)})
    assert later.teammates == () and later.dropped_messages == 2  # forgotten after silence


def _sender_board(time_ms: int, ball: BallModel, state: str = "playing", budget: int = 1200,
                  secs_remaining: int = 600, symbol=team_message.SoccerSymbol.POSITIONING,
                  role: str = "striker") -> dict:
    return {RobotPose: RobotPose(pose_field=Pose2D(-1000.0, 0.0, 0.0), quality=0.9), BallModel: ball,
            RobotMap: RobotMap(), FallDownState: FallDownState(), FrameInfo: FrameInfo(time_ms=time_ms),
            GameState: GameState(state=state, message_budget=budget, packets_received=1,
                                 secs_remaining=secs_remaining),
            BehaviourStatus: BehaviourStatus(role=role, soccer_symbol=int(symbol),
                                             kick_target_field_mm=(4500.0, 0.0))}


def _ball_at(x: float, age_ms: int = 0) -> BallModel:
    return BallModel(position_field_mm=(x, 0.0), position_robot_mm=(x + 1000.0, 0.0), age_ms=age_ms)


def test_team_messages_stay_within_the_robots_share_of_the_budget():
    module = TeamMessageProvider.create(CONTEXT)
    sent = []
    for cycle in range(0, 60_000 // 30):  # one sim minute, the ball jumping around every cycle
        now = cycle * 30
        out = _run(module, _sender_board(now, _ball_at(1000.0 * math.sin(cycle))))
        if out.payload is not None:
            sent.append(now)
            decoded = team_message.decode(out.payload)
            assert decoded.team == 42 and decoded.player == 3 and decoded.role == 2
            assert decoded.soccer_symbol == team_message.SoccerSymbol.POSITIONING
            assert decoded.kick_target_mm == (4500.0, 0.0)
    share_per_minute = 60.0 * 0.85 / 5  # 0.85 message/s for a team of 5
    assert share_per_minute <= len(sent) <= share_per_minute + 2  # + the bucket capacity
    assert min(b - a for a, b in zip(sent, sent[1:])) >= 1000  # min_interval_ms


def test_team_messages_heartbeat_and_events():
    module = TeamMessageProvider.create(CONTEXT)
    quiet = [now for now in range(0, 60_000, 30)
             if _run(module, _sender_board(now, _ball_at(0.0))).payload is not None]
    gaps = [b - a for a, b in zip(quiet, quiet[1:])]
    heartbeat_ms = 1.5 * 5 / 0.85 * 1000  # 1.5 x this robot's share interval
    assert gaps and all(heartbeat_ms <= gap < heartbeat_ms + 30 for gap in gaps)
    module = TeamMessageProvider.create(CONTEXT)
    _run(module, _sender_board(0, _ball_at(0.0)))
    assert _run(module, _sender_board(3000, _ball_at(100.0))).payload is None  # small change
    assert _run(module, _sender_board(3030, _ball_at(1000.0))).payload is not None  # big change


def test_a_role_change_and_starting_to_play_the_ball_are_worth_a_message():
    module = TeamMessageProvider.create(CONTEXT)  # a share of 0.17 message/s, 2 in the bucket
    _run(module, _sender_board(0, _ball_at(0.0)))
    assert _run(module, _sender_board(1500, _ball_at(0.0))).payload is None  # nothing new
    assert _run(module, _sender_board(1530, _ball_at(0.0), role="supporter")).payload is not None
    going = team_message.SoccerSymbol.GOING_TO_BALL
    assert _run(module, _sender_board(7500, _ball_at(0.0), role="supporter")).payload is None
    assert _run(module, _sender_board(7530, _ball_at(0.0), role="supporter", symbol=going)).payload
    kicking = team_message.SoccerSymbol.KICKING  # still playing the ball: nothing new
    assert _run(module, _sender_board(14000, _ball_at(0.0), role="supporter", symbol=kicking)).payload is None


def test_a_robot_unsure_of_its_half_sends_a_low_pose_quality():
    module = TeamMessageProvider.create(CONTEXT)
    sure = RobotPose(pose_field=Pose2D(0.0, 0.0, 0.0), quality=0.9, symmetry_confidence=0.1)
    assert module.sent_quality(sure) == pytest.approx(0.9)  # confirmed once, long ago
    unsure = RobotPose(pose_field=Pose2D(0.0, 0.0, 0.0), quality=0.9, symmetry_confidence=0.0)
    assert module.sent_quality(unsure) == pytest.approx(0.27)  # below the team ball's 0.3
    board = _sender_board(0, _ball_at(0.0))
    board[RobotPose] = unsure
    payload = _run(module, board).payload
    assert team_message.decode(payload).pose_quality == pytest.approx(0.27, abs=0.005)


def test_the_rate_follows_the_budget_left_over_the_game_time_left():
    module = TeamMessageProvider.create(CONTEXT)
    plenty = GameState(state="playing", message_budget=1100, secs_remaining=500, packets_received=1)
    assert module.rate_for(plenty) == pytest.approx(0.85 / 5 / 1000)  # the nominal share
    # second half, 100 messages for 300 s: 0.9 * 100 / 300 = 0.3 per s for the team
    short = GameState(state="playing", message_budget=100, secs_remaining=300, first_half=False,
                      packets_received=1)
    assert module.rate_for(short) == pytest.approx(0.3 / 5 / 1000)
    sent = sum(1 for now in range(0, 300_000, 30)
               if _run(module, _sender_board(now, _ball_at(1000.0 * math.sin(now)), budget=100,
                                             secs_remaining=300)).payload is not None)
    assert sent <= 100 / 5 + 2  # this robot's fifth of what is left, with the bucket's capacity
    unknown = GameState(state="playing")  # no packet yet: the nominal share
    assert module.rate_for(unknown) == pytest.approx(0.85 / 5 / 1000)


def test_no_team_messages_outside_play_states_or_near_the_budget_end():
    for state, budget in (("initial", 1000), ("finished", 1000), ("playing", 5)):
        module = TeamMessageProvider.create(CONTEXT)
        assert all(_run(module, _sender_board(now, _ball_at(0.0), state, budget)).payload is None
                   for now in range(0, 20_000, 30))


# --------------------------------------------------------------------------- return data
def test_gc_return_data_at_most_twice_a_second():
    module = GcReturnProvider.create(CONTEXT)
    times = []
    for now in range(0, 5000, 30):
        out = _run(module, {RobotPose: RobotPose(pose_field=Pose2D(-1000.0, 500.0, 1.0)),
                            BallModel: _ball_at(200.0, age_ms=300), FallDownState: FallDownState(),
                            FrameInfo: FrameInfo(time_ms=now)})
        if out.payload is not None:
            times.append(now)
            data = wire.decode_return_data(out.payload)
    assert min(b - a for a, b in zip(times, times[1:])) >= 500 and len(times) == 10
    assert (data.player_num, data.team_num, data.fallen) == (3, 42, False)
    assert data.pose == pytest.approx((-1000.0, 500.0, 1.0), abs=1e-3)
    assert data.ball_age_s == pytest.approx(0.3) and data.ball == pytest.approx((1200.0, 0.0))
