"""Simulated Nao camera images: field, lines, goals and nets, ball, robots, surroundings.

How a frame is made (CameraRenderer.render):

1. Background: a dark ceiling colour, then the four walls of the hall (vertical quads
   ``room_margin_mm`` beyond the carpet edge, ``wall_height_mm`` high), each a polygon
   clipped to the near plane and projected (cv2.fillConvexPoly, sub-pixel coordinates).
2. Ground: the carpet texture (field_texture: exact line classification at 5 mm texels,
   green carpet including the 700 mm border strip) is warped into the image with the
   ground-plane-to-image homography of the camera model (cv2.warpPerspective, bilinear).
   This is the per-pixel ray cast of the ground plane z = 0 done in C: for every pixel
   the ray's ground hit is classified by a texture look-up. Beyond the carpet the hall
   floor is dark grey. Only the projected floor polygon (below the horizon, inside the
   walls) is copied, so nothing behind the camera leaks in.
3. Objects on top, painter's order (farthest first, by the distance from the camera to a
   reference point of each object): goal posts and crossbars (white, silhouettes of
   their cylinders), the nets (grey, semi-transparent panels), the ball (exact
   silhouette of the sphere plus its 12 black pentagon patches) and the robots (boxes
   with back-face culling and simple shading: white legs, arms and head, the torso in
   the jersey colour; a fallen robot lies face down). Objects outside the view frustum
   are skipped.
4. Optional supersampling (render at k times the size, area-average down), then the
   image effects: motion blur (linear kernel along a direction), brightness factor,
   Gaussian noise (from the generator passed in: deterministic), and YUV422 output (YUYV
   byte order, full-range BT.601: bgr_to_yuv422 / yuv422_to_bgr) if asked.

Everything geometric comes from camera_model.CameraModel, which the vision can reuse.
The own body is not drawn (the bottom camera of a real Nao sees its feet when looking
down steeply). The ball's print turns with its position (rolling without slipping along
x and along y), a function of position only.
"""

from __future__ import annotations

import math
import time
from typing import Literal

import cv2
import numpy as np
from msgspec import Struct

from match_runtime.field import FIELD, FieldDimensions
from robot_agent.hardware.camera.camera_model import (
    CameraIntrinsics,
    CameraModel,
    CameraName,
)
from robot_agent.hardware.camera.field_texture import carpet_half_extent_mm, field_texture
from robot_agent.hardware.camera.scene import JERSEY_BGR, CameraScene, RobotInScene, TeamColour

BGR = tuple[int, int, int]

CARPET_BGR: BGR = (45, 140, 40)
LINE_BGR: BGR = (235, 235, 235)
FLOOR_BGR: BGR = (70, 72, 76)
WALL_BGR: BGR = (125, 118, 110)
CEILING_BGR: BGR = (48, 46, 44)
POST_BGR: BGR = (240, 240, 240)
NET_BGR: BGR = (150, 150, 150)
NET_ALPHA = 0.6
BALL_WHITE_BGR: BGR = (245, 245, 245)
BALL_BLACK_BGR: BGR = (25, 25, 25)
ROBOT_WHITE_BGR: BGR = (235, 235, 235)
ROBOT_GREY_BGR: BGR = (140, 140, 140)

NEAR_MM = 5.0  # near clipping plane (camera x)
_SHIFT = 4  # fractional bits of polygon coordinates for OpenCV
_SCALE = float(1 << _SHIFT)
_LIGHT = np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0])

OutputFormat = Literal["bgr", "yuv422"]


