"""Helpers for the game-controller tests: inputs, facts and a toy world that applies the
game controller's placement requests (imported by the other test_gc_* modules)."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from game_controller.rules import GameControllerRules
from game_controller.wire import ControlData, decode_control_data
from match_runtime.config import MOTION_TICK_MS, MatchConfig
from match_runtime.field import FIELD
from match_runtime.messages import (
    BallOut, GcAnswer, GcInput, PlaceBall, Pose2D, RefereeFacts, ReturnPacket, RobotContact,
    RobotFact, TeleportRobot,
)

READY_MS, SET_MS = 2000, 1000
PLAYING_MS = READY_MS + SET_MS
CONFIG = MatchConfig(duration_s=30.0, ready_s=READY_MS / 1000, set_s=SET_MS / 1000,
                     players=(3, 4), team_numbers=(17, 42))


def tick_of(ms: int) -> int:
    return ms // MOTION_TICK_MS


def robot_fact(team: int, player: int, x: float, y: float, theta: float = 0.0,
               fallen: bool = False) -> RobotFact:
    return RobotFact(team, player, Pose2D(x, y, theta), fallen, not FIELD.is_inside_field(x, y),
                     FIELD.penalty_area_side(x, y))


def facts(goal: int = 0, ball_out: BallOut | None = None, ball: tuple[float, float] = (0.0, 0.0),
          robots: list[RobotFact] | None = None, contacts: list[RobotContact] | None = None,
          touch: tuple[int, int] | None = None,
          velocity: tuple[float, float] = (0.0, 0.0)) -> RefereeFacts:
    return RefereeFacts(ball_field_mm=ball, ball_velocity_mmps=velocity, last_touch=touch,
                        ball_out=ball_out, goal_for_team=goal, robots=robots or [],
                        robot_contacts=contacts or [])


def gc_input(tick: int, goal: int = 0, ball_out: BallOut | None = None,
             returns: list[ReturnPacket] | None = None, sent: list[int] | None = None,
             referee_facts: RefereeFacts | None = None) -> GcInput:
    return GcInput(tick=tick, sim_time_ms=tick * MOTION_TICK_MS,
                   facts=referee_facts or facts(goal, ball_out), return_packets=returns or [],
                   team_messages_sent=sent or [0, 0])


def run_until(rules: GameControllerRules, start_tick: int, end_tick: int, **kwargs) -> list[GcAnswer]:
    """Step ticks start_tick .. end_tick - 1; return the answers."""
    return [rules.step(gc_input(tick, **kwargs)) for tick in range(start_tick, end_tick)]


def packet(answer: GcAnswer) -> ControlData:
    assert answer.control_packet is not None
    return decode_control_data(answer.control_packet)


def write_profile(tmp_path: Path, name: str = "test", **values) -> Path:
    """A profile file that extends the custom one with ``values`` (nested dicts merge)."""
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps({"extends": "custom", "name": name, **values}))
    return path


@dataclass
class Robot:
    x: float
    y: float
    theta: float = 0.0
    fallen: bool = False


@dataclass
class ToyWorld:
    """Robots and ball as the tests set them; applies TeleportRobot and PlaceBall like the
    world does (a placement forgets the last touch). Robots do not move by themselves."""

    rules: GameControllerRules
    robots: dict[tuple[int, int], Robot] = field(default_factory=dict)
    ball: tuple[float, float] = (0.0, 0.0)
    velocity: tuple[float, float] = (0.0, 0.0)
    touch: tuple[int, int] | None = None
    contacts: dict[tuple[tuple[int, int], tuple[int, int]], int] = field(default_factory=dict)
    tick: int = 0
    answers: list[GcAnswer] = field(default_factory=list)
    placements: list[TeleportRobot | PlaceBall] = field(default_factory=list)
    sent: list[int] = field(default_factory=lambda: [0, 0])

    def add_default_robots(self) -> None:
        """Every robot legally on its own touchline, in the current own half."""
        for team, player in self.rules.config.robots():
            defend = self.rules.defend_sign(team)
            self.robots[(team, player)] = Robot(defend * (4500 - 700 * player), -3000.0, math.pi / 2)

    def facts(self, goal: int = 0, ball_out: BallOut | None = None) -> RefereeFacts:
        robots = [robot_fact(t, p, r.x, r.y, r.theta, r.fallen) for (t, p), r in sorted(self.robots.items())]
        contacts = [RobotContact(a, b, ms) for (a, b), ms in sorted(self.contacts.items())]
        return facts(goal, ball_out, self.ball, robots, contacts, self.touch, self.velocity)

    def step(self, count: int = 1, goal: int = 0, ball_out: BallOut | None = None) -> GcAnswer:
        answer = None
        for index in range(count):
            inp = GcInput(tick=self.tick, sim_time_ms=self.tick * MOTION_TICK_MS,
                          facts=self.facts(goal if index == 0 else 0, ball_out if index == 0 else None),
                          return_packets=[], team_messages_sent=list(self.sent))
            answer = self.rules.step(inp)
            self.answers.append(answer)
            self.apply(answer)
            self.tick += 1
            for pair in self.contacts:
                self.contacts[pair] += MOTION_TICK_MS
        assert answer is not None
        return answer

    def apply(self, answer: GcAnswer) -> None:
        for request in answer.requests:
            self.placements.append(request)
            if isinstance(request, PlaceBall):
                self.ball = (request.x_mm, request.y_mm)
                self.touch = None
            else:
                key = (request.team, request.player)
                pose = request.pose_field
                self.robots[key] = Robot(pose.x_mm, pose.y_mm, pose.theta_rad)

    def step_until(self, predicate, max_ticks: int = 100_000) -> GcAnswer:
        for _ in range(max_ticks):
            answer = self.step()
            if predicate(answer):
                return answer
        raise AssertionError("condition not reached")

    @property
    def now_ms(self) -> int:
        return self.tick * MOTION_TICK_MS


def test_toy_world_applies_requests():
    rules = GameControllerRules(CONFIG)
    world = ToyWorld(rules)
    world.add_default_robots()
    world.apply(GcAnswer(0, None, [PlaceBall(10.0, 20.0), TeleportRobot(1, 1, Pose2D(1.0, 2.0, 3.0))],
                         (0, 0), "ready"))
    assert world.ball == (10.0, 20.0)
    assert world.robots[(1, 1)] == Robot(1.0, 2.0, 3.0)
