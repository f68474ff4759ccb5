"""Simulated Nao cameras on cognition ticks: rendered images plus the robot's own camera model.

On every cognition tick (30 Hz) with a scene snapshot, the camera renderer draws the
scene from the snapshot (own pose, ball, other robots, head yaw and pitch, torso height);
the images say whether the snapshot has the field features switched off.
Which cameras: ``"alternate"`` (default) takes the top camera on one cognition tick and
the bottom camera on the next, as a Nao whose vision handles one image per cycle (15 Hz
per camera); ``"both"`` renders both every tick (30 Hz each, twice the render cost).
Noise comes from the generator given at construction: same frames, same images.

The camera model handed to the vision is built from what the robot itself senses, never
from the snapshot: head yaw and pitch from the measured joint angles, the torso height
from the legs' forward kinematics and the body roll and pitch from the inertial filter
(the motion engine's complementary filter of gyro and accelerometer, fed on every motion
tick, with ``tilt_time_constant_s``; upright before the first accelerometer reading), with
the torso at the robot-frame origin. The raw accelerometer is no tilt sensor while the
body accelerates: a walking kinematic robot read up to 0.7 rad of tilt from it, and every
ground percept beyond a metre was then off by metres. A frame without joint angles gives
no images (no camera matrix without them).
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from msgspec import Struct

from match_runtime.config import MOTION_TICK_MS
from match_runtime.field import FIELD, FieldDimensions
from match_runtime.messages import SensorFrame
from robot_agent.hardware.camera.renderer import CameraImageParameters, CameraRenderer
from robot_agent.hardware.camera.scene import scene_from_snapshot
from robot_agent.motion_engine.nao_model import SENSOR_JOINT_NAMES
from robot_agent.motion_engine.walking_engine import InertialFilter
from robot_agent.representations import Representation
from robot_agent.vision.camera_matrix import (
    camera_model_from_sensors,
    torso_height_from_legs,
    valid_torso_height,
)

CameraSelection = Literal["alternate", "both"]
_HEAD_YAW = SENSOR_JOINT_NAMES.index("HeadYaw")
_HEAD_PITCH = SENSOR_JOINT_NAMES.index("HeadPitch")
_LEG_JOINTS = ("HipYawPitch", "HipRoll", "HipPitch", "KneePitch", "AnklePitch", "AnkleRoll")
_LEFT_LEG = [SENSOR_JOINT_NAMES.index("L" + name) for name in _LEG_JOINTS]
_RIGHT_LEG = [SENSOR_JOINT_NAMES.index("R" + name) for name in _LEG_JOINTS]


class CameraImage(Struct, frozen=True):
    """One image (BGR uint8, H x W x 3) and the camera model the robot computed for it."""

    camera: str  # "top" or "bottom"
    image_bgr: Any  # numpy array
    camera_model: Any  # CameraModel in the robot frame


class CameraImages(Representation):
    """The images of this cognition tick (none without a snapshot or joint angles).

    ``field_features_visible`` False: a scenario test switched the field features off,
    so the vision reports no goal posts, lines, crossings, centre circle or penalty mark
    from these images (the ball and robots stay)."""

    images: tuple[CameraImage, ...] = ()
    time_ms: int = 0  # sim time the images were taken
    field_features_visible: bool = True


class CameraHardwareParameters(Struct, frozen=True, forbid_unknown_fields=True):
    cameras: CameraSelection = "alternate"
    image: CameraImageParameters = CameraImageParameters()
    # the inertial filter's trust in the accelerometer against the integrated gyro: slower
    # than the fall detection's 0.5 s, because every metre of range a ground percept has
    # rests on the camera's pitch (0.01 rad: 180 mm at 3 m)
    tilt_time_constant_s: float = 2.0

    def __post_init__(self) -> None:
        if self.cameras not in ("alternate", "both"):
            raise ValueError("cameras must be 'alternate' or 'both'")
        if self.image.output_format != "bgr":
            raise ValueError("the vision reads BGR images: image.output_format must be 'bgr'")
        if not self.tilt_time_constant_s > 0:
            raise ValueError("tilt_time_constant_s must be > 0")


class CameraHardware:
    """The two cameras of one robot (renderer caches, alternation state, noise)."""

    PROVIDES: tuple[type, ...] = (CameraImages,)  # on cognition ticks

    def __init__(self, params: CameraHardwareParameters | None = None,
                 rng: np.random.Generator | None = None, field: FieldDimensions = FIELD) -> None:
        self.params = params or CameraHardwareParameters()
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.renderer = CameraRenderer(self.params.image, field)
        self._next_top = True
        self.inertial = InertialFilter(MOTION_TICK_MS / 1000.0, self.params.tilt_time_constant_s)

    def track_body_tilt(self, frame: SensorFrame) -> None:
        """Feed the inertial filter with this motion tick's IMU readings (every tick)."""
        accelerometer, gyro = frame.accelerometer_mps2, frame.gyro_radps
        self.inertial.update(None if accelerometer is None else
                             (accelerometer.x, accelerometer.y, accelerometer.z),
                             None if gyro is None else (gyro.x, gyro.y, gyro.z))

    def cameras_now(self) -> tuple[str, ...]:
        """The cameras of this cognition tick (advances the alternation)."""
        if self.params.cameras == "both":
            return ("top", "bottom")
        camera = "top" if self._next_top else "bottom"
        self._next_top = not self._next_top
        return (camera,)

    def capture(self, frame: SensorFrame) -> CameraImages:
        """The images of a cognition frame (empty on other frames)."""
        snapshot = frame.snapshot
        if not frame.cognition or snapshot is None or not frame.joint_angles_rad:
            return CameraImages(time_ms=frame.sim_time_ms)
        scene = scene_from_snapshot(snapshot, head_pitch_rad=snapshot.head_pitch_rad,
                                    torso_height_mm=snapshot.torso_height_mm)
        joints = frame.joint_angles_rad
        roll_rad, pitch_rad = self.inertial.angles or (0.0, 0.0)
        torso_height_mm = torso_height_from_legs([joints[i] for i in _LEFT_LEG],
                                                 [joints[i] for i in _RIGHT_LEG], roll_rad,
                                                 pitch_rad)
        if frame.fallen or not valid_torso_height(torso_height_mm):
            # lying or tipping over: no camera matrix holds, so nothing is seen (a real robot
            # skips these images too)
            return CameraImages(time_ms=frame.sim_time_ms,
                                field_features_visible=snapshot.field_features_visible)
        images = []
        for camera in self.cameras_now():
            model = camera_model_from_sensors(camera, self.renderer.intrinsics, joints[_HEAD_YAW],
                                              joints[_HEAD_PITCH], torso_height_mm, roll_rad,
                                              pitch_rad)
            images.append(CameraImage(camera, self.renderer.render(scene, camera, self.rng), model))
        return CameraImages(images=tuple(images), time_ms=frame.sim_time_ms,
                            field_features_visible=snapshot.field_features_visible)
