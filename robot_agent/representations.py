"""Representations: the plain typed data modules exchange through the blackboard.

Each is a frozen msgspec Struct keyed on the blackboard by its type; units and frames are
in the field names (``_mm``, ``_mmps``, ``_rad``, ``_ms`` of sim time; ``_robot`` is the
robot's ground frame, x forward, y left; ``_field`` the field frame of
match_runtime.messages). Every representation has defaults, so that a cycle reading one
the other cycle has not provided yet sees a neutral value (stand, unknown, nothing seen).

``messages.MotionOutput`` and ``messages.RobotBeliefs`` are provided as representations
too: they are what the stack hands back to the world.
"""

from __future__ import annotations

from typing import Literal

from msgspec import Struct

from match_runtime.messages import BehaviourLog, KickRequest, Pose2D, TeamMessageDelivery

Vec2 = tuple[float, float]
Cov2 = tuple[float, float, float]  # xx, xy, yy of a 2D covariance (mm^2)
Cov3 = tuple[float, float, float, float, float, float]  # xx, xy, xt, yy, yt, tt of (x, y, theta)

ZERO_POSE = Pose2D(0.0, 0.0, 0.0)

GameStateName = Literal["initial", "ready", "set", "playing", "finished", "standby"]
GoalPostSide = Literal["left", "right", "unknown"]  # as the robot sees the goal
LineCrossingKind = Literal["L", "T", "X"]
MotionKind = Literal["stand", "walk_speed", "walk_to", "kick"]

# Team-internal role codes carried in team messages (0: none).
ROLE_CODES = {"goalie": 1, "striker": 2, "supporter": 3, "defender": 4}


class Representation(Struct, frozen=True, kw_only=True):
    """Base of all representations (frozen, keyword construction)."""


# --------------------------------------------------------------------------- hardware layer
class FrameInfo(Representation):
    """The current motion tick; every tick, read by both cycles."""

    tick: int = -1
    time_ms: int = 0  # sim time


class FallDownState(Representation):
    fallen: bool = False


class GameControllerPackets(Representation):
    """Raw RoboCupGameControlData received since the previous cognition cycle."""

    packets: tuple[bytes, ...] = ()


class ReceivedTeamMessages(Representation):
    """Raw team messages delivered since the previous cognition cycle."""

    messages: tuple[TeamMessageDelivery, ...] = ()


class BallPercept(Representation):
    position_robot_mm: Vec2
    covariance_robot_mm2: Cov2


class BallPercepts(Representation):
    """Ball candidates of this cognition frame (may hold false positives)."""

    balls: tuple[BallPercept, ...] = ()


class GoalPostPercept(Representation):
    position_robot_mm: Vec2
    covariance_robot_mm2: Cov2
    side: GoalPostSide = "unknown"


class GoalPostPercepts(Representation):
    posts: tuple[GoalPostPercept, ...] = ()


class LineCrossingPercept(Representation):
    position_robot_mm: Vec2
    covariance_robot_mm2: Cov2
    kind: LineCrossingKind


class LineCrossingPercepts(Representation):
    crossings: tuple[LineCrossingPercept, ...] = ()


class RobotPercept(Representation):
    position_robot_mm: Vec2
    covariance_robot_mm2: Cov2
    team: int  # jersey colour seen, as the match's team 1 or 2
    fallen: bool = False


class RobotPercepts(Representation):
    robots: tuple[RobotPercept, ...] = ()


class FieldLineSegment(Representation):
    """A straight piece of a field line (its centre line), end points in the robot frame."""

    start_robot_mm: Vec2
    end_robot_mm: Vec2


class FieldLinePercepts(Representation):
    lines: tuple[FieldLineSegment, ...] = ()


class CenterCirclePercept(Representation):
    """The centre circle's centre; ``orientation_robot_rad`` is the direction of the
    halfway line through it (modulo pi) when that line was seen, else None."""

    position_robot_mm: Vec2
    covariance_robot_mm2: Cov2
    orientation_robot_rad: float | None = None


class CenterCirclePercepts(Representation):
    circle: CenterCirclePercept | None = None  # None: not seen this frame