class CameraImageParameters(Struct, frozen=True, forbid_unknown_fields=True):
    """Everything configurable about the simulated camera image, validated strictly."""

    width_px: int = 320
    height_px: int = 240
    horizontal_opening_deg: float = 54.7  # calibrated Nao V5/V6 (nominal 56.3)
    vertical_opening_deg: float = 42.5  # calibrated (nominal 43.7)
    output_format: OutputFormat = "bgr"  # "bgr": (H, W, 3); "yuv422": YUYV (H, W, 2)
    supersampling: int = 1  # render k times larger and area-average down (anti-aliasing)
    noise_sigma_levels: float = 0.0  # Gaussian noise per channel, 8-bit levels, 0 off
    motion_blur_px: float = 0.0  # length of the linear blur kernel, 0 off
    motion_blur_direction_deg: float = 0.0  # image angle of the blur: 0 along u, 90 along v
    brightness_factor: float = 1.0  # multiplies every channel before the noise
    texture_mm_per_texel: float = 5.0  # resolution of the carpet texture
    room_margin_mm: float = 1500.0  # hall walls this far beyond the carpet edge
    wall_height_mm: float = 2000.0

    def __post_init__(self) -> None:
        if not (16 <= self.width_px <= 4096 and 12 <= self.height_px <= 4096):
            raise ValueError("width_px must be within 16..4096 and height_px within 12..4096")
        if self.output_format not in ("bgr", "yuv422"):
            raise ValueError("output_format must be 'bgr' or 'yuv422'")
        if self.output_format == "yuv422" and self.width_px % 2:
            raise ValueError("yuv422 needs an even width_px")
        for name in ("horizontal_opening_deg", "vertical_opening_deg"):
            if not 1.0 <= getattr(self, name) <= 170.0:
                raise ValueError(f"{name} must be within 1..170")
        if not 1 <= self.supersampling <= 4:
            raise ValueError("supersampling must be within 1..4")
        if not 0.0 <= self.noise_sigma_levels <= 100.0:
            raise ValueError("noise_sigma_levels must be within 0..100")
        if not 0.0 <= self.motion_blur_px <= 100.0:
            raise ValueError("motion_blur_px must be within 0..100")
        if not math.isfinite(self.motion_blur_direction_deg):
            raise ValueError("motion_blur_direction_deg must be finite")
        if not 0.0 < self.brightness_factor <= 4.0:
            raise ValueError("brightness_factor must be within (0, 4]")
        if not 1.0 <= self.texture_mm_per_texel <= 50.0:
            raise ValueError("texture_mm_per_texel must be within 1..50")
        if not 100.0 <= self.room_margin_mm <= 100000.0:
            raise ValueError("room_margin_mm must be within 100..100000")
        if not 100.0 <= self.wall_height_mm <= 100000.0:
            raise ValueError("wall_height_mm must be within 100..100000")


# --------------------------------------------------------------------------- geometry
def _box_corners(x0, x1, y0, y1, z0, z1) -> np.ndarray:
    return np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)], float)


# Faces of a box from _box_corners (corner index = 4 ix + 2 iy + iz), each a cycle.
_BOX_FACES = np.array([[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6],
                       [0, 2, 6, 4], [1, 5, 7, 3]])

# Nao as boxes in its ground frame (x forward, y left, z up; torso centre at 320 mm):
# (x0, x1, y0, y1, z0, z1, colour) with colour "white", "grey" or "jersey".
ROBOT_BOXES = (
    (-50.0, 100.0, 11.0, 100.0, 0.0, 45.0, "white"),  # left foot
    (-50.0, 100.0, -100.0, -11.0, 0.0, 45.0, "white"),  # right foot
    (-40.0, 50.0, 15.0, 90.0, 45.0, 240.0, "white"),  # left leg
    (-40.0, 50.0, -90.0, -15.0, 45.0, 240.0, "white"),  # right leg
    (-55.0, 60.0, -75.0, 75.0, 215.0, 440.0, "jersey"),  # torso with the jersey
    (-35.0, 45.0, 75.0, 125.0, 230.0, 440.0, "white"),  # left arm
    (-35.0, 45.0, -125.0, -75.0, 230.0, 440.0, "white"),  # right arm
    (-20.0, 20.0, -25.0, 25.0, 440.0, 460.0, "grey"),  # neck
    (-55.0, 65.0, -65.0, 65.0, 460.0, 575.0, "white"),  # head
)
_ROBOT_REFERENCE = np.array([0.0, 0.0, 290.0])
_ROBOT_RADIUS_MM = 340.0  # bounding sphere about the reference point


def _truncated_icosahedron_pentagons() -> np.ndarray:
    """Unit centres of the 12 pentagons of a football (the icosahedron's vertices)."""
    phi = (1.0 + math.sqrt(5.0)) / 2.0
    vertices = []
    for a in (-1.0, 1.0):
        for b in (-phi, phi):
            vertices += [(0.0, a, b), (a, b, 0.0), (b, 0.0, a)]
    vertices = np.array(vertices)
    return vertices / np.linalg.norm(vertices, axis=1, keepdims=True)


_BALL_PATCHES = _truncated_icosahedron_pentagons()
_BALL_PATCH_RADIUS_RAD = 0.35  # angular radius of a pentagon (about 20 deg on a football)
_SILHOUETTE_POINTS = 32


def _orthonormal_basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    first = np.cross(axis, helper)
    first /= np.linalg.norm(first)
    return first, np.cross(axis, first)


def _pentagon_offsets() -> np.ndarray:
    """For each patch: 5 unit directions of its corners (ball frame)."""
    out = np.empty((len(_BALL_PATCHES), 5, 3))
    angles = 2.0 * math.pi * np.arange(5) / 5.0
    c, s = math.cos(_BALL_PATCH_RADIUS_RAD), math.sin(_BALL_PATCH_RADIUS_RAD)
    for k, centre in enumerate(_BALL_PATCHES):
        e1, e2 = _orthonormal_basis(centre)
        out[k] = c * centre + s * (np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2)
    return out


