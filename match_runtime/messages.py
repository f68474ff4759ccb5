"""Schemas of every internal message (msgspec Structs, one version each).

Frames: ``field`` is the fixed field frame (origin at the centre spot, x towards the
goal that team 1 attacks in the first half, z up); ``robot`` is the robot's ground
frame (x forward, y left). Units: mm, mm/s, rad, rad/s, ms of sim time.
Game-controller packets and team messages travel as opaque ``bytes`` in their own wire
formats (game_controller.wire, teamcomm.team_message).
"""

from __future__ import annotations

from typing import Any

import msgspec
from msgspec import Struct

from game_controller.commands import GcCommand  # the game controller owns its command schemas
from game_controller.decisions import GcDecision
from world_sim.channel import ChannelChange  # the channel model owns its live-change schema


class Pose2D(Struct, array_like=True, frozen=True):
    x_mm: float
    y_mm: float
    theta_rad: float


class Vec3(Struct, array_like=True, frozen=True):
    x: float
    y: float
    z: float


# --------------------------------------------------------------------------- start-up
class Hello(Struct, frozen=True):
    """A participant announces itself; repeated until the world answers with a frame."""

    role: str  # "robot" or "gc"
    team: int  # 0 for the game controller
    player: int  # 0 for the game controller
    pid: int
    incarnation: int  # 0 on first start, +1 per restart by the supervisor


# --------------------------------------------------------------------------- world -> robot
class TeamMessageDelivery(Struct, array_like=True, frozen=True):
    """A team message the channel model delivers inside the receiver's tick."""

    sender_team: int
    sender_player: int
    sent_ms: int  # sim time the sender handed it over
    arrival_ms: int  # sim time of arrival at the receiver
    payload: bytes


class SceneRobot(Struct, array_like=True, frozen=True):
    team: int
    player: int
    pose_field: Pose2D
    fallen: bool


class SceneSnapshot(Struct, frozen=True):
    """What the simulated hardware layer renders from (never seen above that layer)."""

    own_pose_field: Pose2D
    head_yaw_rad: float
    ball_field_mm: Vec3
    robots: list[SceneRobot]  # every other robot on the field
    head_pitch_rad: float = 0.0  # positive looks down, as the Nao joint
    torso_height_mm: float = 320.0  # torso centre above the ground (kinematic standing height)
    field_features_visible: bool = True  # False (scenario tests): lines, crossings, circle,
    # penalty marks and goal posts are not perceived, only the ball and robots


class SensorFrame(Struct, frozen=True):
    """Everything a robot senses in one motion tick."""

    tick: int
    sim_time_ms: int
    cognition: bool  # True every third tick: run the cognition cycle
    fallen: bool
    team_messages: list[TeamMessageDelivery]
    gc_packets: list[bytes]  # RoboCupGameControlData, GameController3 format
    snapshot: SceneSnapshot | None  # present on cognition ticks only
    joint_angles_rad: list[float] = []  # measured, in world_sim.nao_model.JOINT_NAMES order
    accelerometer_mps2: Vec3 | None = None  # torso frame, includes gravity (+9.81 up at rest)
    gyro_radps: Vec3 | None = None  # torso frame
    fsr_left_kg: list[float] = []  # front-left, front-right, rear-left, rear-right (kg-force)
    fsr_right_kg: list[float] = []
    chest_button_presses: int = 0  # presses since the last frame
    mirror_belief: bool = False  # scenario tests: mirror the pose belief (cognition ticks)


# --------------------------------------------------------------------------- robot -> world
class KickRequest(Struct, array_like=True, frozen=True):
    direction_robot_rad: float
    speed_mmps: float


class MotionOutput(Struct, array_like=True, frozen=True):
    """What the motion cycle planned for the coming tick (drives the kinematic body)."""

    torso_delta_robot: Pose2D  # planned displacement over this tick, robot frame
    kick: KickRequest | None
    head_yaw_rad: float
    joint_targets_rad: list[float] | None = None  # JOINT_NAMES order; drives the dynamic Nao
    head_pitch_rad: float = 0.0
    joint_stiffness: list[float] | None = None  # JOINT_NAMES order, 0..1 (None: all 1); dynamic Nao


class BehaviourOption(Struct, frozen=True):
    """One option of a behaviour activation path: its state, times and parameters."""

    name: str
    state: str
    option_ms: int  # since the option became active
    state_ms: int  # since it entered its state
    params: dict[str, Any] = {}


class BehaviourLog(Struct, frozen=True):
    """The behaviour of one cognition frame: the activation paths (the body's from its root,
    then the head's) and the input and output symbols the options acted on."""

    options: list[BehaviourOption]
    inputs: dict[str, Any] = {}
    outputs: dict[str, Any] = {}


