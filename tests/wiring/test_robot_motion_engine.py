"""The robot stack with the Dortmund motion engine against the world's physics: frames
built from PhysicsWorld as the world server builds them, the stack's MotionOutput
commanded back. In Playing the robot walks to a ball and kicks it (the kinematic world
applies the engine's kick event); on the articulated Nao (slow) it walks without falling,
and a Nao laid down plays the stand-up special action for how it lies."""

from __future__ import annotations

import math

import pytest

from game_controller import wire
from match_runtime.config import COGNITION_EVERY_TICKS, MOTION_TICK_MS, MatchConfig
from match_runtime.field import FIELD
from match_runtime.messages import MotionOutput, Pose2D, SceneSnapshot, SensorFrame
from robot_agent.representations import MotionEngineState
from robot_agent.stack import RobotStack
from world_sim.physics import PhysicsParams, PhysicsWorld

TEAM, PLAYER = 1, 2  # team 1 attacks +x


def _playing_packet(number: int) -> bytes:
    return wire.encode_control_data(wire.ControlData(
        packet_number=number % 256, players_per_team=5,
        competition_phase=wire.CompetitionPhase.ROUND_ROBIN, competition_type=0,
        game_phase=wire.GamePhase.NORMAL, state=wire.GameState.PLAYING, set_play=wire.SetPlay.NONE,
        first_half=True, kicking_team=1, secs_remaining=600, secondary_time=0,
        teams=(wire.TeamInfo(1, message_budget=1200), wire.TeamInfo(2, message_budget=1200))))


class Loop:
    """One robot stack closed over a PhysicsWorld, one 10 ms tick per ``step``."""

    def __init__(self, physics: str, start: Pose2D, ball: tuple[float, float]) -> None:
        config = MatchConfig(players=(5, 5), physics=physics)
        params = PhysicsParams(fidelity=physics, substep_s=0.002) if physics == "dynamic" \
            else PhysicsParams()
        self.world = PhysicsWorld([(TEAM, PLAYER)], params, seed=1)
        self.world.set_robot_pose(TEAM, PLAYER, start)
        self.world.set_ball(*ball)
        self.stack = RobotStack(TEAM, PLAYER, seed=1, config=config, parameters={
            "SelfLocator": {"start_pose_field": [start.x_mm, start.y_mm, start.theta_rad]}})
        self.tick = 0
        self.kicks: list[int] = []  # ticks on which the world applied a kick
        self.last: MotionOutput | None = None

    def frame(self) -> SensorFrame:
        cognition = self.tick % COGNITION_EVERY_TICKS == 0
        snapshot = None
        if cognition:
            snapshot = SceneSnapshot(
                own_pose_field=self.world.robot_pose(TEAM, PLAYER),
                head_yaw_rad=self.last.head_yaw_rad if self.last is not None else 0.0,
                ball_field_mm=self.world.ball_position_mm(), robots=[])
        gc = [_playing_packet(self.tick // 50)] if self.tick % 50 == 0 else []
        readings = self.world.sensors(TEAM, PLAYER)
        return SensorFrame(self.tick, self.tick * MOTION_TICK_MS, cognition,
                           self.world.is_fallen(TEAM, PLAYER), [], gc, snapshot,
                           **readings.frame_fields())

    def step(self) -> MotionOutput:
        out = self.stack.tick(self.frame())
        self.last = out.motion
        self.world.command_motion(TEAM, PLAYER, out.motion)
        contacts = self.world.step(MOTION_TICK_MS / 1000.0)
        if (TEAM, PLAYER) in contacts.kicks:
            self.kicks.append(self.tick)
        self.tick += 1
        return out.motion

    def ball(self) -> tuple[float, float]:
        b = self.world.ball_position_mm()
        return (b.x, b.y)

    def ball_distance_mm(self) -> float:
        pose, (bx, by) = self.world.robot_pose(TEAM, PLAYER), self.ball()
        return math.hypot(bx - pose.x_mm, by - pose.y_mm)


def test_kinematic_robot_walks_to_the_ball_and_kicks_it_towards_the_goal():
    start = Pose2D(-2500.0, -800.0, 0.3)
    loop = Loop("kinematic", start, (-1200.0, 0.0))
    engine_kicked = False
    while loop.tick < round(20_000 / MOTION_TICK_MS) and not loop.kicks:
        motion = loop.step()
        engine_kicked |= loop.stack.representation(MotionEngineState).motion == "kick"
        assert motion.joint_targets_rad is not None and len(motion.joint_targets_rad) == 24
    assert loop.kicks, f"no kick in 20 s, ball {loop.ball_distance_mm():.0f} mm away"
    assert engine_kicked  # the engine's kick motion, not a kick while walking
    pose = loop.world.robot_pose(TEAM, PLAYER)
    assert math.hypot(pose.x_mm - start.x_mm, pose.y_mm - start.y_mm) > 1000.0  # it walked
    ball_before = loop.ball()
    for _ in range(100):
        loop.step()
    bx, by = loop.ball()
    assert bx - ball_before[0] > 500.0  # rolling towards the opponent goal (+x) ...
    heading = math.atan2(by - ball_before[1], bx - ball_before[0])
    goal = math.atan2(-ball_before[1], FIELD.half_length_mm - ball_before[0])
    assert abs(heading - goal) < 0.35  # ... roughly at its centre


@pytest.mark.slow
def test_articulated_robot_walks_to_the_ball_and_kicks_it_without_falling():
    start = Pose2D(-2000.0, 0.0, 0.0)
    loop = Loop("dynamic", start, (-1000.0, 0.0))
    falls, closest_mm = 0, math.inf
    for _ in range(round(12_000 / MOTION_TICK_MS)):
        loop.step()
        falls += loop.stack.representation(MotionEngineState).motion == "fallen"
        closest_mm = min(closest_mm, loop.ball_distance_mm())
    assert falls == 0
    assert closest_mm < 400.0, f"never closer than {closest_mm:.0f} mm to the ball"
    bx, by = loop.ball()
    assert math.hypot(bx + 1000.0, by) > 300.0, "the ball was not kicked"


@pytest.mark.slow
@pytest.mark.parametrize("face_down, action", [(True, "stand_up_front"), (False, "stand_up_back")])
def test_articulated_robot_laid_down_plays_the_stand_up_for_how_it_lies(face_down, action):
    """The selection only: whether the Nao gets up is the stand-up's tuning in DART."""
    loop = Loop("dynamic", Pose2D(-2000.0, 0.0, 0.0), (2000.0, 2000.0))
    for _ in range(50):
        loop.step()
    loop.world.lay_robot_down(TEAM, PLAYER, Pose2D(-2000.0, 0.0, 0.0), face_down=face_down)
    played = []
    for _ in range(round(3_000 / MOTION_TICK_MS)):
        loop.step()
        state = loop.stack.representation(MotionEngineState)
        if state.special_action:
            played.append(state.special_action)
    assert played and set(played) == {action}
