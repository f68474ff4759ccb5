"""The meshcat 3D scene of a match, as meshcat commands (JSON) for a ``CommandHub``.

The browser runs meshcat's own viewer (three.js, its scene tree and its visibility
toggles); the commands are built with ``meshcat.geometry`` and sent over server-sent
events by the page ``static/view.html``, so no extra server process and no zmq round
trip per command. ``Scene3D.update(frame)`` sends only what changed since the last
frame (transforms, visibility, colours); the geometry is sent once.

Scene tree (every node can be hidden from meshcat's controls panel)::

    field/...                       carpet, lines, centre circle, goals with nets
    ball                            ground truth
    robots/<t>_<p>/body             Nao-like robot at its true pose, jersey number
    robots/<t>_<p>/body/head        turns with the commanded head yaw
    robots/<t>_<p>/body/head/camera_top, camera_bottom   camera frustums
    robots/<t>_<p>/belief_pose      the robot's own pose belief (translucent ghost)
    robots/<t>_<p>/belief_ball      the ball where the robot believes it
    links/<t>_<p>-<t>_<q>           team-message link: yellow when delivered, red when lost
    hypotheses/<t>_<p>/<i>          the self-locator's pose hypotheses (arrows, opacity by weight)
    covariance/<t>_<p>              2-sigma ellipse of x, y and a +-2-sigma heading wedge
    team_ball/<t>                   the team ball of team t (a ring, the freshest of its robots)
    tracked_robots/<t>_<p>/<i>      the robots robot t.p tracks (blocks in the tracked team's colour)

The last four are belief layers (``BELIEF_LAYERS``): the page reports their visibility
toggles (``/api/layers``) and a layer that is off costs nothing here. Their objects are
a pool per robot that grows to the most ever shown (at most ``MAX_SHOWN``) and is moved
and hidden, never re-created; ``belief_interval_s`` throttles them.
"""

from __future__ import annotations

import math
import threading
import time
from functools import lru_cache
from typing import Any

import cv2
import meshcat.geometry as g
import meshcat.transformations as tf
import numpy as np
import umsgpack

from dashboards.model import COVARIANCE_SIGMAS
from match_runtime.field import FIELD, FieldDimensions

MM = 1e-3
TEAM_COLOURS = {1: 0x1f5fd6, 2: 0xd62f1f}
JERSEY_COLOURS = {"blue": 0x1f5fd6, "red": 0xd62f1f, "yellow": 0xf2d21b, "black": 0x202020,
                  "white": 0xf4f4f4, "green": 0x1f9d3a, "orange": 0xf08a1c, "purple": 0x7d3cc8,
                  "brown": 0x7b4a24, "gray": 0x8a8a8a}
CARPET = 0x2e8b2e
WHITE = 0xffffff
BODY_GREY = 0xd8d8d8
BALL = 0xf0f0f0
LINK_LIT = 0xffd21f
LINK_LOST = 0xff2020
CIRCLE_SEGMENTS = 48
LINK_HEIGHT_M = 0.62
LINK_WIDTH_M = 0.025

# Nao H25 proportions (../shared/reference/spl-facts.md), m, robot frame (x forward, z up).
TORSO_HEIGHT_M = 0.32  # torso frame above the ground while walking (RobotTruth default)
HIP_OFFSET_Z = 0.085
HIP_OFFSET_Y = 0.050
NECK_OFFSET_Z = 0.1265
SHOULDER_OFFSET = (0.098, 0.100)  # y, z from the torso frame
UPPER_ARM = 0.105
LOWER_ARM = 0.056 + 0.058
CAMERAS = {  # name: (offset from the neck x, z in m; tilt down in rad; line colour)
    "camera_top": (0.05871, 0.06364, math.radians(1.2), 0x00e5ff),
    "camera_bottom": (0.05071, 0.01774, math.radians(39.7), 0xff66ff),
}
CAMERA_OPENING = (math.radians(54.7), math.radians(42.5))  # width, height (calibrated)
CAMERA_RANGE_M = 1.5  # frustum rays end here unless they hit the ground first

