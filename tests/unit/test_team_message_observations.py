"""Robot observations in team messages: TeamMessageProvider fills them from the RobotMap
(freshest, nearest first, at most what fits 128 bytes, team relative to the sender) and
TeammateDataProvider decodes them into match team numbers, through encode/decode."""

from __future__ import annotations

import math

import pytest

from match_runtime.config import MatchConfig
from match_runtime.messages import Pose2D, TeamMessageDelivery
from robot_agent.framework import Inputs, Module, ModuleContext
from robot_agent.modules.cognition.team_message_provider import TeamMessageProvider
from robot_agent.modules.cognition.teammate_data_provider import TeammateDataProvider
from robot_agent.representations import (
    BallModel,
    BehaviourStatus,
    FallDownState,
    FrameInfo,
    GameState,
    ObservedRobot,
    ReceivedTeamMessages,
    RobotMap,
    RobotPose,
    TrackedRobot,
)
from teamcomm import team_message

CONFIG = MatchConfig(team_numbers=(17, 42), players=(5, 5))
SENDER = ModuleContext(team=2, player=3, config=CONFIG)  # GameController team number 42
RECEIVER = ModuleContext(team=2, player=1, config=CONFIG)
POSE = Pose2D(-1000.0, 0.0, 0.0)


def _run(module: Module, board: dict):
    return module.provide(Inputs(board, type(module).REQUIRES, "test"))


def _robot(x: float, y: float, team: int, age_ms: int = 0, std_mm: float = 100.0,
           fallen: bool = False) -> TrackedRobot:
    return TrackedRobot(position_field_mm=(x, y), velocity_field_mmps=(0.0, 0.0),
                        covariance_field_mm2=(std_mm ** 2, 0.0, std_mm ** 2), team=team,
                        fallen=fallen, age_ms=age_ms)


def _send(robots: tuple[TrackedRobot, ...]) -> bytes:
    board = {RobotPose: RobotPose(pose_field=POSE, quality=0.9), BallModel: BallModel(),
             RobotMap: RobotMap(robots=robots), GameState: GameState(state="playing"),
             FallDownState: FallDownState(), FrameInfo: FrameInfo(time_ms=5000),
             BehaviourStatus: BehaviourStatus(role="striker")}
    payload = _run(TeamMessageProvider.create(SENDER), board).payload
    assert payload is not None
    return payload


def test_observations_round_trip_with_match_team_numbers():
    robots = (_robot(500.0, 300.0, team=1, age_ms=120, std_mm=150.0, fallen=True),
              _robot(-2000.0, 1000.0, team=2, age_ms=40),
              _robot(0.0, -2500.0, team=0, age_ms=1000, std_mm=400.0))
    payload = _send(robots)
    wire = team_message.decode(payload).observations
    # Team codes relative to the sender (team 2): team 2 is its own, team 1 the opponent.
    assert [o.team for o in wire] == [team_message.TEAM_OWN, team_message.TEAM_OPPONENT,
                                      team_message.TEAM_UNKNOWN]
    delivery = TeamMessageDelivery(2, 3, 5000, 5100, payload)
    data = _run(TeammateDataProvider.create(RECEIVER),
                {ReceivedTeamMessages: ReceivedTeamMessages(messages=(delivery,)),
                 FrameInfo: FrameInfo(time_ms=5100)})
    (mate,) = data.teammates
    assert mate.player == 3 and mate.sent_ms == 5000
    assert mate.observations == (
        ObservedRobot(position_field_mm=(-2000.0, 1000.0), std_mm=100.0, age_ms=50, team=2),
        ObservedRobot(position_field_mm=(500.0, 300.0), std_mm=160.0, age_ms=100, team=1,
                      fallen=True),
        ObservedRobot(position_field_mm=(0.0, -2500.0), std_mm=400.0, age_ms=1000, team=0))


def test_freshest_then_nearest_first_and_at_most_what_fits():
    # 16 robots, all seen now, at growing distance from the sender (at x = -1000), and an
    # old one right beside it.
    robots = tuple(_robot(-1000.0 + 200.0 * (i + 1) * math.cos(i), 200.0 * (i + 1) * math.sin(i),
                          team=2) for i in reversed(range(16)))
    old = _robot(-1100.0, 0.0, team=1, age_ms=2000)
    payload = _send((old, *robots))
    assert len(payload) == team_message.message_size(team_message.MAX_OBSERVATIONS) <= 128
    wire = team_message.decode(payload).observations
    distances = [math.hypot(o.x_mm - POSE.x_mm, o.y_mm - POSE.y_mm) for o in wire]
    assert distances == pytest.approx([200.0 * (i + 1) for i in range(13)], abs=1.0)
    assert all(o.age_ms == 0 for o in wire)  # the old one did not fit


def test_an_empty_map_sends_no_observations():
    assert team_message.decode(_send(())).observations == ()
