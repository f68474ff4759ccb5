"""Pinhole camera model of the Nao's top and bottom cameras (numpy, no rendering).

Reusable outside the simulated hardware layer (the vision's camera matrix): it depends on
numpy only and knows nothing of the scene.

Frames (all right-handed, mm, rad):

- ``field``: the field frame of match_runtime.messages (origin at the centre spot, z up).
  Pass a torso pose of (0, 0, 0) to get everything in the robot's ground frame instead.
- ``torso``: origin at the torso joint centre ``torso_height_mm`` above the ground under
  the robot, x forward, y left, z up; rotated by the body yaw (theta), pitch and roll
  (``R = Rz(theta) Ry(pitch) Rx(roll)``; positive pitch leans forward, positive roll
  leans to the right, as a Nao's IMU angles).
- ``head``: the neck joint, ``NeckOffsetZ`` above the torso, turned by HeadYaw (about z)
  then HeadPitch (about the turned y; positive looks down, as the Nao joint).
- ``camera``: the camera centre, at the camera's offset from the neck, tilted down by its
  mounting tilt (about y). Axes as B-Human's camera matrix: x along the optical axis,
  y left, z up.

Image (pixel) coordinates: ``u`` to the right, ``v`` down; integer coordinates are pixel
centres (OpenCV convention), so the image spans [-0.5, width - 0.5] x [-0.5, height - 0.5]
and the principal point is the image centre ((width - 1) / 2, (height - 1) / 2). A camera
point (x, y, z) projects to ``u = cx - fx * y / x``, ``v = cy - fy * z / x``. The focal
lengths come from the opening angles over the full image edge to edge:
``fx = (width / 2) / tan(horizontal_opening / 2)``.

Default opening angles are the calibrated ones (54.7 x 42.5 deg, B-Human's calibration of
the Nao V5/V6 camera) rather than Aldebaran's nominal 56.3 x 43.7 deg: they are what a
real robot's image shows, and they give square pixels at 4:3 (fx and fy agree within
0.3%). No lens distortion, no rolling shutter.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

CameraName = Literal["top", "bottom"]

NECK_OFFSET_Z_MM = 126.5
CALIBRATED_HORIZONTAL_OPENING_RAD = math.radians(54.7)
CALIBRATED_VERTICAL_OPENING_RAD = math.radians(42.5)
NOMINAL_HORIZONTAL_OPENING_RAD = math.radians(56.3)
NOMINAL_VERTICAL_OPENING_RAD = math.radians(43.7)
DEFAULT_TORSO_HEIGHT_MM = 320.0  # world_sim.physics robot_torso_height_mm (kinematic robots)


# --------------------------------------------------------------------------- intrinsics
@dataclass(frozen=True)
class CameraIntrinsics:
    width_px: int
    height_px: int
    focal_x_px: float
    focal_y_px: float
    principal_x_px: float
    principal_y_px: float

    def __post_init__(self) -> None:
        if self.width_px < 1 or self.height_px < 1:
            raise ValueError("image size must be positive")
        if not (self.focal_x_px > 0.0 and self.focal_y_px > 0.0):
            raise ValueError("focal lengths must be positive")

    @classmethod
    def from_opening_angles(cls, width_px: int, height_px: int,
                            horizontal_opening_rad: float = CALIBRATED_HORIZONTAL_OPENING_RAD,
                            vertical_opening_rad: float = CALIBRATED_VERTICAL_OPENING_RAD,
                            ) -> CameraIntrinsics:
        """Focal lengths from the full opening angles, principal point at the centre."""
        for angle in (horizontal_opening_rad, vertical_opening_rad):
            if not 0.0 < angle < math.pi:
                raise ValueError("opening angles must be within (0, pi)")
        return cls(width_px, height_px,
                   focal_x_px=(width_px / 2.0) / math.tan(horizontal_opening_rad / 2.0),
                   focal_y_px=(height_px / 2.0) / math.tan(vertical_opening_rad / 2.0),
                   principal_x_px=(width_px - 1) / 2.0, principal_y_px=(height_px - 1) / 2.0)

    def scaled(self, factor: int) -> CameraIntrinsics:
        """The same camera at ``factor`` times the resolution (supersampling)."""
        return CameraIntrinsics(self.width_px * factor, self.height_px * factor,
                                self.focal_x_px * factor, self.focal_y_px * factor,
                                self.principal_x_px * factor + (factor - 1) / 2.0,
                                self.principal_y_px * factor + (factor - 1) / 2.0)

    @property
    def horizontal_opening_rad(self) -> float:
        return 2.0 * math.atan((self.width_px / 2.0) / self.focal_x_px)

    @property
    def vertical_opening_rad(self) -> float:
        return 2.0 * math.atan((self.height_px / 2.0) / self.focal_y_px)

    def camera_to_image_matrix(self) -> np.ndarray:
        """3x3 A with (u w, v w, w) = A @ (x, y, z) for camera-frame points."""
        return np.array([[self.principal_x_px, -self.focal_x_px, 0.0],
                         [self.principal_y_px, 0.0, -self.focal_y_px],
                         [1.0, 0.0, 0.0]])

    def in_image(self, pixels_px: np.ndarray) -> np.ndarray:
        pixels_px = np.asarray(pixels_px, dtype=float)
        u, v = pixels_px[..., 0], pixels_px[..., 1]
        return (u >= -0.5) & (u <= self.width_px - 0.5) & (v >= -0.5) & (v <= self.height_px - 0.5)


# --------------------------------------------------------------------------- mounting
@dataclass(frozen=True)
class CameraMount:
    """Where a camera sits in the head frame (Nao H25 V5/V6) and how far it looks down."""

    offset_x_mm: float
    offset_y_mm: float
    offset_z_mm: float
    tilt_rad: float  # about the head's y axis, positive looks down


TOP_CAMERA = CameraMount(58.71, 0.0, 63.64, math.radians(1.2))
BOTTOM_CAMERA = CameraMount(50.71, 0.0, 17.74, math.radians(39.7))
CAMERA_MOUNTS: dict[str, CameraMount] = {"top": TOP_CAMERA, "bottom": BOTTOM_CAMERA}


# --------------------------------------------------------------------------- transforms
def rotation_x(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rotation_y(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rotation_z(angle_rad: float) -> np.ndarray:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def homogeneous(rotation: np.ndarray, translation_mm) -> np.ndarray:
    """4x4 transform mapping child-frame points into the parent frame."""
    transform = np.eye(4)
    transform[:3, :3] = rotation
    transform[:3, 3] = translation_mm
    return transform


def invert_transform(transform: np.ndarray) -> np.ndarray:
    rotation, translation = transform[:3, :3], transform[:3, 3]
    return homogeneous(rotation.T, -rotation.T @ translation)


def torso_to_field_transform(x_mm: float, y_mm: float, theta_rad: float, torso_height_mm: float,
                             body_roll_rad: float = 0.0, body_pitch_rad: float = 0.0) -> np.ndarray:
    rotation = rotation_z(theta_rad) @ rotation_y(body_pitch_rad) @ rotation_x(body_roll_rad)
    return homogeneous(rotation, (x_mm, y_mm, torso_height_mm))


def head_to_torso_transform(head_yaw_rad: float, head_pitch_rad: float,
                            neck_offset_z_mm: float = NECK_OFFSET_Z_MM) -> np.ndarray:
    return homogeneous(rotation_z(head_yaw_rad) @ rotation_y(head_pitch_rad),
                       (0.0, 0.0, neck_offset_z_mm))


def camera_to_head_transform(mount: CameraMount) -> np.ndarray:
    return homogeneous(rotation_y(mount.tilt_rad),
                       (mount.offset_x_mm, mount.offset_y_mm, mount.offset_z_mm))


def camera_to_torso_transform(camera: CameraName | CameraMount, head_yaw_rad: float,
                              head_pitch_rad: float,
                              neck_offset_z_mm: float = NECK_OFFSET_Z_MM) -> np.ndarray:
    """From head joint angles: what the vision's forward kinematics of the head gives."""
    if isinstance(camera, str):
        if camera not in CAMERA_MOUNTS:
            raise ValueError(f"unknown camera {camera!r} (top, bottom)")
        mount = CAMERA_MOUNTS[camera]
    else:
        mount = camera
    return (head_to_torso_transform(head_yaw_rad, head_pitch_rad, neck_offset_z_mm)
            @ camera_to_head_transform(mount))