BELIEF_LAYERS = {"hypotheses": True, "covariance": True, "team_ball": True, "tracked_robots": False}  # shown at start
MAX_SHOWN = 12  # hypotheses (best first) and tracked robots drawn per robot
LAYER_Z_M = {"covariance": 0.008, "hypotheses": 0.012, "team_ball": 0.006, "tracked_robots": 0.025}
HYPOTHESIS_ARROW_M = 0.3
HEADING_WEDGE_M = 0.5
MAX_WEDGE_HALF_RAD = math.radians(85)  # a wider heading wedge says the same: heading unknown
TEAM_BALL_RING_M = (0.10, 0.14)  # inner, outer radius
TRACKED_BLOCK_M = 0.14  # a tracked robot: a small block of this side on the ground
UNKNOWN_TEAM = 0x9a9a9a


# --------------------------------------------------------------------------- commands
def _jsonable(value: Any, kind: str | None = None) -> Any:
    """meshcat's lowered commands with msgpack extension arrays turned into lists."""
    if isinstance(value, dict):
        return {k: _jsonable(v, value.get("type")) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, umsgpack.Ext):
        dtype = {"Float32Array": np.float32, "Uint32Array": np.uint32, "Int32Array": np.int32,
                 "Uint8Array": np.uint8}[kind]
        return np.frombuffer(value.data, dtype).tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def set_object(path: str, geometry_or_object: Any, material: Any = None) -> dict:
    if isinstance(geometry_or_object, g.Object):
        obj = geometry_or_object
    else:
        obj = g.Mesh(geometry_or_object, material if material is not None else g.MeshLambertMaterial())
    return {"type": "set_object", "path": path, "object": _jsonable(obj.lower())}


def set_transform(path: str, matrix: np.ndarray) -> dict:
    return {"type": "set_transform", "path": path,
            "matrix": [round(float(v), 5) for v in matrix.T.flatten()]}


def set_property(path: str, name: str, value: Any) -> dict:
    return {"type": "set_property", "path": path, "property": name, "value": value}


def delete(path: str) -> dict:
    return {"type": "delete", "path": path}


def pose_matrix(x_m: float, y_m: float, yaw: float, z_m: float = 0.0) -> np.ndarray:
    return tf.translation_matrix((x_m, y_m, z_m)) @ tf.rotation_matrix(yaw, [0, 0, 1])


def _lambert(colour: int, opacity: float = 1.0) -> g.MeshLambertMaterial:
    return g.MeshLambertMaterial(color=colour, opacity=opacity, transparent=opacity < 1.0)


def _rgba(colour: int, alpha: float = 1.0) -> list[float]:
    return [((colour >> 16) & 255) / 255, ((colour >> 8) & 255) / 255, (colour & 255) / 255, alpha]


class Sprite(g.Object):
    """A three.js sprite: always faces the camera (jersey numbers above the heads)."""
    _type = "Sprite"


class SpriteMaterial(g.GenericMaterial):
    _type = "SpriteMaterial"


