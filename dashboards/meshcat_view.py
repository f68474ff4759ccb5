"""``spl view``: meshcat live 3D view of a running match, from the ground-truth key.

The view keeps only the newest ground truth and redraws at most ``MAX_FPS`` times a
second, so it never slows the match down: frames are dropped, nothing blocks.
The meshcat server runs as this process's child and dies with it.
"""

from __future__ import annotations

import ctypes
import math
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import meshcat
import meshcat.geometry as g
import meshcat.transformations as tf
import numpy as np
import zenoh

from match_runtime import codec
from match_runtime import messages as m
from match_runtime.config import MatchConfig
from match_runtime.field import FIELD, FieldDimensions
from match_runtime.keys import KeySpace
from match_runtime.transport import decoding_handler

MAX_FPS = 20.0
TEAM_COLOURS = {1: 0x1f5fd6, 2: 0xd62f1f}
CARPET = 0x2e8b2e
WHITE = 0xffffff
BALL = 0xf0f0f0
CIRCLE_SEGMENTS = 48
ROBOT_BODY_M = (0.12, 0.2, 0.3)  # torso box x, y, z
ROBOT_HIP_HEIGHT_M = 0.33
PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def start_meshcat_server() -> tuple[subprocess.Popen, str, str]:
    """The meshcat server as a child that gets SIGTERM when this process dies."""
    server = subprocess.Popen([sys.executable, "-u", "-m", "meshcat.servers.zmqserver"],
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                              preexec_fn=_die_with_parent)
    urls: dict[str, str] = {}
    while len(urls) < 2:
        line = server.stdout.readline().decode()
        if not line:
            raise RuntimeError("the meshcat server exited before printing its URLs")
        found = re.match(r"(zmq_url|web_url)=(\S+)", line.strip())
        if found:
            urls[found.group(1)] = found.group(2)
    return server, urls["zmq_url"], urls["web_url"]


def _box(vis: meshcat.Visualizer, path: str, size_m: tuple[float, float, float],
         centre_m: tuple[float, float, float], colour: int, yaw_rad: float = 0.0) -> None:
    vis[path].set_object(g.Box(list(size_m)), g.MeshLambertMaterial(color=colour))
    pose = tf.translation_matrix(centre_m) @ tf.rotation_matrix(yaw_rad, [0, 0, 1])
    vis[path].set_transform(pose)


def draw_field(vis: meshcat.Visualizer, field: FieldDimensions = FIELD) -> None:
    mm = 1e-3
    carpet = ((field.length_mm + 2 * field.border_mm) * mm, (field.width_mm + 2 * field.border_mm) * mm, 0.01)
    _box(vis, "field/carpet", carpet, (0, 0, -0.005), CARPET)
    line_w = field.line_width_mm * mm
    for index, ((x1, y1), (x2, y2)) in enumerate(field.line_segments()):
        length = math.hypot(x2 - x1, y2 - y1) * mm + line_w
        yaw = math.atan2(y2 - y1, x2 - x1)
        _box(vis, f"field/lines/{index}", (length, line_w, 0.002),
             ((x1 + x2) / 2 * mm, (y1 + y2) / 2 * mm, 0.001), WHITE, yaw)
    radius = field.centre_circle_diameter_mm / 2 * mm
    chord = 2 * radius * math.sin(math.pi / CIRCLE_SEGMENTS) + line_w / 2
    for index in range(CIRCLE_SEGMENTS):
        angle = 2 * math.pi * (index + 0.5) / CIRCLE_SEGMENTS
        _box(vis, f"field/circle/{index}", (line_w, chord, 0.002),
             (radius * math.cos(angle), radius * math.sin(angle), 0.001), WHITE, angle)
    post_r = field.goal_post_diameter_mm / 2 * mm
    height = field.goal_height_mm * mm
    for side in (-1, 1):
        for index, (x, y) in enumerate(field.goal_post_centres(side)):
            vis[f"field/goal{side}/post{index}"].set_object(
                g.Cylinder(height, post_r), g.MeshLambertMaterial(color=WHITE))
            vis[f"field/goal{side}/post{index}"].set_transform(
                tf.translation_matrix((x * mm, y * mm, height / 2)) @ tf.rotation_matrix(math.pi / 2, [1, 0, 0]))
        width = field.goal_inner_width_mm * mm + 4 * post_r
        x_goal = side * field.half_length_mm * mm
        _box(vis, f"field/goal{side}/crossbar", (2 * post_r, width, 2 * post_r), (x_goal, 0, height), WHITE)
        depth = field.goal_depth_mm * mm
        _box(vis, f"field/goal{side}/net", (0.01, width, height),
             (x_goal + side * depth, 0, height / 2), 0x999999)


