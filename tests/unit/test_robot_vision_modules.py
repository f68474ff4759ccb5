"""Camera hardware and VisionPerceptProvider: rendered frames to robot-frame percepts."""

import math

import msgspec
import numpy as np
import pytest

from match_runtime.config import MatchConfig
from match_runtime.messages import (
    MotionOutput,
    Pose2D,
    SceneRobot,
    SceneSnapshot,
    SensorFrame,
    Vec3,
)
from robot_agent.framework import DebugChannel, Inputs, ModuleContext
from robot_agent.hardware.camera.camera_model import CameraModel
from robot_agent.hardware.camera_hardware import (
    CameraHardware,
    CameraHardwareParameters,
    CameraImages,
)
from robot_agent.modules.perception.vision_percept_provider import (
    VisionPerceptParameters,
    VisionPerceptProvider,
    merge_percepts,
    with_camera_uncertainty,
    with_tilt_covariance,
)
from robot_agent.representations import BallPercept, BallPercepts
from robot_agent.representations import CenterCirclePercept, CenterCirclePercepts
from robot_agent.vision.percepts import VisionPercepts
from world_sim.sensors import joint_truth_from_command

HEAD_PITCH_RAD = 0.3


def _frame(ball=(1500.0, 2200.0, 50.0), cognition=True, joints=True, tick=3):
    # The robot stands at (1000, 1000) facing +y: the ball is 1.2 m ahead, 0.5 m right.
    snapshot = SceneSnapshot(own_pose_field=Pose2D(1000.0, 1000.0, math.pi / 2), head_yaw_rad=0.0,
                             ball_field_mm=Vec3(*ball),
                             robots=[SceneRobot(2, 3, Pose2D(-1000.0, 3000.0, 0.0), False)],
                             head_pitch_rad=HEAD_PITCH_RAD, torso_height_mm=320.0)
    command = MotionOutput(Pose2D(0.0, 0.0, 0.0), None, 0.0, None, HEAD_PITCH_RAD)
    angles = joint_truth_from_command(command) if joints else []
    return SensorFrame(tick, tick * 10, cognition, False, [], [], snapshot if cognition else None,
                       joint_angles_rad=angles, accelerometer_mps2=Vec3(0.0, 0.0, 9.81))


def test_cameras_alternate_or_both():
    hardware = CameraHardware(rng=np.random.default_rng(1))
    taken = [hardware.capture(_frame()).images[0].camera for _ in range(3)]
    assert taken == ["top", "bottom", "top"]
    both = CameraHardware(CameraHardwareParameters(cameras="both"), np.random.default_rng(1))
    images = both.capture(_frame()).images
    assert [i.camera for i in images] == ["top", "bottom"]
    assert images[0].image_bgr.shape == (240, 320, 3) and images[0].image_bgr.dtype == np.uint8


def test_no_images_without_snapshot_or_joint_angles():
    hardware = CameraHardware(rng=np.random.default_rng(1))
    assert hardware.capture(_frame(cognition=False)).images == ()
    assert hardware.capture(_frame(joints=False)).images == ()


def test_camera_model_comes_from_the_robots_own_sensors():
    hardware = CameraHardware(rng=np.random.default_rng(1))
    model = hardware.capture(_frame()).images[0].camera_model
    # Robot frame, head joints as measured; the torso height from the legs' kinematics is
    # close to, but not exactly, the world's 320 mm.
    truth = CameraModel.for_nao("top", hardware.renderer.intrinsics, torso_height_mm=320.0,
                                head_pitch_rad=HEAD_PITCH_RAD)
    assert np.allclose(model.rotation_camera_to_field, truth.rotation_camera_to_field)
    offset = model.position_field_mm - truth.position_field_mm
    assert np.allclose(offset[:2], 0.0) and 0.5 < abs(offset[2]) < 15.0


def _tilt_of(image) -> tuple[float, float]:
    """(roll, pitch) of the torso in an image's camera model, against an upright robot's."""
    model = image.camera_model
    upright = CameraModel.for_nao(image.camera, model.intrinsics, torso_height_mm=320.0,
                                  head_pitch_rad=HEAD_PITCH_RAD)
    relative = model.rotation_camera_to_field @ upright.rotation_camera_to_field.T
    return (math.atan2(relative[2, 1], relative[2, 2]), math.asin(-relative[2, 0]))


def test_body_tilt_comes_from_the_inertial_filter_not_the_raw_accelerometer():
    """A walking body's planar accelerations are no tilt; a steady gravity direction is."""
    rng = np.random.default_rng(3)
    hardware = CameraHardware(rng=np.random.default_rng(1))
    hardware.track_body_tilt(_frame(tick=0))  # standing upright
    for tick in range(1, 300):  # 3 s of +-5 m/s^2 sway on an upright body
        ax, ay = rng.uniform(-5.0, 5.0, 2)
        hardware.track_body_tilt(msgspec.structs.replace(
            _frame(tick=tick), accelerometer_mps2=Vec3(ax, ay, 9.81)))
    roll, pitch = _tilt_of(hardware.capture(_frame()).images[0])
    assert abs(roll) < 0.05 and abs(pitch) < 0.05  # a single raw reading says up to 0.47 rad
    gravity = 9.81 * np.array([0.0, math.sin(0.1), math.cos(0.1)])  # rolled 0.1 rad, at rest
    for tick in range(300, 2000):  # the filter's time constant is 2 s
        hardware.track_body_tilt(msgspec.structs.replace(
            _frame(tick=tick), accelerometer_mps2=Vec3(*gravity), gyro_radps=Vec3(0.0, 0.0, 0.0)))
    roll, pitch = _tilt_of(hardware.capture(_frame()).images[0])
    assert roll == pytest.approx(0.1, abs=0.01) and pitch == pytest.approx(0.0, abs=0.01)