class PenaltyMarkPercept(Representation):
    position_robot_mm: Vec2
    covariance_robot_mm2: Cov2


class PenaltyMarkPercepts(Representation):
    mark: PenaltyMarkPercept | None = None  # None: not seen this frame


# --------------------------------------------------------------------------- motion
class Speed2D(Struct, array_like=True, frozen=True):
    x_mmps: float
    y_mmps: float
    theta_radps: float


ZERO_SPEED = Speed2D(0.0, 0.0, 0.0)


class MotionRequest(Representation):
    """What behaviour asks the motion cycle to do.

    ``walk_speed``: walk at ``speed_robot`` (clipped to the walk's limits).
    ``walk_to``: walk to ``target_robot`` (a pose relative to the robot when requested).
    ``kick``: stop, then kick once towards ``kick`` (re-armed when the kind changes).
    """

    kind: MotionKind = "stand"
    speed_robot: Speed2D = ZERO_SPEED
    target_robot: Pose2D = ZERO_POSE
    kick: KickRequest | None = None
    head_yaw_rad: float = 0.0


class WalkOutput(Representation):
    torso_delta_robot: Pose2D = ZERO_POSE  # planned displacement over the coming tick
    speed_robot: Speed2D = ZERO_SPEED
    kick: KickRequest | None = None  # set on the one tick a kick starts
    standing: bool = True


class Odometry(Representation):
    """Integrated planned torso motion in the odometry frame (starts at the origin)."""

    pose_odometry: Pose2D = ZERO_POSE


class HeadJointRequest(Representation):
    yaw_rad: float = 0.0


class MotionSensorData(Representation):
    """The robot's sensors as the motion cycle reads them (SensorFrame units), every tick."""

    joint_angles_rad: tuple[float, ...] = ()  # SENSOR_JOINT_NAMES order; (): none
    accelerometer_mps2: tuple[float, float, float] | None = None  # torso frame, +g up
    gyro_radps: tuple[float, float, float] | None = None  # torso frame
    fsr_left_kg: tuple[float, ...] = ()  # front-left, front-right, rear-left, rear-right
    fsr_right_kg: tuple[float, ...] = ()


class MotionEngineState(Representation):
    """What the motion engine does this tick, beyond the kinematic body's WalkOutput."""

    motion: str = "walk"  # walk, kick, special, transition, fallen
    joints_rad: tuple[float, ...] = ()  # 26, nao_model.JOINT_NAMES order ((): none yet)
    stiffness: tuple[float, ...] = ()  # 26, 0 .. 1
    joint_targets_rad: tuple[float, ...] = ()  # 24, SENSOR_JOINT_NAMES order: for
    # MotionOutput.joint_targets_rad (HeadYaw/HeadPitch are the engine's)
    joint_stiffness: tuple[float, ...] = ()  # 24, SENSOR_JOINT_NAMES order, 0 .. 1: for
    # MotionOutput.joint_stiffness
    after_preview_robot: Pose2D = ZERO_POSE  # mm, rad: where the robot will be when a
    # request made now takes effect (relative to the robot now; walk only, else zero)
    special_action: str = ""
    fallen: bool = False


# --------------------------------------------------------------------------- cognition
class GameState(Representation):
    """The game as this robot knows it from the game controller's packets."""

    state: GameStateName = "initial"
    game_phase: str = "normal"  # normal, penalty_shoot_out, overtime, timeout
    set_play: str = "none"  # none, goal_kick, pushing_free_kick, corner_kick, kick_in, penalty_kick
    first_half: bool = True
    kicking_team: int = 0  # match team 1 or 2 (kickoff_pose's numbering), 0 none or unknown
    own_team_index: int = -1  # index of the own team in the packet's teams, -1 unknown
    own_score: int = 0
    opponent_score: int = 0
    secs_remaining: int = 0
    secondary_time: int = 0
    penalty: int = 0  # GameController penalty id of this robot, 0 none
    secs_till_unpenalised: int = 0
    message_budget: int = -1  # own team's remaining team-message budget, -1 unknown
    last_packet_ms: int = -1  # sim time of the last valid packet for this team, -1 never
    packets_received: int = 0  # valid packets for this team
    dropped_packets: int = 0  # malformed packets, cumulative

    @property
    def penalized(self) -> bool:
        return self.penalty != 0