_BALL_PATCH_CORNERS = _pentagon_offsets()


def motion_blur_kernel(length_px: float, direction_deg: float) -> np.ndarray:
    """Normalised linear blur kernel: a segment of ``length_px`` through the centre."""
    size = max(1, int(math.ceil(length_px)) | 1)
    kernel = np.zeros((size, size), np.float32)
    centre = (size - 1) / 2.0
    c, s = math.cos(math.radians(direction_deg)), math.sin(math.radians(direction_deg))
    samples = max(2, int(math.ceil(length_px * 8)))
    for t in np.linspace(-length_px / 2.0, length_px / 2.0, samples):
        u, v = centre + t * c, centre - t * s
        i, j = int(math.floor(u)), int(math.floor(v))
        fu, fv = u - i, v - j
        for di, dj, w in ((0, 0, (1 - fu) * (1 - fv)), (1, 0, fu * (1 - fv)),
                          (0, 1, (1 - fu) * fv), (1, 1, fu * fv)):
            if 0 <= i + di < size and 0 <= j + dj < size:
                kernel[j + dj, i + di] += w
    kernel[kernel < 1e-6] = 0.0
    return kernel / kernel.sum()


def bgr_to_yuv422(image_bgr: np.ndarray) -> np.ndarray:
    """YUYV (H, W, 2): channel 0 is Y of every pixel, channel 1 alternates U (even
    columns) and V (odd columns) of the pixel pair, as the bytes Y0 U Y1 V of a Nao camera.
    Full-range BT.601 (OpenCV COLOR_BGR2YUV: Y = 0.299 R + 0.587 G + 0.114 B, U and V
    offset by 128), chroma averaged over each pixel pair."""
    yuv = cv2.cvtColor(image_bgr, cv2.COLOR_BGR2YUV)
    out = np.empty(image_bgr.shape[:2] + (2,), np.uint8)
    out[..., 0] = yuv[..., 0]
    chroma = (yuv[:, 0::2, 1:].astype(np.uint16) + yuv[:, 1::2, 1:] + 1) >> 1  # (H, W/2, 2)
    out[:, 0::2, 1] = chroma[..., 0]
    out[:, 1::2, 1] = chroma[..., 1]
    return out


def yuv422_to_bgr(image_yuyv: np.ndarray) -> np.ndarray:
    """Inverse of bgr_to_yuv422 (chroma shared by each pixel pair)."""
    yuv = np.empty(image_yuyv.shape[:2] + (3,), np.uint8)
    yuv[..., 0] = image_yuyv[..., 0]
    for channel, column in ((1, 0), (2, 1)):
        chroma = image_yuyv[:, column::2, 1]
        yuv[:, 0::2, channel] = chroma
        yuv[:, 1::2, channel] = chroma
    return cv2.cvtColor(yuv, cv2.COLOR_YUV2BGR)