def test_camera_tilt_adds_range_variance_growing_with_distance():
    ahead = BallPercept(position_robot_mm=(3000.0, 0.0), covariance_robot_mm2=(100.0, 0.0, 100.0))
    widened = with_tilt_covariance(ahead, 500.0, 0.01)
    range_std = (3000.0 ** 2 + 500.0 ** 2) / 500.0 * 0.01  # 185 mm
    assert widened.covariance_robot_mm2 == pytest.approx((100.0 + range_std ** 2, 0.0, 100.0))
    near = with_tilt_covariance(BallPercept(position_robot_mm=(600.0, 0.0),
                                            covariance_robot_mm2=(100.0, 0.0, 100.0)), 500.0, 0.01)
    assert near.covariance_robot_mm2[0] - 100.0 < 0.02 * (widened.covariance_robot_mm2[0] - 100.0)
    diagonal = with_tilt_covariance(BallPercept(position_robot_mm=(-2000.0, 2000.0),
                                                covariance_robot_mm2=(0.0, 0.0, 0.0)), 500.0, 0.01)
    xx, xy, yy = diagonal.covariance_robot_mm2
    assert xx == pytest.approx(yy) and xy == pytest.approx(-xx)  # all along the line of sight
    assert with_tilt_covariance(ahead, 500.0, 0.0) is ahead
    percepts = VisionPercepts(balls=BallPercepts(balls=(ahead,)),
                              circle=CenterCirclePercepts(circle=CenterCirclePercept(
                                  position_robot_mm=(0.0, 3000.0),
                                  covariance_robot_mm2=(100.0, 0.0, 100.0))))
    both = with_camera_uncertainty(percepts, 500.0, 0.01)
    assert both.balls.balls[0] == widened
    assert both.circle.circle.covariance_robot_mm2 == pytest.approx((100.0, 0.0, 100.0 + range_std ** 2))
    assert both.penalty_mark.mark is None


def test_bad_parameters_are_rejected():
    with pytest.raises(ValueError):
        CameraHardwareParameters(cameras="left")
    with pytest.raises(ValueError):
        VisionPerceptParameters(classifier="magic")
    with pytest.raises(ValueError):
        VisionPerceptParameters(camera_tilt_std_rad=-0.1)
    with pytest.raises(ValueError):
        CameraHardwareParameters(tilt_time_constant_s=0.0)


def _provider(debug=None):
    context = ModuleContext(team=1, player=2, config=MatchConfig(), debug=debug)
    return VisionPerceptProvider(VisionPerceptParameters(), context)


def test_provider_turns_a_rendered_frame_into_robot_frame_percepts():
    images = CameraHardware(rng=np.random.default_rng(2)).capture(_frame())
    provider = _provider()
    outputs = provider.provide(Inputs({CameraImages: images}, VisionPerceptProvider.REQUIRES, "t"))
    assert [type(o) for o in outputs] == list(VisionPerceptProvider.PROVIDES)
    balls = outputs[0]
    assert isinstance(balls, BallPercepts) and len(balls.balls) == 1
    x, y = balls.balls[0].position_robot_mm
    assert math.hypot(x - 1200.0, y + 500.0) < 80.0  # torso height estimate: a few cm
    empty = provider.provide(Inputs({CameraImages: CameraImages()}, VisionPerceptProvider.REQUIRES,
                                    "t"))
    assert empty[0].balls == ()


def test_image_layer_only_when_subscribed():
    images = CameraHardware(rng=np.random.default_rng(2)).capture(_frame())
    inputs = Inputs({CameraImages: images}, VisionPerceptProvider.REQUIRES, "t")
    channel = DebugChannel()
    channel.declare(VisionPerceptProvider.debug_names())
    provider = _provider(channel)
    provider.provide(inputs)
    assert channel.take() == {}
    channel.subscribe("VisionPerceptProvider.image_layer")
    provider.provide(inputs)
    layers = channel.take()["VisionPerceptProvider.image_layer"]
    assert set(layers) == {"top"} and layers["top"].shape == (240, 320, 3)
    assert np.any(layers["top"] != images.images[0].image_bgr)


def test_merge_keeps_everything_and_the_surer_circle():
    sure = CenterCirclePercept(position_robot_mm=(1000.0, 0.0),
                               covariance_robot_mm2=(100.0, 0.0, 100.0))
    vague = CenterCirclePercept(position_robot_mm=(1100.0, 0.0),
                                covariance_robot_mm2=(900.0, 0.0, 900.0))
    ball = BallPercepts(balls=(BallPercept(position_robot_mm=(1.0, 2.0),
                                           covariance_robot_mm2=(1.0, 0.0, 1.0)),))
    merged = merge_percepts([VisionPercepts(circle=CenterCirclePercepts(circle=vague), balls=ball),
                             VisionPercepts(circle=CenterCirclePercepts(circle=sure), balls=ball)])
    assert merged.circle.circle == sure
    assert len(merged.balls.balls) == 2