class RobotPose(Representation):
    """The self-locator's best pose hypothesis (field frame) and how far to trust it."""

    pose_field: Pose2D = ZERO_POSE
    std_x_mm: float = 0.0
    std_y_mm: float = 0.0
    std_theta_rad: float = 0.0
    covariance_field: Cov3 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # mm^2, mm*rad, rad^2
    quality: float = 0.0  # validity: 0 lost .. 1 certain (spread and recent fit)
    hypotheses: int = 0  # pose hypotheses the self-locator tracks
    symmetry_confidence: float = 0.0  # 0 unknown .. 1 the half of the field is certain


class PoseHypothesis(Representation):
    pose_field: Pose2D
    covariance_field: Cov3  # mm^2, mm*rad, rad^2
    weight: float  # normalized over all hypotheses
    validity: float  # recent fit of the percepts, 0 .. 1


class PoseHypotheses(Representation):
    """Every hypothesis of the self-locator, best first (debug output and dashboards)."""

    hypotheses: tuple[PoseHypothesis, ...] = ()


class BallModel(Representation):
    """The filtered ball. ``age_ms`` is -1 (and positions meaningless) until first seen."""

    position_robot_mm: Vec2 = (0.0, 0.0)
    velocity_robot_mmps: Vec2 = (0.0, 0.0)
    covariance_robot_mm2: Cov2 = (0.0, 0.0, 0.0)
    position_field_mm: Vec2 = (0.0, 0.0)
    velocity_field_mmps: Vec2 = (0.0, 0.0)
    covariance_field_mm2: Cov2 = (0.0, 0.0, 0.0)
    age_ms: int = -1  # sim ms since the ball was last seen, -1 never
    seen_this_frame: bool = False
    lost: bool = True  # not seen for longer than the model's lost time (or never)
    after_preview_robot_mm: Vec2 = (0.0, 0.0)  # the ball rolled on to the after-preview
    # time, in the robot frame the robot will have then (MotionEngineState.after_preview_robot)
    end_position_field_mm: Vec2 = (0.0, 0.0)  # where it comes to rest (rolling deceleration)

    @property
    def known(self) -> bool:
        return self.age_ms >= 0


class Teammate(Representation):
    """The latest message of one teammate, as it was sent (ages at its sending time)."""

    player: int
    sent_ms: int  # sim time the teammate sent it (its timestamp)
    received_ms: int  # sim time it arrived here
    pose_field: Pose2D
    pose_quality: float
    ball_field_mm: Vec2 | None  # None: the teammate had never seen the ball
    ball_velocity_field_mmps: Vec2
    ball_age_ms: int  # at sending, -1 never seen
    fallen: bool
    role: int  # team-internal role code (behaviour's ROLE_CODES), 0 none
    observations: tuple[ObservedRobot, ...] = ()  # robots the teammate saw (its robot map)


class ObservedRobot(Representation):
    """A robot a teammate reported; ages at the teammate's sending time."""

    position_field_mm: Vec2
    std_mm: float
    age_ms: int
    team: int  # match team 1 or 2, 0 unknown
    fallen: bool = False


class TeammateData(Representation):
    teammates: tuple[Teammate, ...] = ()  # latest message per teammate, by player number
    dropped_messages: int = 0  # malformed team messages, cumulative


class TeamMessageOutput(Representation):
    payload: bytes | None = None  # a team message to send on this cycle


class GcReturnOutput(Representation):
    payload: bytes | None = None  # RoboCupGameControlReturnData to send on this cycle


class TrackedRobot(Representation):
    """One robot of a robot map: field frame, with its uncertainty and age."""

    position_field_mm: Vec2
    velocity_field_mmps: Vec2
    covariance_field_mm2: Cov2
    team: int  # match team 1 or 2 from the jersey, 0 not seen well enough
    fallen: bool
    age_ms: int  # sim ms since last observed
    teammate_player: int = 0  # a teammate's player number when the entry is its own report