@lru_cache(maxsize=64)
def number_png(number: int, colour: int, size: int = 128) -> bytes:
    """A jersey number: white digits on a disc of the team colour, transparent around."""
    image = np.zeros((size, size, 4), np.uint8)
    bgr = (colour & 255, (colour >> 8) & 255, (colour >> 16) & 255)
    centre = (size // 2, size // 2)
    cv2.circle(image, centre, size // 2 - 4, (255, 255, 255, 255), -1, cv2.LINE_AA)
    cv2.circle(image, centre, size // 2 - 10, (*bgr, 255), -1, cv2.LINE_AA)
    text = str(number)
    scale = 2.6 if len(text) == 1 else 1.9
    (w, h), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_DUPLEX, scale, 6)
    cv2.putText(image, text, ((size - w) // 2, (size + h) // 2), cv2.FONT_HERSHEY_DUPLEX, scale,
                (255, 255, 255, 255), 6, cv2.LINE_AA)
    ok, png = cv2.imencode(".png", image)
    assert ok
    return png.tobytes()


def number_texture(number: int, colour: int) -> g.ImageTexture:
    return g.ImageTexture(g.PngImage(number_png(number, colour)))


def _segments(points: list[tuple[tuple[float, float, float], tuple[float, float, float]]]) -> np.ndarray:
    return np.array([p for pair in points for p in pair], dtype=np.float32).T


# --------------------------------------------------------------------------- static scene
FIELD_TEXTURE_MM_PER_PX = 6.0


@lru_cache(maxsize=4)
def field_png(field: FieldDimensions = FIELD, mm_per_px: float = FIELD_TEXTURE_MM_PER_PX) -> bytes:
    """The carpet with every field line and mark, as one texture (one draw call in the
    browser instead of a hundred line boxes: a software-rendered browser pays per call)."""
    width_mm = field.length_mm + 2 * field.border_mm
    height_mm = field.width_mm + 2 * field.border_mm
    w, h = round(width_mm / mm_per_px), round(height_mm / mm_per_px)
    image = np.zeros((h, w, 3), np.uint8)
    image[:] = (CARPET & 255, (CARPET >> 8) & 255, (CARPET >> 16) & 255)

    def px(x_mm: float, y_mm: float) -> tuple[int, int]:
        return (round((x_mm + width_mm / 2) / mm_per_px), round((height_mm / 2 - y_mm) / mm_per_px))

    thickness = max(1, round(field.line_width_mm / mm_per_px))
    white = (255, 255, 255)
    for (x1, y1), (x2, y2) in field.line_segments():
        cv2.line(image, px(x1, y1), px(x2, y2), white, thickness, cv2.LINE_AA)
    cv2.circle(image, px(0, 0), round(field.centre_circle_diameter_mm / 2 / mm_per_px), white, thickness, cv2.LINE_AA)
    half_mark = field.penalty_mark_size_mm / 2
    for x, y in (field.penalty_mark(-1), field.penalty_mark(1), (0.0, 0.0)):
        cv2.line(image, px(x - half_mark, y), px(x + half_mark, y), white, thickness, cv2.LINE_AA)
        cv2.line(image, px(x, y - half_mark), px(x, y + half_mark), white, thickness, cv2.LINE_AA)
    ok, png = cv2.imencode(".png", image)
    assert ok
    return png.tobytes()


def field_commands(field: FieldDimensions = FIELD) -> list[dict]:
    out: list[dict] = []

    def box(path: str, size: tuple[float, float, float], centre: tuple[float, float, float], colour: int,
            yaw: float = 0.0, opacity: float = 1.0) -> None:
        out.append(set_object(path, g.Box(list(size)), _lambert(colour, opacity)))
        out.append(set_transform(path, tf.translation_matrix(centre) @ tf.rotation_matrix(yaw, [0, 0, 1])))

    carpet = ((field.length_mm + 2 * field.border_mm) * MM, (field.width_mm + 2 * field.border_mm) * MM, 0.01)
    texture = g.ImageTexture(g.PngImage(field_png(field)))
    out.append(set_object("/meshcat/field/carpet", g.Box(list(carpet)),
                          g.MeshLambertMaterial(color=WHITE, map=texture)))
    out.append(set_transform("/meshcat/field/carpet", tf.translation_matrix((0, 0, -0.005))))
    post_r = field.goal_post_diameter_mm / 2 * MM
    height = field.goal_height_mm * MM
    depth = field.goal_depth_mm * MM
    width = field.goal_inner_width_mm * MM + 4 * post_r
    for side in (-1, 1):
        goal = f"/meshcat/field/goal{'_plus' if side > 0 else '_minus'}"
        for index, (x, y) in enumerate(field.goal_post_centres(side)):
            out.append(set_object(f"{goal}/post{index}", g.Cylinder(height, post_r), _lambert(WHITE)))
            out.append(set_transform(f"{goal}/post{index}", tf.translation_matrix((x * MM, y * MM, height / 2))
                                     @ tf.rotation_matrix(math.pi / 2, [1, 0, 0])))
        x_goal = side * field.half_length_mm * MM
        box(f"{goal}/crossbar", (2 * post_r, width, 2 * post_r), (x_goal, 0, height), WHITE)
        net = 0xeeeeee
        box(f"{goal}/net_back", (0.01, width, height), (x_goal + side * depth, 0, height / 2), net, opacity=0.35)
        box(f"{goal}/net_top", (depth, width, 0.01), (x_goal + side * depth / 2, 0, height), net, opacity=0.35)
        for index, y in enumerate((-width / 2, width / 2)):
            box(f"{goal}/net_side{index}", (depth, 0.01, height), (x_goal + side * depth / 2, y, height / 2),
                net, opacity=0.35)
    return out


def robot_commands(path: str, team: int, player: int, colour: int) -> list[dict]:
    """A Nao-like robot from primitives, standing on its robot frame's origin."""
    out: list[dict] = []
    body = f"{path}/body"
    hip_z = TORSO_HEIGHT_M - HIP_OFFSET_Z
    neck_z = TORSO_HEIGHT_M + NECK_OFFSET_Z

    def part(name: str, geometry: Any, material: Any, matrix: np.ndarray) -> None:
        out.append(set_object(f"{body}/{name}", geometry, material))
        out.append(set_transform(f"{body}/{name}", matrix))

    grey, jersey = _lambert(BODY_GREY), _lambert(colour)
    for side, y in (("l", HIP_OFFSET_Y), ("r", -HIP_OFFSET_Y)):
        part(f"foot_{side}", g.Box([0.15, 0.08, 0.03]), grey, tf.translation_matrix((0.025, y, 0.015)))
        part(f"shin_{side}", g.Box([0.055, 0.055, 0.095]), grey, tf.translation_matrix((0.005, y, 0.03 + 0.0475)))
        part(f"thigh_{side}", g.Box([0.06, 0.06, 0.1]), grey,
             tf.translation_matrix((0.0, y, hip_z - 0.05)) @ tf.rotation_matrix(-0.2, [0, 1, 0]))
    part("pelvis", g.Box([0.07, 0.14, 0.05]), grey, tf.translation_matrix((0, 0, hip_z + 0.01)))
    part("torso", g.Box([0.1, 0.14, 0.16]), jersey, tf.translation_matrix((-0.005, 0, TORSO_HEIGHT_M + 0.03)))
    part("chest", g.Box([0.02, 0.1, 0.06]), grey, tf.translation_matrix((0.047, 0, TORSO_HEIGHT_M + 0.065)))
    shoulder_y, shoulder_z = SHOULDER_OFFSET
    for side, sign in (("l", 1), ("r", -1)):
        y = sign * shoulder_y
        part(f"shoulder_{side}", g.Sphere(0.035), grey, tf.translation_matrix((0, y, TORSO_HEIGHT_M + shoulder_z)))
        part(f"upper_arm_{side}", g.Cylinder(UPPER_ARM, 0.024), grey,
             tf.translation_matrix((0, y, TORSO_HEIGHT_M + shoulder_z - UPPER_ARM / 2))
             @ tf.rotation_matrix(math.pi / 2, [1, 0, 0]))
        part(f"lower_arm_{side}", g.Cylinder(LOWER_ARM, 0.021), grey,
             tf.translation_matrix((0.04, y, TORSO_HEIGHT_M + shoulder_z - UPPER_ARM - 0.03))
             @ tf.rotation_matrix(math.pi / 2 - 0.8, [0, 1, 0]) @ tf.rotation_matrix(math.pi / 2, [1, 0, 0]))
    number = number_texture(player, colour)
    for name, x in (("number_back", -0.0565), ("number_front", 0.0575)):
        part(name, g.Box([0.002, 0.075, 0.075]),
             g.MeshBasicMaterial(color=WHITE, map=number, transparent=True),
             tf.translation_matrix((x, 0, TORSO_HEIGHT_M + 0.01 if name == "number_back" else TORSO_HEIGHT_M - 0.01)))
    out.append(set_object(f"{body}/number", Sprite(g.Box([0.01, 0.01, 0.01]),
                                                   SpriteMaterial(color=WHITE, map=number_texture(player, colour),
                                                                  transparent=True))))
    out.append(set_transform(f"{body}/number", tf.translation_matrix((0, 0, neck_z + 0.22))
                             @ np.diag([0.2, 0.2, 0.2, 1.0])))
    head = f"{body}/head"
    out.append(set_transform(head, tf.translation_matrix((0, 0, neck_z))))
    out.append(set_object(f"{head}/skull", g.Ellipsoid([0.06, 0.058, 0.062]), _lambert(BODY_GREY)))
    out.append(set_transform(f"{head}/skull", tf.translation_matrix((0, 0, 0.06))))
    out.append(set_object(f"{head}/visor", g.Box([0.02, 0.09, 0.03]), _lambert(0x222222)))
    out.append(set_transform(f"{head}/visor", tf.translation_matrix((0.05, 0, 0.07))))
    for side, y in (("l", 0.058), ("r", -0.058)):
        out.append(set_object(f"{head}/ear_{side}", g.Cylinder(0.012, 0.03), _lambert(colour)))
        out.append(set_transform(f"{head}/ear_{side}", tf.translation_matrix((0, y, 0.055))))
    for name, (cx, cz, tilt, line_colour) in CAMERAS.items():
        out.append(set_object(f"{head}/{name}", g.LineSegments(
            g.PointsGeometry(frustum_segments(neck_z, cx, cz, tilt)), g.LineBasicMaterial(color=line_colour))))
    return out


def frustum_segments(neck_z: float, cx: float, cz: float, tilt: float) -> np.ndarray:
    """Frustum lines in the neck frame: four corner rays (ending on the ground or at
    ``CAMERA_RANGE_M``) and the outline through their ends."""
    origin = np.array([cx, 0.0, cz])
    half_w, half_h = CAMERA_OPENING[0] / 2, CAMERA_OPENING[1] / 2
    ends = []
    for sy, sz in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
        direction = np.array([1.0, sy * math.tan(half_w), sz * math.tan(half_h)])
        pitch = tf.rotation_matrix(tilt, [0, 1, 0])[:3, :3]  # positive about y tilts down
        direction = pitch @ direction
        direction /= np.linalg.norm(direction)
        length = CAMERA_RANGE_M
        height = neck_z + cz
        if direction[2] < 0:
            length = min(length, height / -direction[2])
        ends.append(origin + length * direction)
    pairs = [(tuple(origin), tuple(end)) for end in ends]
    pairs += [(tuple(ends[i]), tuple(ends[(i + 1) % 4])) for i in range(4)]
    return _segments(pairs)


def ghost_commands(path: str, colour: int) -> list[dict]:
    """A translucent silhouette with a heading arrow: the robot's own pose belief."""
    out = []
    material = _lambert(colour, 0.3)
    for name, geometry, centre in (
            ("legs", g.Box([0.08, 0.16, 0.24]), (0, 0, 0.12)),
            ("torso", g.Box([0.1, 0.14, 0.17]), (0, 0, 0.33)),
            ("head", g.Sphere(0.06), (0, 0, 0.5))):
        out.append(set_object(f"{path}/{name}", geometry, material))
        out.append(set_transform(f"{path}/{name}", tf.translation_matrix(centre)))
    out.append(set_object(f"{path}/heading", g.Box([0.3, 0.03, 0.01]), _lambert(colour, 0.7)))
    out.append(set_transform(f"{path}/heading", tf.translation_matrix((0.15, 0, 0.006))))
    return out


def _flat(points_xy: list[tuple[float, float]], faces: list[tuple[int, int, int]]) -> g.TriangularMeshGeometry:
    return g.TriangularMeshGeometry(np.array([(x, y, 0.0) for x, y in points_xy]), np.array(faces))


@lru_cache(maxsize=4)
def arrow_geometry(length_m: float = HYPOTHESIS_ARROW_M) -> g.TriangularMeshGeometry:
    """A flat arrow on the ground from its origin along +x (a pose hypothesis)."""
    shaft, head_w, head_l = 0.012, 0.05, 0.1
    points = [(0, -shaft), (length_m - head_l, -shaft), (length_m - head_l, shaft), (0, shaft),
              (length_m - head_l, -head_w), (length_m, 0), (length_m - head_l, head_w)]
    return _flat(points, [(0, 1, 2), (0, 2, 3), (4, 5, 6)])


@lru_cache(maxsize=4)
def ring_geometry(inner_m: float, outer_m: float, segments: int = CIRCLE_SEGMENTS) -> g.TriangularMeshGeometry:
    """A flat annulus around the origin (the team ball)."""
    points, faces = [], []
    for index in range(segments):
        angle = 2 * math.pi * index / segments
        points += [(inner_m * math.cos(angle), inner_m * math.sin(angle)),
                   (outer_m * math.cos(angle), outer_m * math.sin(angle))]
        a, b, c, d = 2 * index, 2 * index + 1, (2 * index + 2) % (2 * segments), (2 * index + 3) % (2 * segments)
        faces += [(a, b, d), (a, d, c)]
    return _flat(points, faces)


def covariance_commands(path: str, colour: int) -> list[dict]:
    """A unit circle (scaled to the ellipse by its transform) and a heading wedge: two unit
    rays to (1, +-1), scaled to (L cos a, L sin a) they open +-a."""
    circle = [(math.cos(2 * math.pi * i / CIRCLE_SEGMENTS), math.sin(2 * math.pi * i / CIRCLE_SEGMENTS), 0.0)
              for i in range(CIRCLE_SEGMENTS)]
    material = g.LineBasicMaterial(color=colour)
    return [set_object(f"{path}/ellipse", g.LineLoop(g.PointsGeometry(np.array(circle, np.float32).T), material)),
            set_object(f"{path}/wedge", g.LineSegments(
                g.PointsGeometry(_segments([((0, 0, 0), (1, 1, 0)), ((0, 0, 0), (1, -1, 0))])), material))]


def planar_matrix(x_m: float, y_m: float, yaw: float, z_m: float = 0.0, sx: float = 1.0,
                  sy: float = 1.0) -> list[float]:
    """``set_transform``'s column-major matrix of translation @ yaw @ scale(sx, sy, 1),
    without numpy (the belief layers move many small objects per frame)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return [round(v, 4) for v in (c * sx, s * sx, 0.0, 0.0, -s * sy, c * sy, 0.0, 0.0,
                                  0.0, 0.0, 1.0, 0.0, x_m, y_m, z_m, 1.0)]


def link_matrix(a: tuple[float, float], b: tuple[float, float]) -> np.ndarray:
    """The unit link (x from 0 to 1) stretched from a to b, shifted sideways so the two
    directions of a pair show as two lines."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    length = max(math.hypot(dx, dy), 1e-3)
    angle = math.atan2(dy, dx)
    side = 0.04
    ox, oy = side * math.sin(angle), -side * math.cos(angle)
    return (tf.translation_matrix((a[0] + ox, a[1] + oy, LINK_HEIGHT_M)) @ tf.rotation_matrix(angle, [0, 0, 1])
            @ np.diag([length, 1.0, 1.0, 1.0]))


# --------------------------------------------------------------------------- dynamic scene
class Scene3D:
    """Turns frames (``dashboards.model`` form) into the commands that changed."""

    def __init__(self, hub, field: FieldDimensions = FIELD, belief_interval_s: float = 0.0) -> None:
        self.hub = hub
        self.belief_interval_s = belief_interval_s
        self.layers = dict(BELIEF_LAYERS)
        self._lock = threading.Lock()  # ``update`` (pump thread) against ``set_layers`` (web threads)
        self._beliefs_drawn = -math.inf
        self._robots: set[str] = set()
        self._links: set[str] = set()
        self._slots: dict[str, int] = {}  # pool path -> objects created under it
        self._sent: dict[tuple[str, str], Any] = {}
        self._jerseys: dict[str, int] = {}
        commands = field_commands(field)
        commands.append(set_object("/meshcat/ball", g.Sphere(field.ball_radius_mm * MM), _lambert(BALL)))
        commands.append(set_transform("/meshcat/ball", tf.translation_matrix((0, 0, field.ball_radius_mm * MM))))
        commands += [
            set_property("/Cameras/default/rotated/<object>", "position", [0.0, 5.5, 6.5]),
            set_property("/Grid", "visible", False),
            set_property("/Axes", "visible", False),
        ]
        for layer, shown in self.layers.items():
            self._visible(commands, f"/meshcat/{layer}", shown)
        hub.push(commands)

    def set_layers(self, changes: Any) -> dict[str, bool]:
        """Switch belief layers on or off (``{"hypotheses": false}``, from the page's
        visibility toggles); returns every layer's state. Raises ValueError on other input."""
        if not isinstance(changes, dict) or not all(
                name in self.layers and isinstance(on, bool) for name, on in changes.items()):
            raise ValueError(f"expected {{layer: true|false}} with layers {', '.join(self.layers)}")
        out: list[dict] = []
        with self._lock:
            for name, on in changes.items():
                if on and not self.layers[name]:
                    self._beliefs_drawn = -math.inf  # drawn on the next update, not after the throttle
                self.layers[name] = on
                self._visible(out, f"/meshcat/{name}", on)
            self.hub.push(out)
            return dict(self.layers)

    def _change(self, out: list[dict], key: tuple[str, str], value: Any, command: dict) -> None:
        if self._sent.get(key) != value:
            self._sent[key] = value
            out.append(command)

    def _transform(self, out: list[dict], path: str, matrix: np.ndarray) -> None:
        command = set_transform(path, matrix)
        self._change(out, ("T", path), command["matrix"], command)

    def _visible(self, out: list[dict], path: str, visible: bool) -> None:
        self._change(out, ("V", path), visible, set_property(path, "visible", visible))

    def _add_robot(self, out: list[dict], name: str, team: int, player: int) -> None:
        colour = TEAM_COLOURS.get(team, WHITE)
        path = f"/meshcat/robots/{name.replace('.', '_')}"
        out += robot_commands(path, team, player, colour)
        out += ghost_commands(f"{path}/belief_pose", colour)
        out.append(set_object(f"{path}/belief_ball", g.Sphere(0.06), _lambert(colour, 0.45)))
        self._robots.add(name)
        self._jerseys[name] = colour

    def _pool(self, out: list[dict], path: str, count: int, make: Any) -> int:
        """At least ``count`` objects ``path/<i>`` (``make(path_i)`` gives the commands of a
        new one); returns how many there are."""
        have = self._slots.get(path, 0)
        for index in range(have, count):
            out += make(f"{path}/{index}")
        self._slots[path] = max(have, count)
        return self._slots[path]

    def _planar(self, out: list[dict], path: str, *args: float) -> None:
        matrix = planar_matrix(*args)
        self._change(out, ("T", path), matrix, {"type": "set_transform", "path": path, "matrix": matrix})

    def _colour(self, out: list[dict], path: str, colour: int, alpha: float) -> None:
        self._change(out, ("C", path), (colour, alpha), set_property(path, "color", _rgba(colour, alpha)))

    def _markers(self, out: list[dict], path: str, entries: list, make: Any, place: Any) -> None:
        """The first ``MAX_SHOWN`` entries on the pool ``path`` (``place(slot, entry)``), the
        rest of the pool hidden."""
        shown = entries[:MAX_SHOWN]
        for index in range(self._pool(out, path, len(shown), make)):
            slot = f"{path}/{index}"
            self._visible(out, slot, index < len(shown))
            if index < len(shown):
                place(slot, shown[index])

    def _hypotheses(self, out: list[dict], path: str, hypotheses: list, colour: int) -> None:
        def place(slot: str, hypothesis: list) -> None:
            x, y, theta, weight = hypothesis
            self._planar(out, slot, x * MM, y * MM, theta, LAYER_Z_M["hypotheses"])
            self._colour(out, slot, colour, round(20 * (0.15 + 0.85 * min(1.0, max(0.0, weight)))) / 20)

        self._markers(out, path, hypotheses, lambda slot: [set_object(
            slot, arrow_geometry(), g.MeshBasicMaterial(color=colour, transparent=True, opacity=0.5))], place)

    def _covariance(self, out: list[dict], path: str, belief: dict, colour: int) -> None:
        pose, ellipse, std = belief.get("pose"), belief.get("ellipse"), belief.get("std")
        self._pool(out, path, 1, lambda _slot: covariance_commands(path, colour))
        self._visible(out, path, pose is not None and ellipse is not None)
        if pose is None or ellipse is None:
            return
        x, y, z = pose[0] * MM, pose[1] * MM, LAYER_Z_M["covariance"]
        major, minor, angle = ellipse
        self._planar(out, f"{path}/ellipse", x, y, angle, z, max(major, 1.0) * MM, max(minor, 1.0) * MM)
        half = min(MAX_WEDGE_HALF_RAD, max(0.01, COVARIANCE_SIGMAS * std[2]))
        self._planar(out, f"{path}/wedge", x, y, pose[2], z, HEADING_WEDGE_M * math.cos(half),
                     HEADING_WEDGE_M * math.sin(half))

    def _tracked(self, out: list[dict], path: str, tracked: list) -> None:
        def place(slot: str, robot: list) -> None:
            x, y, team = robot
            self._planar(out, slot, x * MM, y * MM, 0.0, LAYER_Z_M["tracked_robots"])
            self._colour(out, slot, TEAM_COLOURS.get(team, UNKNOWN_TEAM), 0.6)

        self._markers(out, path, tracked, lambda slot: [set_object(
            slot, g.Box([TRACKED_BLOCK_M, TRACKED_BLOCK_M, TRACKED_BLOCK_M / 3]), _lambert(UNKNOWN_TEAM, 0.6))], place)

    def _team_balls(self, out: list[dict], robots: dict, balls: dict) -> None:
        for team in sorted({robot.get("team") for robot in robots.values()} - {None}):
            path = f"/meshcat/team_ball/{team}"
            colour = TEAM_COLOURS.get(team, WHITE)
            self._pool(out, path, 1, lambda _slot: [set_object(path, ring_geometry(*TEAM_BALL_RING_M),
                                                               g.MeshBasicMaterial(color=colour, transparent=True,
                                                                                   opacity=0.85))])
            ball = (balls.get(str(team)) or {}).get("ball")
            self._visible(out, path, ball is not None)
            if ball is not None:
                self._planar(out, path, ball[0] * MM, ball[1] * MM, 0.0, LAYER_Z_M["team_ball"])

    def _beliefs(self, out: list[dict], frame: dict) -> None:
        """The belief layers that are on (the rest costs nothing)."""
        robots = frame.get("robots", {})
        for name, robot in robots.items():
            belief = robot.get("belief") or {}
            node = name.replace(".", "_")
            colour = TEAM_COLOURS.get(robot.get("team"), WHITE)
            if self.layers["hypotheses"]:
                self._hypotheses(out, f"/meshcat/hypotheses/{node}", belief.get("hypotheses") or [], colour)
            if self.layers["covariance"]:
                self._covariance(out, f"/meshcat/covariance/{node}", belief, colour)
            if self.layers["tracked_robots"]:
                self._tracked(out, f"/meshcat/tracked_robots/{node}", belief.get("robots") or [])
        if self.layers["team_ball"]:
            self._team_balls(out, robots, frame.get("team_balls") or {})

    def update(self, frame: dict) -> int:
        """Push the commands for ``frame``; returns how many were sent."""
        with self._lock:
            return self._update(frame)

    def _update(self, frame: dict) -> int:
        out: list[dict] = []
        ball = frame.get("ball")
        if ball is not None:
            self._transform(out, "/meshcat/ball", tf.translation_matrix(np.array(ball[:3]) * MM))
        positions: dict[str, tuple[float, float]] = {}
        for name, robot in frame.get("robots", {}).items():
            team, player = (int(part) for part in name.split("."))
            if name not in self._robots:
                self._add_robot(out, name, team, player)
            path = f"/meshcat/robots/{name.replace('.', '_')}"
            truth = robot.get("truth")
            if truth is not None:
                x, y, theta = truth["pose"]
                positions[name] = (x * MM, y * MM)
                matrix = pose_matrix(x * MM, y * MM, theta)
                if truth.get("fallen"):
                    matrix = matrix @ tf.translation_matrix((0, 0, 0.06)) @ tf.rotation_matrix(math.pi / 2, [0, 1, 0])
                self._transform(out, f"{path}/body", matrix)
            jersey = robot.get("jersey_colour")
            if jersey is not None and self._jerseys.get(name) != jersey:
                self._jerseys[name] = jersey
                out.append(set_property(f"{path}/body/torso", "color", _rgba(jersey)))
            yaw = robot.get("head_yaw")
            pitch = robot.get("head_pitch") or 0.0
            self._transform(out, f"{path}/body/head",
                            tf.translation_matrix((0, 0, TORSO_HEIGHT_M + NECK_OFFSET_Z))
                            @ tf.rotation_matrix(yaw or 0.0, [0, 0, 1]) @ tf.rotation_matrix(pitch, [0, 1, 0]))
            for camera in CAMERAS:  # where the head looks is unknown without its yaw: no frustum
                self._visible(out, f"{path}/body/head/{camera}", yaw is not None)
            belief = robot.get("belief")
            pose = belief.get("pose") if belief else None
            self._visible(out, f"{path}/belief_pose", pose is not None)
            if pose is not None:
                self._transform(out, f"{path}/belief_pose", pose_matrix(pose[0] * MM, pose[1] * MM, pose[2]))
            ball_belief = belief.get("ball") if belief else None
            self._visible(out, f"{path}/belief_ball", ball_belief is not None)
            if ball_belief is not None:
                self._transform(out, f"{path}/belief_ball",
                                tf.translation_matrix((ball_belief[0] * MM, ball_belief[1] * MM, 0.06)))
        for link in frame.get("links", []):
            a, b = positions.get(link["from"]), positions.get(link["to"])
            name = f"{link['from'].replace('.', '_')}-{link['to'].replace('.', '_')}"
            path = f"/meshcat/links/{name}"
            if name not in self._links:
                out.append(set_object(f"{path}/bar", g.Box([1.0, LINK_WIDTH_M, LINK_WIDTH_M]), _lambert(LINK_LIT)))
                out.append(set_transform(f"{path}/bar", tf.translation_matrix((0.5, 0, 0))))
                self._links.add(name)
            state = link.get("state", "idle")
            shown = state != "idle" and a is not None and b is not None
            self._visible(out, path, shown)
            if shown:
                self._transform(out, path, link_matrix(a, b))
                colour = LINK_LOST if state == "lost" else LINK_LIT
                self._change(out, ("C", path), colour, set_property(f"{path}/bar", "color", _rgba(colour)))
        now = time.monotonic()
        if any(self.layers.values()) and now - self._beliefs_drawn >= self.belief_interval_s:
            self._beliefs_drawn = now
            self._beliefs(out, frame)
        self.hub.push(out)
        return len(out)