# --------------------------------------------------------------------------- renderer
class CameraRenderer:
    """Renders camera images of a CameraScene; one per robot process (state: caches)."""

    def __init__(self, params: CameraImageParameters | None = None,
                 field: FieldDimensions = FIELD) -> None:
        self.params = params or CameraImageParameters()
        self.field = field
        p = self.params
        self.intrinsics = CameraIntrinsics.from_opening_angles(
            p.width_px, p.height_px, math.radians(p.horizontal_opening_deg),
            math.radians(p.vertical_opening_deg))
        self._render_intrinsics = self.intrinsics.scaled(p.supersampling)
        self._texture = field_texture(field, p.texture_mm_per_texel, CARPET_BGR, LINE_BGR)
        self._frustum = self._frustum_normals(self._render_intrinsics)
        self._blur_kernel = (motion_blur_kernel(p.motion_blur_px, p.motion_blur_direction_deg)
                             if p.motion_blur_px > 0.0 else None)
        half_x, half_y = carpet_half_extent_mm(field)
        self._room = (half_x + p.room_margin_mm, half_y + p.room_margin_mm)
        self._static_background = self._background_polygons()
        self._goal_parts = self._goal_geometry()
        self._robot_corners = np.stack([_box_corners(*box[:6]) for box in ROBOT_BOXES])  # (B, 8, 3)

    # ----------------------------------------------------------------- public
    def camera_model(self, scene: CameraScene, camera: CameraName) -> CameraModel:
        """The camera model of the output image (the one the vision should reproduce)."""
        return CameraModel.for_nao(
            camera, self.intrinsics, torso_x_mm=scene.x_mm, torso_y_mm=scene.y_mm,
            torso_theta_rad=scene.theta_rad, torso_height_mm=scene.torso_height_mm,
            head_yaw_rad=scene.head_yaw_rad, head_pitch_rad=scene.head_pitch_rad,
            body_roll_rad=scene.body_roll_rad, body_pitch_rad=scene.body_pitch_rad)

    def render(self, scene: CameraScene, camera: CameraName = "top",
               rng: np.random.Generator | None = None) -> np.ndarray:
        """The image of the top or bottom camera: BGR (H, W, 3) or YUYV (H, W, 2), uint8.

        ``rng`` is needed when noise is on (the only randomness).
        """
        p = self.params
        if p.noise_sigma_levels > 0.0 and rng is None:
            raise ValueError("noise_sigma_levels > 0 needs a numpy Generator")
        model = CameraModel(self._render_intrinsics,
                            self.camera_model(scene, camera).camera_to_field)
        image = self._render_geometry(model, scene)
        if p.supersampling > 1:
            image = cv2.resize(image, (p.width_px, p.height_px), interpolation=cv2.INTER_AREA)
        return self._apply_effects(image, rng)

    # ----------------------------------------------------------------- stages
    def _render_geometry(self, model: CameraModel, scene: CameraScene) -> np.ndarray:
        k = model.intrinsics
        image = np.empty((k.height_px, k.width_px, 3), np.uint8)
        image[...] = CEILING_BGR
        walls, floor = self._static_background
        for polygon, colour in walls:
            self._fill(image, model, polygon, colour)
        self._draw_ground(image, model, floor)
        camera_position = model.position_field_mm
        objects: list[tuple[float, int, object]] = []
        for index, (kind, reference, radius, data) in enumerate(self._goal_parts):
            if self._sphere_in_view(model, reference, radius):
                objects.append((float(np.linalg.norm(reference - camera_position)), index,
                                (kind, data)))
        if scene.ball_field_mm is not None:
            centre = np.asarray(scene.ball_field_mm, float)
            if self._sphere_in_view(model, centre, self.field.ball_radius_mm):
                objects.append((float(np.linalg.norm(centre - camera_position)), -1,
                                ("ball", centre)))
        for index, robot in enumerate(scene.robots):
            reference, corners = self._robot_geometry(robot)
            if self._sphere_in_view(model, reference, _ROBOT_RADIUS_MM):
                objects.append((float(np.linalg.norm(reference - camera_position)),
                                -2 - index, ("robot", (robot, corners))))
        objects.sort(key=lambda item: (-item[0], item[1]))
        for _, _, (kind, data) in objects:
            if kind == "quad":
                self._fill(image, model, data, POST_BGR)
            elif kind == "post":
                self._draw_post(image, model, *data)
            elif kind == "crossbar":
                self._draw_crossbar(image, model, *data)
            elif kind == "net":
                self._fill(image, model, data, NET_BGR, alpha=NET_ALPHA)
            elif kind == "ball":
                self._draw_ball(image, model, data)
            else:
                self._draw_robot(image, model, *data)
        return image

    def _apply_effects(self, image: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
        p = self.params
        if self._blur_kernel is not None:
            image = cv2.filter2D(image, -1, self._blur_kernel, borderType=cv2.BORDER_REFLECT)
        if p.brightness_factor != 1.0 or p.noise_sigma_levels > 0.0:
            values = image.astype(np.float32)
            if p.brightness_factor != 1.0:
                values *= np.float32(p.brightness_factor)
            if p.noise_sigma_levels > 0.0:
                values += rng.standard_normal(values.shape, dtype=np.float32) * np.float32(
                    p.noise_sigma_levels)
            image = np.clip(np.rint(values), 0, 255).astype(np.uint8)
        if p.output_format == "yuv422":
            return bgr_to_yuv422(image)
        return image

    # ----------------------------------------------------------------- static scene
    def _background_polygons(self):
        rx, ry = self._room
        h = self.params.wall_height_mm
        walls = [
            (np.array([[rx, ry, 0], [rx, -ry, 0], [rx, -ry, h], [rx, ry, h]], float), 1.0),
            (np.array([[-rx, -ry, 0], [-rx, ry, 0], [-rx, ry, h], [-rx, -ry, h]], float), 0.9),
            (np.array([[-rx, ry, 0], [rx, ry, 0], [rx, ry, h], [-rx, ry, h]], float), 0.8),
            (np.array([[rx, -ry, 0], [-rx, -ry, 0], [-rx, -ry, h], [rx, -ry, h]], float), 0.85),
        ]
        walls = [(quad, tuple(int(round(c * shade)) for c in WALL_BGR)) for quad, shade in walls]
        floor = np.array([[rx, ry, 0], [-rx, ry, 0], [-rx, -ry, 0], [rx, -ry, 0]], float)
        return walls, floor

    def _goal_geometry(self):
        """(kind, reference point, bounding radius, data) of every goal part."""
        f = self.field
        r = f.goal_post_diameter_mm / 2.0
        height = f.goal_height_mm
        parts = []
        for side in (1, -1):
            (lx, ly), (rx_, ry_) = f.goal_post_centres(side)
            x_line, x_back = side * f.half_length_mm, side * (f.half_length_mm + f.goal_depth_mm)
            y_max = max(abs(ly), abs(ry_))
            for px, py in ((lx, ly), (rx_, ry_)):
                parts.append(("post", np.array([px, py, height / 2.0]), height / 2.0 + r,
                              (np.array([px, py]), r, height)))
            parts.append(("crossbar", np.array([x_line, 0.0, height - r]), y_max + r,
                          (np.array([x_line, -y_max, height - r]),
                           np.array([x_line, y_max, height - r]), r)))
            nets = [
                np.array([[x_back, -y_max, 0], [x_back, y_max, 0], [x_back, y_max, height],
                          [x_back, -y_max, height]], float),
                np.array([[x_line, y_max, 0], [x_back, y_max, 0], [x_back, y_max, height],
                          [x_line, y_max, height]], float),
                np.array([[x_line, -y_max, 0], [x_back, -y_max, 0], [x_back, -y_max, height],
                          [x_line, -y_max, height]], float),
                np.array([[x_line, -y_max, height], [x_back, -y_max, height],
                          [x_back, y_max, height], [x_line, y_max, height]], float),
            ]
            for quad in nets:
                centre = quad.mean(axis=0)
                radius = float(np.max(np.linalg.norm(quad - centre, axis=1)))
                parts.append(("net", centre, radius, quad))
        return parts

    # ----------------------------------------------------------------- ground
    def _draw_ground(self, image: np.ndarray, model: CameraModel, floor: np.ndarray) -> None:
        k = model.intrinsics
        mask = np.zeros((k.height_px, k.width_px), np.uint8)
        if not self._fill(mask, model, floor, 255):
            return
        texture = self._texture
        homography = model.ground_to_image_homography() @ texture.texel_to_field()
        warped = cv2.warpPerspective(texture.image_bgr, homography, (k.width_px, k.height_px),
                                     flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                                     borderValue=FLOOR_BGR)
        cv2.copyTo(warped, mask, image)

    # ----------------------------------------------------------------- polygons
    @staticmethod
    def _frustum_normals(k: CameraIntrinsics) -> np.ndarray:
        """Inward unit normals (camera frame) of the four side planes of the view."""
        left = (k.principal_x_px + 0.5) / k.focal_x_px
        right = (k.width_px - 0.5 - k.principal_x_px) / k.focal_x_px
        top = (k.principal_y_px + 0.5) / k.focal_y_px
        bottom = (k.height_px - 0.5 - k.principal_y_px) / k.focal_y_px
        normals = np.array([[left, -1, 0], [right, 1, 0], [top, 0, -1], [bottom, 0, 1]], float)
        return normals / np.linalg.norm(normals, axis=1, keepdims=True)

    def _sphere_in_view(self, model: CameraModel, centre_field: np.ndarray, radius: float) -> bool:
        centre = model.field_to_camera_points(centre_field)
        if centre[0] < NEAR_MM - radius:
            return False
        return bool(np.all(self._frustum @ centre > -radius))

    def _fill(self, image: np.ndarray, model: CameraModel, polygon_field: np.ndarray, colour,
              alpha: float = 1.0, exact: bool = False) -> bool:
        """Fill a planar convex polygon given in the field frame; False if unseen.

        OpenCV fills every pixel an edge touches (objects grow by about half a pixel all
        round: a ball of 2.5 px radius by 50% in area); ``exact`` insets the polygon by
        half a pixel first so that about the pixels whose centres lie inside are filled.
        Not for polygons that tile a surface (box faces, walls): seams would open.
        """
        return self._fill_camera(image, model, model.field_to_camera_points(polygon_field), colour,
                                 alpha, exact)

    def _fill_camera(self, image: np.ndarray, model: CameraModel, polygon_camera: np.ndarray,
                     colour, alpha: float = 1.0, exact: bool = False) -> bool:
        depth = polygon_camera[:, 0]
        if np.all(depth < NEAR_MM):
            return False
        if np.any(depth < NEAR_MM):
            polygon_camera = _clip_near(polygon_camera)
            if len(polygon_camera) < 3:
                return False
        pixels, _ = model.camera_to_pixel(polygon_camera, min_depth_mm=NEAR_MM * 0.5)
        return self._fill_pixels(image, pixels, colour, alpha, exact)

    @staticmethod
    def _fill_pixels(image: np.ndarray, pixels: np.ndarray, colour, alpha: float = 1.0,
                     exact: bool = False) -> bool:
        height, width = image.shape[:2]
        guard = 4.0 * max(width, height)
        if np.any(np.abs(pixels) > guard):
            pixels = _clip_rectangle(pixels, -guard, -guard, width + guard, height + guard)
            if len(pixels) < 3:
                return False
        if exact:
            hull = cv2.convexHull(pixels.astype(np.float32))[:, 0, :].astype(float)
            pixels = _inset_convex(hull, 0.5)
            if pixels is None:
                return False
        lo, hi = pixels.min(axis=0), pixels.max(axis=0)
        if hi[0] < -0.5 or hi[1] < -0.5 or lo[0] > width - 0.5 or lo[1] > height - 0.5:
            return False
        points = np.round(pixels * _SCALE).astype(np.int32)
        if alpha >= 1.0:
            cv2.fillConvexPoly(image, points, colour, cv2.LINE_8, _SHIFT)
            return True
        x0, y0 = max(int(math.floor(lo[0])), 0), max(int(math.floor(lo[1])), 0)
        x1, y1 = min(int(math.ceil(hi[0])) + 1, width), min(int(math.ceil(hi[1])) + 1, height)
        region = image[y0:y1, x0:x1]
        mask = np.zeros(region.shape[:2], np.uint8)
        offset = np.array([x0, y0], np.int32) << _SHIFT
        cv2.fillConvexPoly(mask, points - offset, 255, cv2.LINE_8, _SHIFT)
        covered = mask.astype(bool)
        blended = region[covered].astype(np.float32) * (1.0 - alpha) + np.float32(alpha) * np.array(
            colour, np.float32)
        region[covered] = np.rint(blended).astype(np.uint8)
        return True

    # ----------------------------------------------------------------- goals
    def _draw_post(self, image: np.ndarray, model: CameraModel, centre_xy: np.ndarray,
                   radius: float, height: float) -> None:
        """Silhouette of a vertical cylinder: its two tangent edges seen from the camera."""
        camera = model.position_field_mm
        to_post = centre_xy - camera[:2]
        distance = float(np.linalg.norm(to_post))
        if distance <= radius:
            return
        across = np.array([-to_post[1], to_post[0]]) / distance * radius
        a, b = centre_xy + across, centre_xy - across
        quad = np.array([[a[0], a[1], 0.0], [b[0], b[1], 0.0], [b[0], b[1], height],
                         [a[0], a[1], height]])
        self._fill(image, model, quad, POST_BGR, exact=True)

    def _draw_crossbar(self, image: np.ndarray, model: CameraModel, start: np.ndarray,
                       end: np.ndarray, radius: float) -> None:
        axis = (end - start) / np.linalg.norm(end - start)
        view = (start + end) / 2.0 - model.position_field_mm
        offset = np.cross(axis, view)
        norm = np.linalg.norm(offset)
        if norm < 1e-9:
            return
        offset *= radius / norm
        quad = np.array([start + offset, end + offset, end - offset, start - offset])
        self._fill(image, model, quad, POST_BGR, exact=True)

    # ----------------------------------------------------------------- ball
    def _draw_ball(self, image: np.ndarray, model: CameraModel, centre: np.ndarray) -> None:
        radius = self.field.ball_radius_mm
        camera = model.position_field_mm
        to_camera = camera - centre
        distance = float(np.linalg.norm(to_camera))
        if distance <= radius + NEAR_MM:
            return
        w = to_camera / distance
        e1, e2 = _orthonormal_basis(w)
        cap = radius / distance  # cosine of the visible cap's angular radius
        angles = 2.0 * math.pi * np.arange(_SILHOUETTE_POINTS) / _SILHOUETTE_POINTS
        ring = np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2
        limb = centre + radius * (cap * w + math.sqrt(1.0 - cap * cap) * ring)
        if not self._fill(image, model, limb, BALL_WHITE_BGR, exact=True):
            return
        # Print: pentagons of the ball frame, turned by rolling to the current position.
        rotation = _rolling_rotation(centre[0], centre[1], radius)
        patch_centres = _BALL_PATCHES @ rotation.T
        corners = _BALL_PATCH_CORNERS @ rotation.T  # (12, 5, 3) unit directions
        facing = patch_centres @ w
        for k in np.flatnonzero(facing > cap - math.sin(_BALL_PATCH_RADIUS_RAD)):
            directions = corners[k]
            along = directions @ w
            hidden = along < cap
            if np.any(hidden):  # fold hidden corners onto the limb
                tangential = directions[hidden] - along[hidden, None] * w
                tangential /= np.maximum(np.linalg.norm(tangential, axis=1, keepdims=True), 1e-12)
                directions = directions.copy()
                directions[hidden] = cap * w + math.sqrt(1.0 - cap * cap) * tangential
            self._fill(image, model, centre + radius * directions, BALL_BLACK_BGR, exact=True)

    # ----------------------------------------------------------------- robots
    def _robot_geometry(self, robot: RobotInScene) -> tuple[np.ndarray, np.ndarray]:
        """Reference point and box corners (B, 8, 3) of a robot in the field frame."""
        c, s = math.cos(robot.theta_rad), math.sin(robot.theta_rad)
        yaw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        corners = self._robot_corners
        reference = _ROBOT_REFERENCE
        if robot.fallen:  # pitched forward by 90 deg, lying on its front
            pitch = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
            corners = corners @ pitch.T
            lift = -corners[..., 2].min()
            corners = corners + np.array([0.0, 0.0, lift])
            reference = pitch @ reference + np.array([0.0, 0.0, lift])
        offset = np.array([robot.x_mm, robot.y_mm, 0.0])
        return yaw @ reference + offset, corners @ yaw.T + offset

    def _draw_robot(self, image: np.ndarray, model: CameraModel, robot: RobotInScene,
                    corners: np.ndarray) -> None:
        camera = model.position_field_mm
        boxes = len(corners)
        faces = corners[:, _BOX_FACES]  # (B, 6, 4, 3)
        face_centres = faces.mean(axis=2)
        centres = corners.mean(axis=1)
        normals = face_centres - centres[:, None]  # a box's face centre lies along its normal
        normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
        visible = np.einsum("bfk,bfk->bf", normals, camera - face_centres) > 0.0
        shade = 0.8 + 0.2 * np.clip(normals @ _LIGHT, 0.0, 1.0)
        base = np.array([self._box_colour(box[6], robot.jersey_bgr) for box in ROBOT_BOXES], float)
        colours = np.rint(base[:, None, :] * shade[..., None]).astype(int).tolist()  # (B, 6, 3)
        order = np.argsort(-np.linalg.norm(centres - camera, axis=1)).tolist()  # far boxes first
        visible_faces = [np.flatnonzero(visible[b]).tolist() for b in range(boxes)]
        corners_camera = model.field_to_camera_points(corners.reshape(-1, 3))
        height, width = image.shape[:2]
        if corners_camera[:, 0].min() >= NEAR_MM:  # common case: project all corners at once
            pixels, _ = model.camera_to_pixel(corners_camera)
            if np.abs(pixels).max() <= 4.0 * max(width, height):
                points = np.round(pixels * _SCALE).astype(np.int32).reshape(boxes, 8, 2)
                face_points = np.ascontiguousarray(points[:, _BOX_FACES])  # (B, 6, 4, 2)
                for b in order:
                    for f in visible_faces[b]:
                        cv2.fillConvexPoly(image, face_points[b, f], colours[b][f], cv2.LINE_8,
                                           _SHIFT)
                return
        corners_camera = corners_camera.reshape(boxes, 8, 3)
        for b in order:  # near or around the camera: clip face by face
            for f in visible_faces[b]:
                self._fill_camera(image, model, corners_camera[b, _BOX_FACES[f]], colours[b][f])

    @staticmethod
    def _box_colour(kind: str, jersey: tuple[int, int, int]) -> tuple[int, int, int]:
        if kind == "jersey":
            return tuple(jersey)
        return ROBOT_GREY_BGR if kind == "grey" else ROBOT_WHITE_BGR


# --------------------------------------------------------------------------- helpers
def _rolling_rotation(x_mm: float, y_mm: float, radius_mm: float) -> np.ndarray:
    """Orientation of a ball rolled from the origin along x, then along y (no slip)."""
    about_y, about_x = x_mm / radius_mm, -y_mm / radius_mm
    cy, sy = math.cos(about_y), math.sin(about_y)
    cx, sx = math.cos(about_x), math.sin(about_x)
    ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]])
    return rx @ ry