class RobotMap(Representation):
    """Robots this robot tracks from its own robot percepts (not itself)."""

    robots: tuple[TrackedRobot, ...] = ()


class TeamRobotMap(Representation):
    """The team's picture of the robots: the own map, the teammates' own poses and their
    observations, merged (not this robot itself)."""

    robots: tuple[TrackedRobot, ...] = ()


class TeammatesBall(Representation):
    """The ball as the teammates report it (not this robot), fused and predicted to now.

    ``age_ms`` -1: no teammate has a usable ball. Field frame; the cluster's weight sums
    the senders' weights (age and pose quality)."""

    position_field_mm: Vec2 = (0.0, 0.0)
    velocity_field_mmps: Vec2 = (0.0, 0.0)
    covariance_field_mm2: Cov2 = (0.0, 0.0, 0.0)
    age_ms: int = -1  # of the freshest ball in the winning cluster, at this robot's time
    weight: float = 0.0
    contributors: tuple[int, ...] = ()  # player numbers in the winning cluster


class TeamBallModel(Representation):
    """The team ball: the own ball and the teammates' balls fused (field frame).

    ``age_ms`` -1: nobody in the team knows the ball."""

    position_field_mm: Vec2 = (0.0, 0.0)
    velocity_field_mmps: Vec2 = (0.0, 0.0)
    covariance_field_mm2: Cov2 = (0.0, 0.0, 0.0)
    age_ms: int = -1
    contributors: tuple[int, ...] = ()  # player numbers (this robot included when it counted)
    own_ball_agrees: bool = True  # the own ball is in the winning cluster (or unknown)


class BehaviourStatus(Representation):
    """What the behaviour decided this frame, for the beliefs and the team message."""

    role: str | None = None  # None: no role (not playing)
    soccer_symbol: int = 0  # teamcomm SoccerSymbol, 0 none
    kick_target_field_mm: Vec2 | None = None  # where a kick now is meant to go
    log: BehaviourLog | None = None  # activation paths and symbols (the behaviour log)


class HarnessRequests(Representation):
    """What a scenario test asked this robot's simulated hardware to do this cognition
    frame (the world relays it in the SensorFrame); never set in a real match."""

    mirror_belief: bool = False  # mirror the pose belief through the field's centre


RoleName = Literal["goalie", "striker", "supporter", "defender"]


class RoleAssignment(Representation):
    """This robot's role from the team's shared picture (RoleProvider).

    ``target_field_mm``: the formation slot of a supporter or defender (field frame; in
    Initial, Ready and Set the kick-off formation in the own half), None for the striker,
    the goalie and without a role. ``times_ms``: the estimated time of every candidate
    (this robot and its teammates, the goalie included) to reach the ball and take the
    kick pose, as this robot computes them, by player number."""

    role: RoleName | None = None  # None: penalized, no role
    target_field_mm: Vec2 | None = None
    striker_player: int = 0  # the striker as this robot sees it, 0 none
    times_ms: tuple[tuple[int, int], ...] = ()  # (player, ms)


class TacticSymbols(Representation):
    """Statements about the game computed for the behaviour's options (field frame, mm, rad).

    Ball symbols are False / 0 / -1 while the team knows no ball. The shot opening is the
    widest free angle of the opponent goal mouth seen from the ball, between the posts'
    inner edges, with the robots of the team robot map (widened by their uncertainty)
    taken out."""

    ball_known: bool = False
    ball_field_mm: Vec2 = (0.0, 0.0)
    ball_distance_mm: float = -1.0  # from this robot, -1 unknown
    nearest_to_ball: bool = False  # this robot has the smallest estimated time to the ball
    ball_in_own_half: bool = False
    ball_in_own_penalty_area: bool = False
    shot_on_goal_possible: bool = False
    shot_target_field_mm: Vec2 = (0.0, 0.0)  # on the opponent goal line, centre of the opening
    shot_opening_rad: float = 0.0  # the free opening's angle seen from the ball
    pass_to: int = 0  # player number of an open teammate ahead of the ball, 0 none
    pass_target_field_mm: Vec2 = (0.0, 0.0)
    opponents_near_ball: int = 0  # opponent robots within the radius of the ball
