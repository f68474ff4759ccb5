"""RobotStack: outputs per tick, determinism, dropped counts, and closed loops in a tiny
pure 2D world in which the robot, in Playing, walks to a ball 2 m away and touches it,
and kicks a ball into the opponent goal."""

from __future__ import annotations

import math

import pytest

from game_controller import wire
from match_runtime.config import COGNITION_EVERY_TICKS, MOTION_TICK_MS, MatchConfig
from match_runtime.field import FIELD, sideline_pose
from match_runtime.messages import (
    MotionOutput,
    Pose2D,
    RobotBeliefs,
    SceneRobot,
    SceneSnapshot,
    SensorFrame,
    TeamMessageDelivery,
    Vec3,
)
from robot_agent.framework import Inputs, Module, SchedulerError
from robot_agent.geometry import compose, to_local
from robot_agent.hardware.sensor_frames import merge_skipped_frames
from robot_agent.modules.cognition.behaviour_control import BehaviourControl
from robot_agent.representations import BehaviourStatus, MotionRequest, Odometry, RobotPose, Speed2D
from robot_agent.stack import COGNITION_MODULES, RobotStack, StackOutput

CONFIG = MatchConfig()
TOUCH_MM = 200.0  # robot centre to ball centre: foot tip (~100) + ball radius (50) + margin


def control_packet(state: wire.GameState, packet_number: int = 0) -> bytes:
    return wire.encode_control_data(wire.ControlData(
        packet_number=packet_number % 256, players_per_team=5,
        competition_phase=wire.CompetitionPhase.ROUND_ROBIN, competition_type=0,
        game_phase=wire.GamePhase.NORMAL, state=state, set_play=wire.SetPlay.NONE,
        first_half=True, kicking_team=1, secs_remaining=600, secondary_time=0,
        teams=(wire.TeamInfo(1, message_budget=1200), wire.TeamInfo(2, message_budget=1200))))


