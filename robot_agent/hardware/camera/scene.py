"""What the camera renderer draws: the own robot's pose and head, the ball, other robots.

``CameraScene`` is a plain, renderer-side copy of what a SceneSnapshot carries plus what
it does not (head pitch, torso height, body tilt, jersey colours). ``scene_from_snapshot``
builds one; it belongs to the hardware layer like everything in this package.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from game_controller.wire import TeamColour
from match_runtime.messages import SceneSnapshot
from robot_agent.hardware.camera.camera_model import DEFAULT_TORSO_HEIGHT_MM

BGR = tuple[int, int, int]

# Jersey colours (BGR) of the GameController's TeamColour values.
JERSEY_BGR: dict[TeamColour, BGR] = {
    TeamColour.BLUE: (200, 80, 20),
    TeamColour.RED: (40, 30, 200),
    TeamColour.YELLOW: (20, 210, 230),
    TeamColour.BLACK: (35, 35, 35),
    TeamColour.WHITE: (240, 240, 240),
    TeamColour.GREEN: (60, 170, 30),
    TeamColour.ORANGE: (20, 120, 245),
    TeamColour.PURPLE: (150, 40, 130),
    TeamColour.BROWN: (30, 60, 110),
    TeamColour.GRAY: (128, 128, 128),
}
# As game_controller.rules.TEAM_COLOURS: (field player, goalkeeper) of team 1 and team 2;
# the goalkeeper is player 1.
DEFAULT_TEAM_COLOURS: dict[int, tuple[TeamColour, TeamColour]] = {
    1: (TeamColour.BLUE, TeamColour.YELLOW),
    2: (TeamColour.RED, TeamColour.BLACK),
}
GOALKEEPER_PLAYER = 1


def default_jersey_bgr(team: int, player: int) -> BGR:
    field_colour, keeper_colour = DEFAULT_TEAM_COLOURS.get(team, (TeamColour.GRAY, TeamColour.GRAY))
    return JERSEY_BGR[keeper_colour if player == GOALKEEPER_PLAYER else field_colour]


@dataclass(frozen=True)
class RobotInScene:
    x_mm: float
    y_mm: float
    theta_rad: float
    jersey_bgr: BGR = JERSEY_BGR[TeamColour.BLUE]
    fallen: bool = False  # drawn lying face down along its heading


@dataclass(frozen=True)
class CameraScene:
    """The own torso pose (field frame), head joints, and what is around (field frame)."""

    x_mm: float
    y_mm: float
    theta_rad: float
    head_yaw_rad: float = 0.0
    head_pitch_rad: float = 0.0
    torso_height_mm: float = DEFAULT_TORSO_HEIGHT_MM
    body_roll_rad: float = 0.0
    body_pitch_rad: float = 0.0
    ball_field_mm: tuple[float, float, float] | None = None  # ball centre; z = 50 on the ground
    robots: tuple[RobotInScene, ...] = ()


def scene_from_snapshot(snapshot: SceneSnapshot, *, head_pitch_rad: float = 0.0,
                        torso_height_mm: float = DEFAULT_TORSO_HEIGHT_MM,
                        jersey_bgr: Callable[[int, int], BGR] = default_jersey_bgr) -> CameraScene:
    """The scene of one robot's cognition tick (the snapshot has no head pitch yet)."""
    pose = snapshot.own_pose_field
    ball = snapshot.ball_field_mm
    robots = tuple(RobotInScene(r.pose_field.x_mm, r.pose_field.y_mm, r.pose_field.theta_rad,
                                jersey_bgr(r.team, r.player), r.fallen) for r in snapshot.robots)
    return CameraScene(pose.x_mm, pose.y_mm, pose.theta_rad, head_yaw_rad=snapshot.head_yaw_rad,
                       head_pitch_rad=head_pitch_rad, torso_height_mm=torso_height_mm,
                       ball_field_mm=(ball.x, ball.y, ball.z), robots=robots)