class RobotBeliefs(Struct, frozen=True):
    """What the robot believes; published on cognition ticks for tests and dashboards."""

    pose_field: Pose2D
    pose_quality: float  # 0..1
    ball_field_mm: tuple[float, float] | None
    ball_age_ms: int  # sim ms since the ball was last seen, -1 never
    role: str | None  # None until a role provider exists
    game_state: str
    pose_covariance: tuple[float, float, float, float, float, float] = (0.0,) * 6  # xx, xy,
    # xt, yy, yt, tt (mm^2, mm*rad, rad^2)
    hypotheses: list[tuple[float, float, float, float]] = []  # x mm, y mm, theta rad, weight
    team_ball_field_mm: tuple[float, float] | None = None
    team_ball_age_ms: int = -1
    robots: list[tuple[float, float, int]] = []  # tracked robots: x mm, y mm, team (0 unknown)
    soccer_symbol: int = 0  # teamcomm SoccerSymbol, 0 none
    behaviour: BehaviourLog | None = None  # the behaviour log of this frame


class WindowTiming(Struct, array_like=True, frozen=True):
    """Run times of one module over a window (CPU ms of the robot's thread)."""

    mean_ms: float
    max_ms: float
    runs: int


class RobotTimings(Struct, frozen=True):
    """Run times of a robot's modules over one sim second (CPU ms of each run in the robot's
    thread, as the stack's scheduler measures it): measured, not simulated, so recorded
    outside the log digest."""

    start_ms: int  # sim time of the window's first tick
    end_ms: int  # sim time of its last tick
    cycles: dict[str, dict[str, WindowTiming]]  # "hardware", "motion", "cognition" -> module
    cognition_frames_ms: dict[str, list[float]] = {}  # cognition module -> ms of each
    # cognition frame of the window, in order (every module runs in every frame)


class RobotAnswer(Struct, frozen=True):
    tick: int
    team: int
    player: int
    incarnation: int
    motion: MotionOutput
    team_message: bytes | None
    gc_return: bytes | None  # RoboCupGameControlReturnData
    beliefs: RobotBeliefs | None
    dropped: dict[str, int]  # cumulative malformed messages per key, seen by this robot
    timings: RobotTimings | None = None  # the last sim second's, on its first tick after it


# --------------------------------------------------------------------------- world <-> gc
class BallOut(Struct, array_like=True, frozen=True):
    line: str  # "touchline" or "goal_line"
    exit_field_mm: tuple[float, float]
    last_touch_team: int  # 0 when nobody touched the ball yet


class RobotFact(Struct, array_like=True, frozen=True):
    team: int
    player: int
    pose_field: Pose2D
    fallen: bool
    outside_field: bool  # the robot's centre is beyond the outer edge of the field lines
    penalty_area_side: int  # +1 / -1: inside the penalty area at +x / -x, 0 outside both


class RobotContact(Struct, array_like=True, frozen=True):
    first: tuple[int, int]  # (team, player), the smaller of the pair
    second: tuple[int, int]
    duration_ms: int  # how long this contact has lasted without a break


class RefereeFacts(Struct, frozen=True):
    ball_field_mm: tuple[float, float]
    ball_velocity_mmps: tuple[float, float]
    last_touch: tuple[int, int] | None  # (team, player)
    ball_out: BallOut | None  # set on the tick the ball leaves the field
    goal_for_team: int  # team that scored on this tick, 0 none
    robots: list[RobotFact] = []  # every robot on the field, by team and player
    robot_contacts: list[RobotContact] = []  # robot-robot contacts going on now


class ReturnPacket(Struct, array_like=True, frozen=True):
    team: int
    player: int
    payload: bytes  # RoboCupGameControlReturnData as the robot sent it


class SetGameState(Struct, tag=True, frozen=True):
    """Manual game-controller command, relayed by the world inside a tick (set-ups, tests)."""

    state: str
    kicking_team: int = 0


class GcInput(Struct, frozen=True):
    tick: int
    sim_time_ms: int
    facts: RefereeFacts
    return_packets: list[ReturnPacket]
    team_messages_sent: list[int]  # per team (team 1 first) on this tick
    commands: list[SetGameState | GcCommand] = []  # manual commands, applied before this tick's step
    team_message_sizes: list[list[int]] = []  # per team, bytes of each message sent on this tick


# --------------------------------------------------------------------------- control requests
class TeleportRobot(Struct, tag=True, frozen=True):
    team: int
    player: int
    pose_field: Pose2D


class PlaceBall(Struct, tag=True, frozen=True):
    x_mm: float
    y_mm: float
    vx_mmps: float = 0.0
    vy_mmps: float = 0.0