# --------------------------------------------------------------------------- horizon
@dataclass(frozen=True)
class HorizonLine:
    """The image of the ground plane's horizon: ``a u + b v + c = 0`` with (a, b) a unit
    normal; ``a u + b v + c > 0`` is the ground side (rays that hit the ground)."""

    a: float
    b: float
    c: float

    def signed_distance_px(self, pixels_px: np.ndarray) -> np.ndarray:
        pixels_px = np.asarray(pixels_px, dtype=float)
        return self.a * pixels_px[..., 0] + self.b * pixels_px[..., 1] + self.c

    def v_at_u(self, u_px) -> np.ndarray:
        """Row of the horizon at column(s) u (undefined for a vertical horizon: b == 0)."""
        if abs(self.b) < 1e-12:
            raise ValueError("the horizon is vertical in this image")
        return -(self.a * np.asarray(u_px, dtype=float) + self.c) / self.b

    def angle_rad(self) -> float:
        """Image angle of the line (0 level, positive when it rises to the right)."""
        return math.atan2(self.a, self.b)


# --------------------------------------------------------------------------- the model
class CameraModel:
    """Intrinsics plus the camera pose ``camera_to_field`` (4x4, mm)."""

    def __init__(self, intrinsics: CameraIntrinsics, camera_to_field: np.ndarray) -> None:
        self.intrinsics = intrinsics
        self.camera_to_field = np.asarray(camera_to_field, dtype=float)
        self.field_to_camera = invert_transform(self.camera_to_field)
        self._image_from_camera = intrinsics.camera_to_image_matrix()

    @classmethod
    def for_nao(cls, camera: CameraName, intrinsics: CameraIntrinsics, *,
                torso_x_mm: float = 0.0, torso_y_mm: float = 0.0, torso_theta_rad: float = 0.0,
                torso_height_mm: float = DEFAULT_TORSO_HEIGHT_MM, head_yaw_rad: float = 0.0,
                head_pitch_rad: float = 0.0, body_roll_rad: float = 0.0,
                body_pitch_rad: float = 0.0,
                neck_offset_z_mm: float = NECK_OFFSET_Z_MM) -> CameraModel:
        """The top or bottom camera of a Nao whose torso stands at (x, y, theta)."""
        torso = torso_to_field_transform(torso_x_mm, torso_y_mm, torso_theta_rad, torso_height_mm,
                                         body_roll_rad, body_pitch_rad)
        return cls(intrinsics, torso @ camera_to_torso_transform(camera, head_yaw_rad,
                                                                 head_pitch_rad, neck_offset_z_mm))

    @classmethod
    def from_torso(cls, camera: CameraName, intrinsics: CameraIntrinsics,
                   torso_to_field: np.ndarray, head_yaw_rad: float,
                   head_pitch_rad: float) -> CameraModel:
        """From a torso pose found elsewhere (leg kinematics + IMU in the vision)."""
        return cls(intrinsics, np.asarray(torso_to_field) @ camera_to_torso_transform(
            camera, head_yaw_rad, head_pitch_rad))

    # ----------------------------------------------------------------- pose
    @property
    def position_field_mm(self) -> np.ndarray:
        return self.camera_to_field[:3, 3].copy()

    @property
    def rotation_camera_to_field(self) -> np.ndarray:
        return self.camera_to_field[:3, :3].copy()

    def projection_matrix(self) -> np.ndarray:
        """3x4 P with (u w, v w, w) = P @ (x, y, z, 1) for field points (w: depth, mm)."""
        return self._image_from_camera @ self.field_to_camera[:3]

    def ground_to_image_homography(self, ground_height_mm: float = 0.0) -> np.ndarray:
        """3x3 H mapping (x, y, 1) on the plane z = ground_height_mm to (u w, v w, w)."""
        p = self.projection_matrix()
        return np.column_stack([p[:, 0], p[:, 1], p[:, 2] * ground_height_mm + p[:, 3]])

    # ----------------------------------------------------------------- field -> image
    def field_to_camera_points(self, points_field_mm: np.ndarray) -> np.ndarray:
        points = np.asarray(points_field_mm, dtype=float)
        return points @ self.field_to_camera[:3, :3].T + self.field_to_camera[:3, 3]

    def camera_to_pixel(self, points_camera_mm: np.ndarray,
                        min_depth_mm: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
        """Pixels of camera-frame points and whether each is in front of the camera."""
        points = np.asarray(points_camera_mm, dtype=float)
        depth = points[..., 0]
        in_front = depth > min_depth_mm
        safe = np.where(in_front, depth, 1.0)
        k = self.intrinsics
        pixels = np.stack([k.principal_x_px - k.focal_x_px * points[..., 1] / safe,
                           k.principal_y_px - k.focal_y_px * points[..., 2] / safe], axis=-1)
        pixels[~in_front] = np.nan
        return pixels, in_front

    def project_field_to_pixel(self, points_field_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(pixels_px (..., 2), in_front (...)): NaN pixels for points behind the camera.

        Points in front may still lie outside the image: see ``intrinsics.in_image``.
        """
        return self.camera_to_pixel(self.field_to_camera_points(points_field_mm))

    # ----------------------------------------------------------------- image -> field
    def pixel_to_camera_rays(self, pixels_px: np.ndarray) -> np.ndarray:
        """Unnormalised ray directions (x = 1) in the camera frame."""
        pixels = np.asarray(pixels_px, dtype=float)
        k = self.intrinsics
        return np.stack([np.ones(pixels.shape[:-1]),
                         (k.principal_x_px - pixels[..., 0]) / k.focal_x_px,
                         (k.principal_y_px - pixels[..., 1]) / k.focal_y_px], axis=-1)

    def pixel_to_field_rays(self, pixels_px: np.ndarray) -> np.ndarray:
        """Unit ray directions in the field frame."""
        rays = self.pixel_to_camera_rays(pixels_px) @ self.camera_to_field[:3, :3].T
        return rays / np.linalg.norm(rays, axis=-1, keepdims=True)

    def back_project_pixel_to_ground(self, pixels_px: np.ndarray, ground_height_mm: float = 0.0,
                                     ) -> tuple[np.ndarray, np.ndarray]:
        """(points_field_mm (..., 3), valid (...)): where each pixel's ray meets the plane
        z = ground_height_mm; invalid (NaN) where the ray does not go down to it."""
        rays = self.pixel_to_field_rays(pixels_px)
        origin = self.camera_to_field[:3, 3]
        height = origin[2] - ground_height_mm
        down = -rays[..., 2]
        valid = (down > 1e-12) & (height > 0.0)
        distance = np.where(valid, height / np.where(valid, down, 1.0), np.nan)
        points = origin + rays * distance[..., None]
        return points, valid

    # ----------------------------------------------------------------- horizon
    def horizon_line(self) -> HorizonLine | None:
        """The horizon of the ground plane, None when the optical axis is vertical."""
        rotation = self.camera_to_field[:3, :3]
        k = self.intrinsics
        # Field z of a pixel's ray (1, (cx - u) / fx, (cy - v) / fy) is
        # r20 + r21 (cx - u) / fx + r22 (cy - v) / fy; it is < 0 (ground) where
        # a u + b v + c > 0 with:
        a, b = rotation[2, 1] / k.focal_x_px, rotation[2, 2] / k.focal_y_px
        c = -rotation[2, 0] - a * k.principal_x_px - b * k.principal_y_px
        norm = math.hypot(a, b)
        if norm < 1e-12:
            return None
        return HorizonLine(a / norm, b / norm, c / norm)
