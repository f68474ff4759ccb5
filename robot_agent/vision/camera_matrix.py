"""Camera matrix from the robot's own sensors (Nao Devils report 3.1).

The vision cannot ask the simulator where its camera is: it builds the camera pose from
what a Nao measures. The torso's height above the ground comes from the leg joint angles
(forward kinematics of both legs, the lower sole standing on the ground, measured along
the gravity direction), the torso's roll and pitch from the inertial filter (gyro and
accelerometer, motion_engine.walking_engine.InertialFilter), the camera from the head joints and
the camera mounting (hardware.camera.camera_model). The result is a CameraModel in the
robot frame (ground under the torso, x forward, y left), whose ``horizon_line`` is the
horizon of the field plane.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from robot_agent.hardware.camera.camera_model import (
    CameraIntrinsics,
    CameraModel,
    CameraName,
    rotation_x,
    rotation_y,
)
from robot_agent.motion_engine import nao_model as nao
from robot_agent.motion_engine.kinematics import leg_forward, sole_position
from robot_agent.vision.object_scans import ground_covariance

MM_PER_M = 1000.0


def valid_torso_height(torso_height_mm: float) -> bool:
    """Whether a camera matrix can stand on this torso height (mm): an upright robot's."""
    return 0.0 < torso_height_mm < 2000.0


def camera_model_from_sensors(camera: CameraName, intrinsics: CameraIntrinsics,
                              head_yaw_rad: float, head_pitch_rad: float, torso_height_mm: float,
                              body_roll_rad: float = 0.0, body_pitch_rad: float = 0.0,
                              ) -> CameraModel:
    """The camera model in the robot frame from head joints, torso height and body tilt."""
    if not valid_torso_height(torso_height_mm):
        raise ValueError("torso_height_mm must be within (0, 2000)")
    return CameraModel.for_nao(camera, intrinsics, torso_height_mm=torso_height_mm,
                               head_yaw_rad=head_yaw_rad, head_pitch_rad=head_pitch_rad,
                               body_roll_rad=body_roll_rad, body_pitch_rad=body_pitch_rad)


def torso_height_from_legs(left_leg_rad: Sequence[float], right_leg_rad: Sequence[float],
                           body_roll_rad: float = 0.0, body_pitch_rad: float = 0.0) -> float:
    """Height (mm) of the torso origin above the lower sole, along gravity: the legs'
    forward kinematics (joint order HipYawPitch, HipRoll, HipPitch, KneePitch,
    AnklePitch, AnkleRoll) turned upright by the body tilt."""
    tilt = rotation_y(body_pitch_rad) @ rotation_x(body_roll_rad)
    lowest = math.inf
    for side, angles in ((nao.LEFT, left_leg_rad), (nao.RIGHT, right_leg_rad)):
        if len(angles) != 6:
            raise ValueError("six joint angles per leg")
        rotation, ankle = leg_forward(side, angles)
        lowest = min(lowest, float((tilt @ sole_position(rotation, ankle))[2]))
    return -lowest * MM_PER_M


def ground_covariance_robot_mm2(camera: CameraModel, points_robot_mm: np.ndarray,
                                pixel_sigma_px: float = 1.0) -> np.ndarray:
    """(N, 3) covariances (xx, xy, yy, mm^2) of ground points measured in the image with
    ``pixel_sigma_px`` per image axis: the back-projection's Jacobian, from one-pixel
    differences in u and v (range errors grow with the square of the distance)."""
    points = np.asarray(points_robot_mm, float).reshape(-1, 2)
    pixels, _ = camera.project_field_to_pixel(np.column_stack([points, np.zeros(len(points))]))
    covariance = np.array(ground_covariance(camera, pixels, 0.0,
                                            (pixel_sigma_px, pixel_sigma_px), 0.0), float)
    return np.where(np.isfinite(covariance), covariance, 1e12).reshape(-1, 3)
