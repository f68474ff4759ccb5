"""RobotStack with ``perception="vision"``: the hardware layer renders camera images from
the snapshot, the vision modules of the cognition cycle turn them into percepts, and the
ball model follows a ball the oracle never saw."""

from __future__ import annotations

import pytest

from match_runtime.config import ConfigError, MatchConfig
from match_runtime.messages import Pose2D, SceneSnapshot, SensorFrame, Vec3
from robot_agent.framework import ParameterError
from robot_agent.hardware.camera_hardware import CameraImages
from robot_agent.motion_engine import nao_model as nao
from robot_agent.motion_engine.walking_engine import WalkingEngine
from robot_agent.modules.perception.vision_percept_provider import VisionPerceptProvider
from robot_agent.representations import BallModel, BallPercepts
from robot_agent.stack import RobotStack

VISION = MatchConfig(perception="vision")
STAND_JOINTS = nao.to_names(WalkingEngine().stand_joints(), nao.SENSOR_JOINT_NAMES)


def _frame(tick: int, ball_field_mm: tuple[float, float]) -> SensorFrame:
    snapshot = SceneSnapshot(own_pose_field=Pose2D(-2000.0, 0.0, 0.0), head_yaw_rad=0.0,
                             ball_field_mm=Vec3(ball_field_mm[0], ball_field_mm[1], 50.0),
                             robots=[], head_pitch_rad=0.0)
    return SensorFrame(tick=tick, sim_time_ms=tick * 10, cognition=True, fallen=False,
                       team_messages=[], gc_packets=[], snapshot=snapshot,
                       joint_angles_rad=list(STAND_JOINTS),
                       accelerometer_mps2=Vec3(0.0, 0.0, 9.81))


def test_vision_mode_runs_the_vision_modules_on_rendered_images():
    stack = RobotStack(1, 2, seed=1, config=VISION)
    assert stack.cognition.order[0] == VisionPerceptProvider.name()
    seen = []
    for tick in range(0, 12, 3):  # both cameras twice (they alternate)
        stack.tick(_frame(tick, (-1000.0, 200.0)))  # 1 m ahead, 0.2 m left of the robot
        images = stack.representation(CameraImages).images
        assert len(images) == 1 and images[0].image_bgr.shape == (240, 320, 3)
        seen.extend(stack.representation(BallPercepts).balls)
    assert seen, "the ball 1 m ahead was never detected"
    for ball in seen:
        x, y = ball.position_robot_mm
        assert abs(x - 1000.0) < 150.0 and abs(y - 200.0) < 100.0
    model = stack.representation(BallModel)
    assert model.known and abs(model.position_robot_mm[0] - 1000.0) < 150.0


def test_vision_mode_is_deterministic_and_takes_camera_parameters():
    outputs = []
    for _ in range(2):
        stack = RobotStack(1, 2, seed=3, config=VISION,
                           parameters={"CameraHardware": {"image": {"noise_sigma_levels": 4.0}}})
        stack.tick(_frame(0, (-800.0, 0.0)))
        outputs.append(stack.representation(BallPercepts))
    assert outputs[0] == outputs[1]
    with pytest.raises(ParameterError, match="PerceptOracle"):
        RobotStack(1, 2, seed=1, config=VISION, parameters={"PerceptOracle": {}})
    with pytest.raises(ParameterError, match="cameras"):
        RobotStack(1, 2, seed=1, config=VISION, parameters={"CameraHardware": {"cameras": "x"}})


def test_unknown_perception_mode_is_a_config_error():
    with pytest.raises(ConfigError, match="perception"):
        MatchConfig(perception="sonar")