def _inset_convex(polygon: np.ndarray, distance: float) -> np.ndarray | None:
    """A convex polygon with every edge moved ``distance`` inwards; None if it vanishes."""
    edges = np.roll(polygon, -1, axis=0) - polygon
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    keep = lengths > 1e-9
    if keep.sum() < 3:
        return None
    polygon, edges, lengths = polygon[keep], edges[keep], lengths[keep]
    edges = np.roll(polygon, -1, axis=0) - polygon  # again, after dropping repeated points
    lengths = np.hypot(edges[:, 0], edges[:, 1])
    area2 = float(np.sum(polygon[:, 0] * np.roll(polygon[:, 1], -1)
                         - np.roll(polygon[:, 0], -1) * polygon[:, 1]))
    if abs(area2) < 1e-9:
        return None
    sign = 1.0 if area2 > 0.0 else -1.0
    normals = sign * np.column_stack([-edges[:, 1], edges[:, 0]]) / lengths[:, None]  # inward
    points = polygon + distance * normals  # a point of each moved edge line
    previous_points, previous_edges = np.roll(points, 1, axis=0), np.roll(edges, 1, axis=0)
    denominator = previous_edges[:, 0] * edges[:, 1] - previous_edges[:, 1] * edges[:, 0]
    delta = points - previous_points
    numerator = delta[:, 0] * edges[:, 1] - delta[:, 1] * edges[:, 0]
    parallel = np.abs(denominator) < 1e-12 * lengths * np.roll(lengths, 1)
    t = np.where(parallel, 1.0, numerator / np.where(parallel, 1.0, denominator))
    inset = np.where(parallel[:, None], points, previous_points + t[:, None] * previous_edges)
    new_edges = np.roll(inset, -1, axis=0) - inset
    if np.any(np.einsum("ij,ij->i", new_edges, edges) <= 0.0):
        return None  # an edge turned over: the polygon was thinner than 2 distance
    if np.any(inset < polygon.min(axis=0)) or np.any(inset > polygon.max(axis=0)):
        return None  # numerically degenerate (nearly parallel neighbours)
    return inset


