"""DortmundWalkProvider: the motion engine as a stack module in place of SimpleWalkProvider
(same interfaces), strict parameters, a closed kinematic loop walking to a ball, kicks
and the hardware fall flag."""

from __future__ import annotations

import math

import pytest

from match_runtime.config import COGNITION_EVERY_TICKS, MOTION_TICK_MS, MatchConfig
from match_runtime.messages import KickRequest, Pose2D, SceneSnapshot, SensorFrame, Vec3
from robot_agent.framework import Inputs, ModuleContext, ParameterError
from robot_agent.geometry import compose
from robot_agent.modules.motion.head_joint_request_provider import HeadJointRequestProvider
from robot_agent.modules.motion.motion_output_provider import MotionOutputProvider
from robot_agent.modules.motion.walk_provider import SimpleWalkProvider
from robot_agent.motion_engine import nao_model as nao
from robot_agent.motion_engine.provider import DortmundWalkProvider, MotionEngineState
from robot_agent.representations import (
    BallModel,
    FallDownState,
    MotionRequest,
    Odometry,
    Speed2D,
    WalkOutput,
)
from robot_agent.stack import RobotStack

CONTEXT = ModuleContext(team=1, player=2, config=MatchConfig())
MOTION = (DortmundWalkProvider, HeadJointRequestProvider, MotionOutputProvider)


@pytest.fixture(scope="module")
def provider_defaults():
    return DortmundWalkProvider.create(CONTEXT)


def _tick(module, request, fallen=False, ball=None):
    board = {MotionRequest: request, FallDownState: FallDownState(fallen=fallen),
             BallModel: BallModel() if ball is None else BallModel(position_robot_mm=ball,
                                                                   age_ms=0)}
    return module.provide(Inputs(board, DortmundWalkProvider.REQUIRES, "test"))


def test_same_interfaces_as_the_simple_walk():
    assert set(SimpleWalkProvider.PROVIDES) <= set(DortmundWalkProvider.PROVIDES)
    assert set(SimpleWalkProvider.REQUIRES) <= set(DortmundWalkProvider.REQUIRES)
    walk, odometry, state = _tick(DortmundWalkProvider.create(CONTEXT), MotionRequest())
    assert type(walk) is WalkOutput and type(odometry) is Odometry
    assert type(state) is MotionEngineState and len(state.joints_rad) == nao.NUM_JOINTS
    assert walk.standing and MotionEngineState().joints_rad == ()


def test_parameters_are_strict_and_name_the_key():
    with pytest.raises(ParameterError, match="unknown field `speed`"):
        DortmundWalkProvider.create(CONTEXT, {"speed": 1.0})
    with pytest.raises(ParameterError, match="walking.*unknown field `maxSpeed`"):
        DortmundWalkProvider.create(CONTEXT, {"walking": {"maxSpeed": 1.0}})
    module = DortmundWalkProvider.create(CONTEXT, {"walking": {"maxSpeedXForward": 0.25}})
    assert module.selector.walking.params.max_speed_x_forward == 0.25


def test_walk_speed_in_mm_per_second_and_odometry_in_mm():
    module = DortmundWalkProvider.create(CONTEXT)
    request = MotionRequest(kind="walk_speed", speed_robot=Speed2D(200.0, 0.0, 0.0))
    x = 0.0
    for _ in range(800):
        walk, odometry, _ = _tick(module, request)
        x += walk.torso_delta_robot.x_mm
    assert odometry.pose_odometry.x_mm == pytest.approx(x, abs=1e-6)
    assert walk.speed_robot.x_mmps == pytest.approx(200.0, rel=0.01)
    # 8 s at 200 mm/s; the first second (the preview) the plan is still standing.
    assert 0.2 * 7000 * 0.9 < x < 0.2 * 8000
    assert not walk.standing


def test_a_kick_request_stops_then_kicks_once_towards_the_direction():
    module = DortmundWalkProvider.create(CONTEXT)
    walking = MotionRequest(kind="walk_speed", speed_robot=Speed2D(200.0, 0.0, 0.0))
    for _ in range(300):
        _tick(module, walking)
    kick = MotionRequest(kind="kick", kick=KickRequest(0.2, 3000.0))
    kicks, moved_after = [], 0.0
    for _ in range(700):
        walk, _, state = _tick(module, kick, ball=(150.0, 50.0))
        if walk.kick is not None:
            kicks.append(walk.kick)
        elif kicks:
            moved_after += abs(walk.torso_delta_robot.x_mm)
    assert len(kicks) == 1
    assert kicks[0].direction_robot_rad == pytest.approx(0.2, abs=1e-6)
    assert kicks[0].speed_mmps == 3000.0
    assert moved_after < 1e-6


def test_the_hardware_fall_flag_stops_the_body():
    module = DortmundWalkProvider.create(CONTEXT)
    request = MotionRequest(kind="walk_speed", speed_robot=Speed2D(200.0, 0.0, 0.0))
    for _ in range(300):
        _tick(module, request)
    for _ in range(50):
        walk, _, state = _tick(module, request, fallen=True)
        assert walk.torso_delta_robot == Pose2D(0.0, 0.0, 0.0) and state.fallen


class _KinematicWorld:
    """The robot's body moved by the planned torso displacement; a ball to reach."""

    def __init__(self, pose: Pose2D, ball: tuple[float, float]) -> None:
        self.pose, self.ball, self.tick = pose, ball, 0

    def frame(self) -> SensorFrame:
        cognition = self.tick % COGNITION_EVERY_TICKS == 0
        snapshot = SceneSnapshot(own_pose_field=self.pose, head_yaw_rad=0.0,
                                 ball_field_mm=Vec3(self.ball[0], self.ball[1], 50.0),
                                 robots=[]) if cognition else None
        return SensorFrame(tick=self.tick, sim_time_ms=self.tick * MOTION_TICK_MS,
                           cognition=cognition, fallen=False, team_messages=[],
                           gc_packets=[], snapshot=snapshot)

    def apply(self, motion) -> None:
        self.pose = compose(self.pose, motion.torso_delta_robot)
        self.tick += 1

    def ball_distance(self) -> float:
        return math.hypot(self.ball[0] - self.pose.x_mm, self.ball[1] - self.pose.y_mm)


def test_in_the_stack_the_robot_walks_the_kinematic_body_like_the_simple_walk():
    """The stack with this module in place of SimpleWalkProvider runs, and the planned
    motion drives a kinematic body straight as requested by a constant behaviour."""
    stack = RobotStack(1, 2, seed=3, config=MatchConfig(), motion_modules=MOTION)
    assert stack.motion.order[0] == "DortmundWalkProvider"
    world = _KinematicWorld(Pose2D(0.0, 0.0, 0.0), (5000.0, 0.0))
    for _ in range(300):
        out = stack.tick(world.frame())
        world.apply(out.motion)
    state = stack.representation(MotionEngineState)
    assert state is not None and len(state.joints_rad) == nao.NUM_JOINTS
    odometry = stack.representation(Odometry).pose_odometry
    assert world.pose.x_mm == pytest.approx(odometry.x_mm, abs=1e-6)
    assert world.pose.y_mm == pytest.approx(odometry.y_mm, abs=1e-6)