class MeshcatView:
    def __init__(self, session: zenoh.Session, config: MatchConfig, vis: meshcat.Visualizer) -> None:
        self.vis = vis
        self.keys = KeySpace(config.match_id)
        self.drops = codec.DropCounter()
        self._latest: m.GroundTruth | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._drawn_robots: set[tuple[int, int]] = set()
        draw_field(vis)
        vis["ball"].set_object(g.Sphere(FIELD.ball_radius_mm * 1e-3), g.MeshLambertMaterial(color=BALL))
        self._truth_sub = session.declare_subscriber(
            self.keys.ground_truth, decoding_handler(codec.GROUND_TRUTH, self.drops, self._on_truth))
        self._status_sub = session.declare_subscriber(
            self.keys.match_status, decoding_handler(codec.MATCH_STATUS, self.drops, self._on_status))

    def _on_truth(self, _key: str, truth: m.GroundTruth) -> None:
        with self._lock:
            self._latest = truth

    def _on_status(self, _key: str, status: m.MatchStatus) -> None:
        if status.finished:
            self._stop.set()

    def stop(self) -> None:
        self._stop.set()

    def _robot(self, robot: m.RobotTruth) -> None:
        path = f"robots/{robot.team}_{robot.player}"
        if (robot.team, robot.player) not in self._drawn_robots:
            colour = TEAM_COLOURS.get(robot.team, WHITE)
            sx, sy, sz = ROBOT_BODY_M
            self.vis[f"{path}/torso"].set_object(g.Box([sx, sy, sz]), g.MeshLambertMaterial(color=colour))
            self.vis[f"{path}/torso"].set_transform(tf.translation_matrix((0, 0, ROBOT_HIP_HEIGHT_M + sz / 2)))
            self.vis[f"{path}/head"].set_object(g.Sphere(0.06), g.MeshLambertMaterial(color=WHITE))
            self.vis[f"{path}/head"].set_transform(tf.translation_matrix((0, 0, ROBOT_HIP_HEIGHT_M + sz + 0.07)))
            for side, y in (("l", 0.05), ("r", -0.05)):
                self.vis[f"{path}/leg_{side}"].set_object(g.Box([0.08, 0.07, ROBOT_HIP_HEIGHT_M]),
                                                          g.MeshLambertMaterial(color=WHITE))
                self.vis[f"{path}/leg_{side}"].set_transform(tf.translation_matrix((0, y, ROBOT_HIP_HEIGHT_M / 2)))
            self._drawn_robots.add((robot.team, robot.player))
        pose = robot.pose_field
        transform = tf.translation_matrix((pose.x_mm * 1e-3, pose.y_mm * 1e-3, 0)) @ \
            tf.rotation_matrix(pose.theta_rad, [0, 0, 1])
        if robot.fallen:
            transform = transform @ tf.rotation_matrix(math.pi / 2, [0, 1, 0])
        self.vis[path].set_transform(transform)

    def run(self) -> None:
        shown_tick = -1
        while not self._stop.is_set():
            with self._lock:
                truth = self._latest
            if truth is not None and truth.tick != shown_tick:
                ball = truth.ball_field_mm
                self.vis["ball"].set_transform(tf.translation_matrix(np.array([ball.x, ball.y, ball.z]) * 1e-3))
                for robot in truth.robots:
                    self._robot(robot)
                shown_tick = truth.tick
            self._stop.wait(1.0 / MAX_FPS)


def run_view(session: zenoh.Session, config: MatchConfig, url_file: Path | None) -> int:
    server, zmq_url, web_url = start_meshcat_server()
    try:
        vis = meshcat.Visualizer(zmq_url=zmq_url)
        print(web_url, flush=True)
        if url_file is not None:
            url_file.write_text(web_url + "\n")
        view = MeshcatView(session, config, vis)
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, lambda *_: view.stop())
        view.run()
    finally:
        server.terminate()
        server.wait(timeout=5)
    time.sleep(0.05)
    return 0