def _clip_near(polygon: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman: the part of a polygon (camera frame) with x >= NEAR_MM."""
    out = []
    count = len(polygon)
    for i in range(count):
        p, q = polygon[i], polygon[(i + 1) % count]
        p_in, q_in = p[0] >= NEAR_MM, q[0] >= NEAR_MM
        if p_in:
            out.append(p)
        if p_in != q_in:
            out.append(p + (NEAR_MM - p[0]) / (q[0] - p[0]) * (q - p))
    return np.array(out).reshape(-1, 3)


def _clip_rectangle(polygon: np.ndarray, x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    """Sutherland-Hodgman against an axis-aligned rectangle (2D pixels)."""
    for axis, bound, keep_above in ((0, x0, True), (0, x1, False), (1, y0, True), (1, y1, False)):
        out = []
        count = len(polygon)
        for i in range(count):
            p, q = polygon[i], polygon[(i + 1) % count]
            p_in = p[axis] >= bound if keep_above else p[axis] <= bound
            q_in = q[axis] >= bound if keep_above else q[axis] <= bound
            if p_in:
                out.append(p)
            if p_in != q_in:
                out.append(p + (bound - p[axis]) / (q[axis] - p[axis]) * (q - p))
        polygon = np.array(out).reshape(-1, 2)
        if len(polygon) < 3:
            return polygon
    return polygon


# --------------------------------------------------------------------------- benchmark
def random_scene(rng: np.random.Generator, robots: int = 9, field: FieldDimensions = FIELD,
                 ) -> CameraScene:
    """A populated field: own robot anywhere on the carpet, ball and robots on the field."""
    hl, hw, border = field.half_length_mm, field.half_width_mm, field.border_mm
    colours = (JERSEY_BGR[TeamColour.BLUE], JERSEY_BGR[TeamColour.RED])
    others = tuple(RobotInScene(float(rng.uniform(-hl, hl)), float(rng.uniform(-hw, hw)),
                                float(rng.uniform(-math.pi, math.pi)), colours[i % 2],
                                bool(rng.random() < 0.1)) for i in range(robots))
    return CameraScene(
        float(rng.uniform(-hl - border / 2, hl + border / 2)),
        float(rng.uniform(-hw - border / 2, hw + border / 2)),
        float(rng.uniform(-math.pi, math.pi)),
        head_yaw_rad=float(rng.uniform(-1.0, 1.0)), head_pitch_rad=float(rng.uniform(-0.4, 0.5)),
        ball_field_mm=(float(rng.uniform(-hl, hl)), float(rng.uniform(-hw, hw)),
                       field.ball_radius_mm),
        robots=others)


def _resolution(resolution) -> tuple[int, int]:
    if isinstance(resolution, str):
        width, height = resolution.lower().split("x")
        return int(width), int(height)
    width, height = resolution
    return int(width), int(height)


def bench_render(resolution: tuple[int, int] | str = (320, 240), frames: int = 200, *,
                 seed: int = 0, **parameters) -> float:
    """Mean wall ms per rendered camera image (top and bottom alternating) on random
    populated scenes; extra keyword arguments go to CameraImageParameters."""
    if frames < 1:
        raise ValueError("frames must be >= 1")
    width, height = _resolution(resolution)
    renderer = CameraRenderer(CameraImageParameters(width_px=width, height_px=height, **parameters))
    rng = np.random.default_rng(seed)
    scenes = [random_scene(rng) for _ in range(frames)]
    renderer.render(scenes[0], "top", rng)  # warm-up (texture is built in the constructor)
    start = time.perf_counter()
    for index, scene in enumerate(scenes):
        renderer.render(scene, "top" if index % 2 == 0 else "bottom", rng)
    return (time.perf_counter() - start) * 1000.0 / frames