class PushRobot(Struct, tag=True, frozen=True):
    """An impulse on a robot's torso, field frame (N*s); a hard one knocks it over."""

    team: int
    player: int
    impulse_x_ns: float
    impulse_y_ns: float


class PressChestButton(Struct, tag=True, frozen=True):
    team: int
    player: int


class PlaceScene(Struct, tag=True, frozen=True):
    """Teleport robots and place the ball in the same tick (scenario set-ups)."""

    robots: list[TeleportRobot]
    ball: PlaceBall | None = None


class SetFieldFeatures(Struct, tag=True, frozen=True):
    """Switch a robot's field-feature percepts on or off (off: it sees only ball and robots)."""

    team: int
    player: int
    visible: bool


class MirrorBelief(Struct, tag=True, frozen=True):
    """Ask a robot to mirror its pose belief through the field centre (symmetry tests)."""

    team: int
    player: int


class Pause(Struct, tag=True, frozen=True):
    pass


class Resume(Struct, tag=True, frozen=True):
    pass


class Step(Struct, tag=True, frozen=True):
    """Advance N ticks while paused, then pause again."""

    ticks: int


class SetChannel(Struct, tag=True, frozen=True):
    """Shorthand for a ChannelChange of every link's loss and delay (dashboard, tests)."""

    loss: float | None = None  # Bernoulli loss probability 0..1
    delay_ms: int | None = None


class ParticipantDown(Struct, tag=True, frozen=True):
    """The supervisor saw a process exit; stop waiting for it."""

    team: int
    player: int
    reason: str
    restarting: bool = False  # lockstep holds the clock until the new process says hello


class StopMatch(Struct, tag=True, frozen=True):
    reason: str


class QueryState(Struct, tag=True, frozen=True):
    """Ask for the latest ground truth and beliefs (the reply is a WorldState)."""


ControlRequest = (
    TeleportRobot | PlaceBall | PlaceScene | SetFieldFeatures | MirrorBelief | PushRobot
    | PressChestButton | Pause | Resume | Step | SetChannel | ChannelChange
    | ParticipantDown | StopMatch | QueryState | SetGameState | GcCommand
)


class ControlReply(Struct, frozen=True):
    ok: bool
    message: str
    tick: int


class GcAnswer(Struct, frozen=True):
    tick: int
    control_packet: bytes | None  # broadcast to every robot when present
    requests: list[TeleportRobot | PlaceBall]  # ball and robot placement by the referee
    score: tuple[int, int]  # team 1 first
    state: str  # "initial", "standby", "ready", "set", "playing", "finished", "timeout"
    dropped: dict[str, int] = {}  # cumulative malformed messages per key, seen by the GC
    decisions: list[GcDecision] = []  # every call made on this tick, with reason and facts
    plus_x_team: int = 1  # the team attacking the goal at +x now (sides switch at half-time)
    phase: str = "first_half"
    game_over: bool = False
    budget_used: tuple[int, int] = (0, 0)  # team messages counted by the rules, team 1 first
    budget_left: tuple[int, int] = (0, 0)
    illegal_communication: tuple[bool, bool] = (False, False)


# --------------------------------------------------------------------------- world -> all
class RobotTruth(Struct, array_like=True, frozen=True):
    team: int
    player: int
    pose_field: Pose2D
    torso_height_m: float
    fallen: bool
    active: bool  # the robot process is answering


class GroundTruth(Struct, frozen=True):
    tick: int
    sim_time_ms: int
    ball_field_mm: Vec3
    ball_velocity_mmps: Vec3
    robots: list[RobotTruth]


class WorldState(Struct, frozen=True):
    """Reply to QueryState: ground truth plus the last beliefs of every robot."""

    truth: GroundTruth | None  # None until every participant has joined
    beliefs: dict[str, RobotBeliefs]  # "team.player" -> beliefs
    score: tuple[int, int]
    game_state: str
    paused: bool


class MatchStatus(Struct, frozen=True):
    """Progress and health, published once per sim second (carries wall-clock figures)."""

    sim_time_ms: int
    wall_seconds: float
    real_time_factor: float
    score: tuple[int, int]
    game_state: str
    lagging: list[str]  # "team.player" or "gc"
    finished: bool
    exit_reason: str


class TeamcommStats(Struct, frozen=True):
    """Channel statistics once per sim second (ChannelModel.summary: per team and link)."""

    sim_time_ms: int
    teams: dict[str, Any]


def schema_json(struct_type: type) -> bytes:
    """JSON schema of a message type, as stored with its channel in the MCAP log."""
    return msgspec.json.encode(msgspec.json.schema(struct_type))