class TinyWorld:
    """A kinematic 2D world: integrates MotionOutput into the true pose, renders frames."""

    def __init__(self, pose: Pose2D, ball: tuple[float, float], state=wire.GameState.PLAYING,
                 translation_scale: float = 1.0, others: tuple[SceneRobot, ...] = ()) -> None:
        self.pose = pose
        self.ball = ball
        self.state = state
        self.translation_scale = translation_scale  # the body walks a bit unlike planned
        self.others = list(others)
        self.head_yaw = 0.0
        self.tick = 0

    def frame(self, extra_gc: tuple[bytes, ...] = (), team_messages=()) -> SensorFrame:
        cognition = self.tick % COGNITION_EVERY_TICKS == 0
        gc = [control_packet(self.state, self.tick // 50)] if self.tick % 50 == 0 else []
        snapshot = SceneSnapshot(own_pose_field=self.pose, head_yaw_rad=self.head_yaw,
                                 ball_field_mm=Vec3(self.ball[0], self.ball[1], 50.0),
                                 robots=self.others) if cognition else None
        return SensorFrame(tick=self.tick, sim_time_ms=self.tick * MOTION_TICK_MS,
                           cognition=cognition, fallen=False, team_messages=list(team_messages),
                           gc_packets=gc + list(extra_gc), snapshot=snapshot)

    def apply(self, motion: MotionOutput) -> None:
        d = motion.torso_delta_robot
        s = self.translation_scale
        self.pose = compose(self.pose, Pose2D(d.x_mm * s, d.y_mm * s, d.theta_rad))
        self.head_yaw = motion.head_yaw_rad
        self.tick += 1

    def ball_distance(self) -> float:
        return math.hypot(self.ball[0] - self.pose.x_mm, self.ball[1] - self.pose.y_mm)


def _run(stack: RobotStack, world: TinyWorld, ticks: int) -> list[StackOutput]:
    outputs = []
    for _ in range(ticks):
        out = stack.tick(world.frame())
        world.apply(out.motion)
        outputs.append(out)
    return outputs


def test_outputs_per_tick_and_cycle():
    stack = RobotStack(1, 2, seed=5, config=CONFIG)
    outputs = _run(stack, TinyWorld(sideline_pose(1, 2), (0.0, 0.0), wire.GameState.INITIAL), 60)
    assert all(isinstance(out.motion, MotionOutput) for out in outputs)
    assert [out.beliefs is not None for out in outputs] == [t % 3 == 0 for t in range(60)]
    assert outputs[0].gc_return is not None  # return data from the first cognition cycle
    returns = [t for t, out in enumerate(outputs) if out.gc_return is not None]
    assert returns == [0, 51]  # 2 Hz at most
    assert all(out.team_message is None for out in outputs)  # nothing to say in Initial
    beliefs = outputs[-3].beliefs
    assert beliefs.game_state == "initial" and beliefs.role is None
    assert beliefs.pose_field.x_mm == pytest.approx(sideline_pose(1, 2).x_mm, abs=100.0)
    assert outputs[-1].dropped == {"game_controller": 0, "team_message": 0}
    timings = stack.timings()
    assert set(timings["motion"]) == {"DortmundWalkProvider", "HeadJointRequestProvider",
                                      "MotionOutputProvider"}
    assert timings["cognition"]["SelfLocator"].runs == 20


def test_bad_inputs_are_counted_not_raised():
    stack = RobotStack(1, 2, seed=5, config=CONFIG)
    world = TinyWorld(sideline_pose(1, 2), (0.0, 0.0))
    bad_message = TeamMessageDelivery(1, 3, 0, 0, b"\x07nonsense")
    stack.tick(world.frame(extra_gc=(b"RGme-short",), team_messages=[bad_message]))
    world.apply(MotionOutput(Pose2D(0, 0, 0), None, 0.0))
    out = stack.tick(world.frame(extra_gc=(b"",)))  # buffered until the next cognition tick
    world.apply(out.motion)
    world.apply(stack.tick(world.frame()).motion)
    out = stack.tick(world.frame())
    assert out.dropped == {"game_controller": 2, "team_message": 1}


def test_same_frames_same_outputs():
    def run(seed: int) -> list[StackOutput]:
        world = TinyWorld(Pose2D(-2000.0, -1000.0, 0.5), (-500.0, 0.0),
                          others=(SceneRobot(2, 3, Pose2D(-1200.0, -500.0, 2.0), False),))
        stack = RobotStack(1, 2, seed=seed, config=CONFIG,
                           parameters={"SelfLocator": {"start_pose_field": [-2000.0, -1000.0, 0.5]}})
        return _run(stack, world, 300)

    first = run(11)
    assert first == run(11)
    assert [o.beliefs for o in first] != [o.beliefs for o in run(12)]


def test_cross_cycle_representations_start_at_defaults():
    stack = RobotStack(1, 2, seed=1, config=CONFIG)
    assert stack.representation(MotionRequest) == MotionRequest()
    assert stack.representation(Odometry) == Odometry()
    frame = TinyWorld(sideline_pose(1, 2), (0.0, 0.0)).frame()
    motion_only = SensorFrame(frame.tick, frame.sim_time_ms, False, False, [], [], None)
    assert stack.tick(motion_only).motion.torso_delta_robot == Pose2D(0.0, 0.0, 0.0)


def test_closed_loop_walks_to_a_ball_two_metres_away_and_kicks_it():
    start = sideline_pose(1, 2)  # (-3100, -3000), facing into the field
    ball = (start.x_mm + 1400.0, start.y_mm + 1400.0)  # 1.98 m away, 45 deg to the right
    world = TinyWorld(start, ball, translation_scale=1.04)  # the body walks 4 % further than planned
    stack = RobotStack(1, 2, seed=3, config=CONFIG)
    assert world.ball_distance() == pytest.approx(1980.0, abs=10.0)
    kicked_at_s = None
    for _ in range(round(30_000 / MOTION_TICK_MS)):
        out = stack.tick(world.frame())
        world.apply(out.motion)
        if out.motion.kick is not None:
            kicked_at_s = world.tick * MOTION_TICK_MS / 1000.0
            break
    assert kicked_at_s is not None, f"no kick: {world.ball_distance():.0f} mm left"
    assert kicked_at_s < 20.0
    x, y = to_local(world.pose, *world.ball)  # the ball before one foot
    assert 100.0 < x < TOUCH_MM and 20.0 < abs(y) < 120.0
    assert abs(out.motion.kick.direction_robot_rad) < 0.3  # towards the opponent goal


class KickWorld(TinyWorld):
    """TinyWorld in which a kick sets the ball rolling (constant deceleration) when the
    ball is in the reach box before the robot, as the kinematic world does."""

    REACH_X_MM = (100.0, 250.0)
    HALF_WIDTH_MM = 150.0
    DECEL_MMPS2 = 500.0

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.velocity = (0.0, 0.0)
        self.kicks = 0

    def apply(self, motion: MotionOutput) -> None:
        super().apply(motion)
        x, y = to_local(self.pose, *self.ball)
        if motion.kick is not None and self.REACH_X_MM[0] <= x <= self.REACH_X_MM[1] \
                and abs(y) <= self.HALF_WIDTH_MM:
            direction = self.pose.theta_rad + motion.kick.direction_robot_rad
            speed = motion.kick.speed_mmps
            self.velocity = (speed * math.cos(direction), speed * math.sin(direction))
            self.kicks += 1
        dt = MOTION_TICK_MS / 1000.0
        speed = math.hypot(*self.velocity)
        if speed > 0.0:
            scale = max(0.0, speed - self.DECEL_MMPS2 * dt) / speed
            self.velocity = (self.velocity[0] * scale, self.velocity[1] * scale)
            self.ball = (self.ball[0] + self.velocity[0] * dt, self.ball[1] + self.velocity[1] * dt)


def test_closed_loop_kicks_the_ball_into_the_opponent_goal():
    start = Pose2D(-3000.0, -1000.0, 0.0)
    world = KickWorld(start, (-1500.0, 0.0), translation_scale=1.04)
    stack = RobotStack(1, 2, seed=1, config=CONFIG,
                       parameters={"SelfLocator": {"start_pose_field": [-3000.0, -1000.0, 0.0]}})
    for _ in range(round(60_000 / MOTION_TICK_MS)):
        world.apply(stack.tick(world.frame()).motion)
        if world.ball[0] > FIELD.half_length_mm:
            break
    assert world.ball[0] > FIELD.half_length_mm, f"ball stopped at {world.ball}"
    assert abs(world.ball[1]) < FIELD.goal_inner_width_mm / 2  # between the posts
    assert 1 <= world.kicks <= 4  # kicked, not pushed


def test_merge_skipped_frames_keeps_every_packet_and_the_newest_snapshot():
    world = TinyWorld(Pose2D(0.0, 0.0, 0.0), (1000.0, 0.0))
    frames = []
    for _ in range(4):  # ticks 0..3: cognition on 0 and 3
        frames.append(world.frame(extra_gc=(bytes([world.tick]),)))
        world.tick += 1
    merged = merge_skipped_frames(frames[1:])
    assert merged.tick == 3 and merged.cognition and merged.snapshot == frames[3].snapshot
    assert merged.gc_packets == [bytes([1]), bytes([2]), bytes([3])]
    assert merge_skipped_frames(frames[:1]) is frames[0]


class SpinBehaviour(Module):
    """A replacement behaviour behind the same interfaces: always turns left."""

    REQUIRES = (RobotPose,)
    PROVIDES = (MotionRequest, BehaviourStatus)

    def provide(self, inputs: Inputs):
        return (MotionRequest(kind="walk_speed", speed_robot=Speed2D(0.0, 0.0, 1.0)),
                BehaviourStatus(role="spinner"))


def test_modules_are_replaced_behind_the_same_interfaces():
    modules = tuple(SpinBehaviour if cls is BehaviourControl else cls for cls in COGNITION_MODULES)
    stack = RobotStack(1, 2, seed=1, config=CONFIG, cognition_modules=modules,
                       parameters={"SpinBehaviour": {}})
    outputs = _run(stack, TinyWorld(sideline_pose(1, 2), (0.0, 0.0)), 200)  # 1 s preview
    assert sum(out.motion.torso_delta_robot.theta_rad for out in outputs[-50:]) > 0.1
    assert outputs[-2].beliefs.role == "spinner"
    without = tuple(cls for cls in COGNITION_MODULES if cls is not BehaviourControl)
    with pytest.raises(SchedulerError, match="requires BehaviourStatus"):
        RobotStack(1, 2, seed=1, config=CONFIG, cognition_modules=without)
