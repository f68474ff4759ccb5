"""SelfLocator: multi-hypothesis UKF self-localization (the Nao Devils' MultiUKFSelfLocator).

Each hypothesis is an unscented Kalman filter over the field pose (x mm, y mm, theta rad,
pose_ukf). Every cognition frame:

1. prediction from the robot's odometry, noise growing with the motion;
2. per hypothesis, every percept is associated with the field feature it most likely is
   (Mahalanobis distance, gated): crossings by kind, single goal posts, pairs of posts (left
   and right, both goals tried), the penalty marks, line segments (both end points onto a
   field line, point to line), the centre circle and the direction of the halfway line
   through it; the associated ones update the filter in one stacked update;
3. each hypothesis is scored by how well the frame's percepts fit (gated Mahalanobis, an
   ungated percept costs the gate), with a forgetting factor, and its validity is the running
   share of percepts it explains;
4. the field's point symmetry: in Initial, Ready and Set the own half is preferred; the
   teammates' ball (TeammatesBall) is compared with the own ball percept, and a mirrored twin
   is spawned when only the mirror agrees; after a penalty the hypotheses restart on both
   re-entry touchlines of the own half;
5. the cooperative step (report 3.5.1): while no field feature has been seen for a moment,
   the own ball percept updates the hypotheses with the teammates' ball as a landmark;
6. when the best hypothesis is poor or contradicted (and at a low rate in any case) the
   template generator proposes poses from recent percepts only; hypotheses that coincide are
   merged, poor ones pruned.

Provides the best hypothesis (with hysteresis) as RobotPose and all of them as PoseHypotheses.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from dataclasses import dataclass

import numpy as np
from msgspec import Struct, field

from match_runtime.field import attack_direction, sideline_pose
from match_runtime.messages import Pose2D
from robot_agent.framework import Inputs, Module, ModuleContext
from robot_agent.geometry import pose_delta, to_parent, wrap_angle
from robot_agent.motion_engine.nao_model import SENSOR_JOINT_NAMES
from robot_agent.modules.cognition import pose_ukf
from robot_agent.modules.cognition.field_model import HALFWAY_LINE_DIRECTION_RAD, FieldModel
from robot_agent.modules.cognition.pose_templates import (
    CircleFeature,
    LineFeature,
    PointFeature,
    PoseTemplateGenerator,
    PoseTemplateParameters,
)
from robot_agent.representations import (
    BallPercepts,
    CenterCirclePercepts,
    FallDownState,
    FieldLinePercepts,
    FrameInfo,
    GameState,
    GoalPostPercepts,
    HarnessRequests,
    LineCrossingPercepts,
    MotionSensorData,
    Odometry,
    PenaltyMarkPercepts,
    PoseHypotheses,
    PoseHypothesis,
    RobotPercepts,
    RobotPose,
    TeammateData,
    TeammatesBall,
)

log = logging.getLogger(__name__)

_OWN_HALF_STATES = frozenset(("initial", "set"))  # and Ready straight after Initial: every
# robot is in its own half then (placed on the touchline, or set up for the kick-off); a
# Ready after a goal or a timeout starts wherever the robots are
_RETURN_STEP_MM = 500.0  # the referee's spacing of re-entry spots along the touchline
_HEAD_YAW = SENSOR_JOINT_NAMES.index("HeadYaw")


class SelfLocatorParameters(Struct, frozen=True, forbid_unknown_fields=True):
    start_pose_field: Pose2D | None = None  # None: sideline_pose(team, player)
    start_std_mm: float = 100.0
    start_std_rad: float = 0.1
    # --- prediction: std per cognition frame
    process_std_mm: float = 2.0
    process_std_rad: float = 0.002
    odometry_translation_std_fraction: float = 0.1  # of the frame's translation
    odometry_rotation_std_fraction: float = 0.15  # of the frame's rotation (feet slip in yaw)
    odometry_rotation_std_rad_per_mm: float = 0.0003  # heading drift from translation
    # --- measurements
    measurement_extra_std_mm: float = 20.0  # model error added to each point percept
    line_std_mm: float = 30.0  # a line end point off its field line: std = this ...
    line_std_fraction: float = 0.04  # ... plus this fraction of its distance
    line_min_length_mm: float = 200.0
    line_overlap_margin_mm: float = 300.0
    circle_orientation_std_rad: float = 0.1
    association_gate_chi2: float = 9.21  # 2 dof, 99 %
    max_point_updates: int = 8
    max_line_updates: int = 6
    # --- scoring
    score_forgetting: float = 0.95  # per frame: evidence of about 20 frames counts
    validity_rate: float = 0.1  # running share of explained percepts: weight of a frame
    switch_margin: float = 2.0  # another hypothesis must score this much better to be best
    twin_switch_margin: float = 15.0  # ... and the best's mirror twin this much
    twin_mm: float = 1000.0  # a hypothesis this close to the mirrored best is its twin
    twin_rad: float = 0.5
    own_half_penalty: float = 3.0  # per frame, in Initial/Set (Ready after Initial), for the
    # opponent half
    own_half_margin_mm: float = 500.0
    ball_score_weight: float = 1.0  # the teammates' ball against the own ball percept
    ball_gate_chi2: float = 9.21
    teammates_ball_max_age_ms: int = 3000
    ball_side_contributors: int = 2  # teammates behind the ball for it to tell the halves apart
    teammate_heard_ms: int = 10000  # (of the teammates heard from within this), unless the
    # own side is unconfirmed
    teammates_ball_min_weight: float = 0.2
    # the teammates' ball where a hypothesis says the camera looks, but no ball seen: the
    # negative cue that tells a mirrored belief (its head looks at the mirrored ball) apart
    ball_miss_penalty: float = 0.5  # per frame: alone (20 frames of memory) below the twin margin
    ball_miss_max_age_ms: int = 1000  # the teammates' ball must be this fresh ...
    ball_miss_max_std_mm: float = 400.0  # ... and this certain (largest axis)
    ball_miss_range_mm: tuple[float, float] = (300.0, 3000.0)  # ball surely seen in this band
    camera_half_fov_rad: float = math.radians(25.0)  # ... and this near the image centre
    cooperative_after_ms: int = 1000  # without field features this long: ball updates the pose
    ball_extra_std_mm: float = 150.0  # added to the teammates' ball in the cooperative step
    # teammates as landmarks: a robot seen in the own jersey against the poses the teammates
    # sent, in the cooperative step (score and update) and the templates
    teammate_score_weight: float = 0.5
    teammate_max_age_ms: int = 2000  # of the teammate's message
    teammate_min_quality: float = 0.5  # its pose quality
    teammate_std_mm: float = 150.0  # its position, plus the walk since it sent:
    teammate_speed_mmps: float = 250.0
    # --- hypotheses
    max_hypotheses: int = 6
    prune_margin: float = 20.0  # dropped when this far below the best score
    merge_mm: float = 250.0
    merge_rad: float = 0.25
    spawn_validity: float = 0.5  # templates while the best hypothesis explains less
    spawn_interval_ms: int = 2000  # and at this interval in any case
    spawn_lost_interval_ms: int = 300  # while poor or contradicted
    spawn_handicap: float = 3.0  # a new hypothesis starts this far below the best score
    spawn_std_mm: float = 200.0
    spawn_std_rad: float = 0.15
    percept_buffer_ms: int = 1500  # templates use percepts this recent ...
    poor_margin_ms: int = 200  # ... and, once the best is poor, from this before it became so
    # --- validity output
    quality_zero_std_mm: float = 500.0  # position std at which quality reaches 0
    quality_zero_std_rad: float = 0.5
    symmetry_memory_ms: int = 30000  # symmetry confidence fades over this time
    # --- penalties and falls
    reset_on_unpenalize: bool = True
    return_std_along_mm: float = 700.0  # re-entry spot along the touchline: unknown
    return_std_across_mm: float = 150.0
    return_std_rad: float = 0.25
    fall_std_rad: float = 0.3  # heading uncertainty added when the robot fell
    templates: PoseTemplateParameters = field(default_factory=PoseTemplateParameters)

    def __post_init__(self) -> None:
        for name in ("start_std_mm", "start_std_rad", "quality_zero_std_mm",
                     "quality_zero_std_rad", "association_gate_chi2", "ball_gate_chi2",
                     "line_std_mm", "circle_orientation_std_rad", "spawn_std_mm",
                     "spawn_std_rad", "return_std_along_mm", "return_std_across_mm",
                     "return_std_rad", "merge_mm", "merge_rad"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0")
        if not 0.0 < self.score_forgetting <= 1.0 or not 0.0 < self.validity_rate <= 1.0:
            raise ValueError("score_forgetting and validity_rate must be within (0, 1]")
        if self.max_hypotheses < 1:
            raise ValueError("max_hypotheses must be >= 1")
        if not 0.0 <= self.ball_miss_range_mm[0] < self.ball_miss_range_mm[1]:
            raise ValueError("ball_miss_range_mm must be (near, far) with 0 <= near < far")
        if self.ball_side_contributors < 1:
            raise ValueError("ball_side_contributors must be >= 1")
        for name in ("max_point_updates", "max_line_updates", "percept_buffer_ms", "ball_miss_max_age_ms",
                     "teammate_heard_ms",
                     "poor_margin_ms",
                     "spawn_interval_ms", "spawn_lost_interval_ms", "cooperative_after_ms"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0")


@dataclass(frozen=True)
class _Cues:
    """What the team says this frame, in the field frame."""

    ball: tuple[np.ndarray, np.ndarray] | None  # teammates' ball: position, covariance
    expected_ball: tuple[np.ndarray, float] | None  # ... and the head yaw, when it must be seen
    teammates: tuple[np.ndarray, np.ndarray] | None  # positions (k, 2), variances (k,)
    ball_tells_side: bool = False  # enough teammates agree on that ball for a symmetry cue


@dataclass
class Hypothesis:
    x: np.ndarray  # (3,) x mm, y mm, theta rad
    P: np.ndarray  # (3, 3)
    score: float
    validity: float


@dataclass(frozen=True)
class _Percepts:
    """One frame's percepts in the robot frame."""

    points: list[tuple[str, np.ndarray, np.ndarray]]  # kind, position, covariance
    post_pair: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None  # left z, R, right z, R
    lines: list[tuple[np.ndarray, np.ndarray, np.ndarray]]  # start, end, per-end variance (2,)
    circle_orientation: float | None
    balls: list[tuple[np.ndarray, np.ndarray]]
    teammates: list[tuple[np.ndarray, np.ndarray]]  # robots seen in the own jersey

    @property
    def feature_count(self) -> int:
        return (len(self.points) + (2 if self.post_pair is not None else 0) + len(self.lines))


class _Measurements:
    """The associated measurements of one hypothesis, stacked for one UKF update."""

    def __init__(self) -> None:
        self.landmarks: list[np.ndarray] = []  # point landmarks (field)
        self.point_z: list[np.ndarray] = []
        self.point_R: list[np.ndarray] = []
        self.line_points: list[np.ndarray] = []  # robot-frame end points on field lines
        self.line_normal: list[np.ndarray] = []
        self.line_offset: list[float] = []
        self.line_var: list[float] = []
        self.orientation: float | None = None
        self.orientation_var = 0.0

    def empty(self) -> bool:
        return not self.landmarks and not self.line_points and self.orientation is None

    def stacked(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        z = np.concatenate([*self.point_z, np.zeros(len(self.line_points)),
                            [self.orientation] if self.orientation is not None else []])
        m = len(z)
        R = np.zeros((m, m))
        for i, cov in enumerate(self.point_R):
            R[2 * i:2 * i + 2, 2 * i:2 * i + 2] = cov
        k = 2 * len(self.point_R)
        for j, var in enumerate(self.line_var):
            R[k + j, k + j] = var
        periods = np.zeros(m)
        if self.orientation is not None:
            R[-1, -1] = self.orientation_var
            periods[-1] = math.pi
        return z, R, periods

    def observe(self, sigmas: np.ndarray) -> np.ndarray:
        """Predicted measurements (7, m) of the sigma points."""
        c, s = np.cos(sigmas[:, 2]), np.sin(sigmas[:, 2])
        parts = []
        if self.landmarks:
            L = np.array(self.landmarks)  # (k, 2)
            dx = L[None, :, 0] - sigmas[:, None, 0]
            dy = L[None, :, 1] - sigmas[:, None, 1]
            rel = np.empty((len(sigmas), 2 * len(L)))
            rel[:, 0::2] = c[:, None] * dx + s[:, None] * dy
            rel[:, 1::2] = -s[:, None] * dx + c[:, None] * dy
            parts.append(rel)
        if self.line_points:
            q = np.array(self.line_points)  # (k, 2)
            n = np.array(self.line_normal)
            fx = sigmas[:, None, 0] + c[:, None] * q[None, :, 0] - s[:, None] * q[None, :, 1]
            fy = sigmas[:, None, 1] + s[:, None] * q[None, :, 0] + c[:, None] * q[None, :, 1]
            parts.append(fx * n[None, :, 0] + fy * n[None, :, 1] - np.array(self.line_offset))
        if self.orientation is not None:
            parts.append(pose_ukf.wrap(HALFWAY_LINE_DIRECTION_RAD - sigmas[:, 2:3], math.pi))
        return np.concatenate(parts, axis=1)


def _cov(c: tuple[float, float, float], extra_var: float = 0.0) -> np.ndarray:
    return np.array([[c[0] + extra_var, c[1]], [c[1], c[2] + extra_var]])


def _mirrored(x: np.ndarray) -> np.ndarray:
    return np.array([-x[0], -x[1], wrap_angle(x[2] + math.pi)])


def _cov3(P: np.ndarray) -> tuple[float, float, float, float, float, float]:
    return (float(P[0, 0]), float(P[0, 1]), float(P[0, 2]), float(P[1, 1]), float(P[1, 2]),
            float(P[2, 2]))


class SelfLocator(Module):
    REQUIRES = (Odometry, FrameInfo, GameState, FallDownState, GoalPostPercepts,
                LineCrossingPercepts, FieldLinePercepts, CenterCirclePercepts, PenaltyMarkPercepts,
                BallPercepts, TeammatesBall, HarnessRequests, MotionSensorData, RobotPercepts,
                TeammateData)
    PROVIDES = (RobotPose, PoseHypotheses)
    Parameters = SelfLocatorParameters
    DEBUG_OUTPUTS = ("associations", "templates")

    def __init__(self, params: SelfLocatorParameters, context: ModuleContext) -> None:
        super().__init__(params, context)
        self.model = FieldModel(context.field)
        self.templates = PoseTemplateGenerator(params.templates, self.model)
        self.weights = pose_ukf.SigmaWeights.merwe()
        start = params.start_pose_field or sideline_pose(context.team, context.player, context.field)
        self.hypotheses: list[Hypothesis] = []
        self.best = 0
        self._reset([np.array([start.x_mm, start.y_mm, start.theta_rad])],
                    np.diag([params.start_std_mm ** 2, params.start_std_mm ** 2,
                             params.start_std_rad ** 2]))
        self._last_odometry: Pose2D | None = None
        self._was_penalized = False
        self._was_fallen = False
        self._last_feature_ms = 0
        self._last_spawn_ms = -10 ** 9
        self._poor_since_ms: int | None = None
        self._state = "initial"  # the game state of the last frame
        self._ready_from_initial = False  # the best hypothesis explains too little since
        self._symmetry_ms: int | None = None
        self._buffer: deque[tuple[int, str, tuple[float, float], Pose2D]] = deque()
        self._line_buffer: deque[tuple[int, LineFeature, Pose2D]] = deque()
        self._circle_buffer: deque[tuple[int, CircleFeature, Pose2D]] = deque()
        self._repaired = 0
        self._associations: list = []

    # ----------------------------------------------------------------------- frame
    def provide(self, inputs: Inputs) -> tuple[RobotPose, PoseHypotheses]:
        now = inputs[FrameInfo].time_ms
        game = inputs[GameState]
        odometry = inputs[Odometry].pose_odometry
        if inputs[HarnessRequests].mirror_belief:  # as a switch to the twin: side unconfirmed
            for h in self.hypotheses:
                h.x = _mirrored(h.x)
            self._symmetry_ms = None
        self._handle_penalty(game)
        if game.state != self._state:
            self._ready_from_initial = game.state == "ready" and self._state == "initial"
            self._state = game.state
        self._handle_fall(inputs[FallDownState].fallen)
        try:
            self._predict(odometry)
            if not game.penalized and not inputs[FallDownState].fallen:
                percepts = self._percepts(inputs)
                self._remember(percepts, inputs, now, odometry)
                cues = _Cues(ball=self._teammates_ball(inputs[TeammatesBall]),
                             expected_ball=self._expected_ball(inputs[TeammatesBall],
                                                               inputs[MotionSensorData]),
                             teammates=self._teammates(inputs[TeammateData], now),
                             ball_tells_side=self._consensus(inputs[TeammatesBall],
                                                             inputs[TeammateData], now))
                self._correct(percepts, cues, game, now)
                self._spawn(percepts, cues, now, odometry)
            self._merge_and_prune()
        except np.linalg.LinAlgError:  # a covariance lost definiteness: repair, go on
            if not self._repaired:
                log.warning("player %d.%d: self-locator covariance repaired",
                            self.context.team, self.context.player)
            self._repaired += 1
            floor = np.array([1.0, 1.0, 1e-6])
            for h in self.hypotheses:
                h.P = pose_ukf.repaired(h.P, floor)
        if self.debug_requested("associations"):
            self.debug("associations", self._associations)
        return self._outputs(now)

    # ----------------------------------------------------------------------- resets
    def _reset(self, poses: list[np.ndarray], P: np.ndarray) -> None:
        self.hypotheses = [Hypothesis(x=pose.copy(), P=P.copy(), score=0.0, validity=0.5)
                           for pose in poses]
        self.best = 0

    def _handle_penalty(self, game: GameState) -> None:
        penalized = game.penalized
        if self._was_penalized and not penalized and self.params.reset_on_unpenalize:
            p = self.params
            field_dims = self.context.field
            own = -self._attack_sign(game)
            x = own * (field_dims.half_length_mm - field_dims.penalty_mark_distance_mm)
            poses = []
            for side in (1.0, -1.0):
                for step in (0.0, 1.0, -1.0):
                    poses.append(np.array([x + own * step * 2 * _RETURN_STEP_MM,
                                           side * field_dims.half_width_mm, -side * math.pi / 2]))
            P = np.diag([p.return_std_along_mm ** 2, p.return_std_across_mm ** 2,
                         p.return_std_rad ** 2])
            self._reset(poses, P)
            self._buffer.clear()
            self._line_buffer.clear()
            self._circle_buffer.clear()
        self._was_penalized = penalized

    def _handle_fall(self, fallen: bool) -> None:
        if self._was_fallen and not fallen:
            for h in self.hypotheses:
                h.P = h.P + np.diag([0.0, 0.0, self.params.fall_std_rad ** 2])
        self._was_fallen = fallen

    def _attack_sign(self, game: GameState) -> int:
        sign = attack_direction(self.context.team)
        return sign if game.first_half else -sign

    # ----------------------------------------------------------------------- prediction
    def _predict(self, odometry: Pose2D) -> None:
        previous, self._last_odometry = self._last_odometry, odometry
        if previous is None:
            return
        delta = pose_delta(previous, odometry)
        p = self.params
        translation = math.hypot(delta.x_mm, delta.y_mm)
        rotation = abs(delta.theta_rad)
        std_xy = p.process_std_mm + p.odometry_translation_std_fraction * translation
        std_theta = (p.process_std_rad + p.odometry_rotation_std_fraction * rotation
                     + p.odometry_rotation_std_rad_per_mm * translation)
        Q = np.diag([std_xy ** 2, std_xy ** 2, std_theta ** 2])
        x = np.array([h.x for h in self.hypotheses])
        P = np.array([h.P for h in self.hypotheses])
        x, P = pose_ukf.predict(x, P, np.array([delta.x_mm, delta.y_mm, delta.theta_rad]), Q,
                                self.weights)
        for h, xi, Pi in zip(self.hypotheses, x, P):
            h.x, h.P = xi, Pi

    # ----------------------------------------------------------------------- percepts
    def _percepts(self, inputs: Inputs) -> _Percepts:
        p = self.params
        extra = p.measurement_extra_std_mm ** 2
        points = [(c.kind, np.array(c.position_robot_mm), _cov(c.covariance_robot_mm2, extra))
                  for c in inputs[LineCrossingPercepts].crossings]
        posts = inputs[GoalPostPercepts].posts
        left = [post for post in posts if post.side == "left"]
        right = [post for post in posts if post.side == "right"]
        pair = None
        if len(left) == 1 and len(right) == 1:
            pair = (np.array(left[0].position_robot_mm), _cov(left[0].covariance_robot_mm2, extra),
                    np.array(right[0].position_robot_mm), _cov(right[0].covariance_robot_mm2, extra))
            posts = [post for post in posts if post.side == "unknown"]
        points += [("post", np.array(post.position_robot_mm), _cov(post.covariance_robot_mm2, extra))
                   for post in posts]
        mark = inputs[PenaltyMarkPercepts].mark
        if mark is not None:
            points.append(("penalty_mark", np.array(mark.position_robot_mm),
                           _cov(mark.covariance_robot_mm2, extra)))
        circle = inputs[CenterCirclePercepts].circle
        orientation = None
        if circle is not None:
            points.append(("circle", np.array(circle.position_robot_mm),
                           _cov(circle.covariance_robot_mm2, extra)))
            orientation = circle.orientation_robot_rad
        lines = []
        for segment in inputs[FieldLinePercepts].lines:
            start, end = np.array(segment.start_robot_mm), np.array(segment.end_robot_mm)
            if np.linalg.norm(end - start) < p.line_min_length_mm:
                continue
            distance = np.array([np.linalg.norm(start), np.linalg.norm(end)])
            lines.append((start, end, (p.line_std_mm + p.line_std_fraction * distance) ** 2))
        balls = [(np.array(b.position_robot_mm), _cov(b.covariance_robot_mm2, extra))
                 for b in inputs[BallPercepts].balls]
        teammates = [(np.array(r.position_robot_mm), _cov(r.covariance_robot_mm2, extra))
                     for r in inputs[RobotPercepts].robots if r.team == self.context.team]
        return _Percepts(points=points, post_pair=pair, lines=lines,
                         circle_orientation=orientation, balls=balls, teammates=teammates)

    def _teammates(self, data: TeammateData, now: int) -> tuple[np.ndarray, np.ndarray] | None:
        """The teammates' positions (k, 2) and variances (k,) from their recent messages, for
        those that trusted their own pose and stood."""
        p = self.params
        positions, variances = [], []
        for mate in data.teammates:
            age = now - mate.sent_ms
            if 0 <= age <= p.teammate_max_age_ms and mate.pose_quality >= p.teammate_min_quality \
                    and not mate.fallen:
                positions.append((mate.pose_field.x_mm, mate.pose_field.y_mm))
                variances.append((p.teammate_std_mm + p.teammate_speed_mmps * age / 1000.0) ** 2)
        if not positions:
            return None
        return np.array(positions), np.array(variances)

    def _consensus(self, ball: TeammatesBall, data: TeammateData, now: int) -> bool:
        """Whether the teammates' ball may tell the halves apart: it comes from
        ``ball_side_contributors`` teammates (fewer when fewer are heard from), or this robot
        has its side unconfirmed (never confirmed, or not since it switched to its twin). One teammate's false or mirrored ball would flip a robot sure of its side
        that sees the ball right, and its ball then flips the next one."""
        p = self.params
        if self._symmetry_ms is None:
            return True
        heard = sum(1 for mate in data.teammates if 0 <= now - mate.sent_ms <= p.teammate_heard_ms)
        return len(ball.contributors) >= min(p.ball_side_contributors, max(heard, 1))


    def _teammates_ball(self, ball: TeammatesBall) -> tuple[np.ndarray, np.ndarray] | None:
        p = self.params
        if ball.age_ms < 0 or ball.age_ms > p.teammates_ball_max_age_ms \
                or ball.weight < p.teammates_ball_min_weight:
            return None
        return (np.array(ball.position_field_mm),
                _cov(ball.covariance_field_mm2, p.ball_extra_std_mm ** 2))

    def _expected_ball(self, ball: TeammatesBall, sensors: MotionSensorData
                       ) -> tuple[np.ndarray, float] | None:
        """The teammates' ball (field) and the head yaw when the ball is fresh and certain
        enough that a hypothesis placing it in the camera's view should see it."""
        p = self.params
        if ball.age_ms < 0 or ball.age_ms > p.ball_miss_max_age_ms \
                or ball.weight < p.teammates_ball_min_weight or len(sensors.joint_angles_rad) <= _HEAD_YAW:
            return None
        a, b, c = ball.covariance_field_mm2
        largest = 0.5 * (a + c) + math.sqrt(0.25 * (a - c) ** 2 + b * b)
        if largest > p.ball_miss_max_std_mm ** 2:
            return None
        return np.array(ball.position_field_mm), float(sensors.joint_angles_rad[_HEAD_YAW])

    def _ball_in_view(self, x: np.ndarray, expected_ball: tuple[np.ndarray, float]) -> bool:
        p = self.params
        position, head_yaw = expected_ball
        dx, dy = position[0] - x[0], position[1] - x[1]
        near, far = p.ball_miss_range_mm
        if not near <= math.hypot(dx, dy) <= far:
            return False
        bearing = math.atan2(dy, dx) - x[2] - head_yaw
        return abs(wrap_angle(bearing)) <= p.camera_half_fov_rad

    # ----------------------------------------------------------------------- correction
    def _correct(self, percepts: _Percepts, cues: _Cues, game: GameState, now: int) -> None:
        p = self.params
        if percepts.feature_count:
            self._last_feature_ms = now
        teammates_ball = cues.ball
        cooperative = now - self._last_feature_ms >= p.cooperative_after_ms
        own_half = (game.state in _OWN_HALF_STATES or self._ready_from_initial) and not game.penalized
        attack = self._attack_sign(game)
        self._associations = []
        for h in self.hypotheses:
            measurements, frame_score, explained = self._associate(h, percepts)
            if teammates_ball is not None and percepts.balls and (cues.ball_tells_side or cooperative):
                d2, z, R, landmark = self._ball_fit(h, percepts.balls, teammates_ball)
                frame_score -= 0.5 * p.ball_score_weight * min(d2, p.ball_gate_chi2)
                if cooperative and d2 <= p.ball_gate_chi2:
                    measurements.landmarks.append(landmark)
                    measurements.point_z.append(z)
                    measurements.point_R.append(R)
            if cooperative and cues.teammates is not None:
                for d2, z, R, landmark in self._teammate_fits(h, percepts.teammates, cues.teammates):
                    frame_score -= 0.5 * p.teammate_score_weight * min(d2, p.ball_gate_chi2)
                    if d2 <= p.ball_gate_chi2:
                        measurements.landmarks.append(landmark)
                        measurements.point_z.append(z)
                        measurements.point_R.append(R)
            if not measurements.empty():
                z, R, periods = measurements.stacked()
                result = pose_ukf.update(h.x, h.P, z, R, periods, measurements.observe,
                                         self.weights)
                h.x, h.P = result.x, result.P
            if cues.expected_ball is not None and cues.ball_tells_side and not percepts.balls \
                    and self._ball_in_view(h.x, cues.expected_ball):
                frame_score -= p.ball_miss_penalty
            if own_half and h.x[0] * attack > p.own_half_margin_mm:
                frame_score -= p.own_half_penalty
            h.score = p.score_forgetting * h.score + frame_score
            seen = percepts.feature_count
            if seen:
                h.validity += p.validity_rate * (explained / seen - h.validity)
        if own_half:
            self._symmetry_ms = now
        self._choose_best(now, teammates_ball if cues.ball_tells_side else None, percepts)

    def _associate(self, h: Hypothesis, percepts: _Percepts) -> tuple[_Measurements, float, int]:
        """Gated associations of one hypothesis; the frame's score and explained percepts."""
        p = self.params
        gate = p.association_gate_chi2
        out = _Measurements()
        score = 0.0
        explained = 0
        x, P = h.x, h.P
        matches = []
        for kind, z, R in percepts.points:
            d2, landmark, spread = self._nearest_point(x, P, z, R, self.model.candidates[kind])
            if d2 <= gate:
                matches.append((d2, landmark, z, R))
                explained += 1
            score -= 0.5 * min(d2 + spread, gate)
        if percepts.post_pair is not None:
            zl, Rl, zr, Rr = percepts.post_pair
            fits = []
            for index, goal in enumerate(self.model.goals):
                left_fit = self._nearest_point(x, P, zl, Rl, goal[0][None, :])
                right_fit = self._nearest_point(x, P, zr, Rr, goal[1][None, :])
                fits.append((left_fit[0] + right_fit[0], left_fit[2] + right_fit[2], index))
            d2, spread, index = min(fits)
            if d2 <= 2 * gate:
                goal = self.model.goals[index]
                matches += [(d2 / 2, goal[0], zl, Rl), (d2 / 2, goal[1], zr, Rr)]
                explained += 2
            score -= 0.5 * min(d2 + spread, 2 * gate)
        matches.sort(key=lambda m: float(m[2] @ m[2]))
        for d2, landmark, z, R in matches[: p.max_point_updates]:
            out.landmarks.append(landmark)
            out.point_z.append(z)
            out.point_R.append(R)
        line_matches = []
        fits = self._nearest_lines(x, P, percepts.lines) if percepts.lines else ()
        for (start, end, var), (d2, line, spread) in zip(percepts.lines, fits):
            if d2 <= gate:
                line_matches.append((float(np.linalg.norm(start) + np.linalg.norm(end)), start,
                                     end, var, line))
                explained += 1
            score -= 0.5 * min(d2 + spread, gate)
        line_matches.sort(key=lambda m: m[0])
        lines = self.model.lines
        for _, start, end, var, line in line_matches[: p.max_line_updates]:
            for q, v in ((start, var[0]), (end, var[1])):
                out.line_points.append(q)
                out.line_normal.append(lines.normal[line])
                out.line_offset.append(float(lines.offset[line]))
                out.line_var.append(float(v))
        if percepts.circle_orientation is not None and any(
                landmark[0] == 0.0 and landmark[1] == 0.0 for landmark in out.landmarks):
            out.orientation = percepts.circle_orientation
            out.orientation_var = p.circle_orientation_std_rad ** 2
        if self.debug_requested("associations"):
            self._associations.append({"pose": tuple(map(float, x)),
                                       "points": [tuple(map(float, m[1])) for m in matches],
                                       "lines": [int(m[4]) for m in line_matches]})
        return out, score, explained

    @staticmethod
    def _nearest_point(x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray,
                       landmarks: np.ndarray) -> tuple[float, np.ndarray, float]:
        """Smallest Mahalanobis distance^2 of ``z`` to one of ``landmarks`` (linearized), that
        landmark, and log(det S / det R): what the hypothesis' own spread costs in the score
        (a vague hypothesis must not fit better than a sharp one)."""
        c, s = math.cos(x[2]), math.sin(x[2])
        d = landmarks - x[:2]
        ex = c * d[:, 0] + s * d[:, 1]
        ey = -s * d[:, 0] + c * d[:, 1]
        H = np.empty((len(landmarks), 2, 3))
        H[:, 0, 0], H[:, 0, 1], H[:, 0, 2] = -c, -s, ey
        H[:, 1, 0], H[:, 1, 1], H[:, 1, 2] = s, -c, -ex
        S = np.einsum("nij,jk,nlk->nil", H, P, H) + R
        y0, y1 = z[0] - ex, z[1] - ey
        a, b, e = S[:, 0, 0], S[:, 0, 1], S[:, 1, 1]
        distance = (e * y0 * y0 - 2.0 * b * y0 * y1 + a * y1 * y1) / (a * e - b * b)
        best = int(np.argmin(distance))
        det_S = a[best] * e[best] - b[best] * b[best]
        spread = math.log(det_S / (R[0, 0] * R[1, 1] - R[0, 1] * R[0, 1]))
        return float(distance[best]), landmarks[best], spread

    def _nearest_lines(self, x: np.ndarray, P: np.ndarray, segments) -> list[tuple[float, int, float]]:
        """Per seen segment (start, end, per-end variance): the Mahalanobis distance^2 to the
        best field line (both end points onto the line), that line's index and log(det S /
        det R); lines of another direction or beyond the segment's reach are not candidates
        (distance inf, index -1). All segments against all lines at once."""
        lines = self.model.lines
        c, s = math.cos(x[2]), math.sin(x[2])
        q = np.array([[start, end] for start, end, _ in segments])  # (m, 2 ends, 2) robot frame
        var = np.array([v for _, _, v in segments])  # (m, 2)
        rotated = np.stack([c * q[..., 0] - s * q[..., 1], s * q[..., 0] + c * q[..., 1]], axis=-1)
        ends = rotated + x[:2]  # field frame
        seen_angle = np.arctan2(ends[:, 1, 1] - ends[:, 0, 1], ends[:, 1, 0] - ends[:, 0, 0])
        angle_gap = np.abs(pose_ukf.wrap(lines.angle_rad[None, :] - seen_angle[:, None], math.pi))
        along = ends @ lines.direction.T  # (m, 2, L)
        margin = self.params.line_overlap_margin_mm
        near = ((angle_gap <= 3.0 * math.sqrt(P[2, 2]) + 0.15)
                & (along.min(axis=1) >= lines.extent[None, :, 0] - margin)
                & (along.max(axis=1) <= lines.extent[None, :, 1] + margin))
        r = ends @ lines.normal.T - lines.offset[None, None, :]  # (m, 2, L)
        turn = np.stack([-rotated[..., 1], rotated[..., 0]], axis=-1)  # d(R q)/d theta, (m, 2, 2)
        J = np.empty((len(q), len(lines.offset), 2, 3))  # (m, L, end, state)
        J[..., 0] = lines.normal[None, :, None, 0]
        J[..., 1] = lines.normal[None, :, None, 1]
        J[..., 2] = np.einsum("mjk,lk->mlj", turn, lines.normal)
        S = np.einsum("mlia,ab,mljb->mlij", J, P, J)
        S[..., 0, 0] += var[:, None, 0]
        S[..., 1, 1] += var[:, None, 1]
        a, b, e = S[..., 0, 0], S[..., 0, 1], S[..., 1, 1]
        y0, y1 = r[:, 0, :], r[:, 1, :]
        det = a * e - b * b
        distance = np.where(near, (e * y0 * y0 - 2.0 * b * y0 * y1 + a * y1 * y1) / det, np.inf)
        best = np.argmin(distance, axis=1)
        rows = np.arange(len(q))
        found = near[rows, best]
        spread = np.log(np.where(found, det[rows, best], var[:, 0] * var[:, 1]) / (var[:, 0] * var[:, 1]))
        return [(float(distance[i, best[i]]), int(best[i]), float(spread[i])) if found[i]
                else (math.inf, -1, 0.0) for i in rows]

    def _teammate_fits(self, h: Hypothesis, seen, teammates: tuple[np.ndarray, np.ndarray]):
        """Per robot seen in the own jersey: the Mahalanobis distance^2 to the nearest
        teammate under ``h``, the measurement, its noise (the teammate's spread added) and
        that teammate's position."""
        positions, variances = teammates
        fits = []
        for z, R in seen:
            best = None
            for position, variance in zip(positions, variances):
                noise = R + variance * np.eye(2)  # isotropic: the same in every frame
                d2, _, _ = self._nearest_point(h.x, h.P, z, noise, position[None, :])
                if best is None or d2 < best[0]:
                    best = (d2, z, noise, position)
            fits.append(best)
        return fits

    def _ball_fit(self, h: Hypothesis, balls, teammates_ball):
        """The own ball percept that best fits the teammates' ball under ``h``: its
        Mahalanobis distance^2, measurement, noise and the landmark."""
        position, cov_field = teammates_ball
        c, s = math.cos(h.x[2]), math.sin(h.x[2])
        rotation = np.array([[c, s], [-s, c]])  # field -> robot
        cov_robot = rotation @ cov_field @ rotation.T
        best = None
        for z, R in balls:
            d2, _, _ = self._nearest_point(h.x, h.P, z, R + cov_robot, position[None, :])
            if best is None or d2 < best[0]:
                best = (d2, z, R + cov_robot)
        return best[0], best[1], best[2], position

    # ----------------------------------------------------------------------- best, spawn
    def _choose_best(self, now: int, teammates_ball, percepts: _Percepts) -> None:
        p = self.params
        scores = [h.score for h in self.hypotheses]
        # the best first moves to the best fit on its own side (two near hypotheses and their
        # two twins: the twin of the better one must not win against the worse one)
        current = self.hypotheses[self.best]
        side = max((k for k, h in enumerate(self.hypotheses)
                    if self._near(h.x, current.x, p.twin_mm, p.twin_rad)), key=scores.__getitem__)
        if scores[side] > scores[self.best] + p.switch_margin:
            self.best = side
        candidate = int(np.argmax(scores))
        current = self.hypotheses[self.best]
        twin = self._near(_mirrored(current.x), self.hypotheses[candidate].x,
                          p.twin_mm, p.twin_rad)
        exact = self._near(_mirrored(current.x), self.hypotheses[candidate].x, p.merge_mm,
                           p.merge_rad)
        if twin and not exact:
            # a better fit near the mirrored side (a template, not the tracked twin): its own
            # twin fits as well, so the best moves there and keeps its side
            if scores[candidate] > scores[self.best] + p.switch_margin:
                better = self.hypotheses[candidate]
                current.x, current.P = _mirrored(better.x), better.P.copy()
                current.score, current.validity = better.score, better.validity
        elif scores[candidate] > scores[self.best] + (p.twin_switch_margin if twin else p.switch_margin):
            # the tracked twin fits the field exactly as well, however poorly: only the
            # symmetry cues may switch to it. After a switch to the twin, which half is right
            # is unconfirmed (the team message says so through the pose quality: the ball of
            # a robot that has just switched, maybe wrongly, must not pull its teammates
            # over too)
            if twin:
                self._symmetry_ms = None
            self.best = candidate
        if teammates_ball is not None and percepts.balls:
            h = self.hypotheses[self.best]
            mirror = Hypothesis(x=_mirrored(h.x), P=h.P, score=h.score, validity=h.validity)
            if (self._ball_fit(h, percepts.balls, teammates_ball)[0] <= p.ball_gate_chi2
                    and self._ball_fit(mirror, percepts.balls, teammates_ball)[0] > p.ball_gate_chi2):
                self._symmetry_ms = now  # the ball tells the halves apart (not near the centre)

    def _spawn(self, percepts: _Percepts, cues: _Cues, now: int, odometry: Pose2D) -> None:
        p = self.params
        teammates_ball = cues.ball
        best = self.hypotheses[self.best]
        mirror = _mirrored(best.x)
        if not self._represented(mirror):  # the field's features cannot tell the twins apart:
            # the twin is tracked too, so that the symmetry cues can choose between them
            self.hypotheses.append(Hypothesis(x=mirror, P=best.P.copy(),
                                              score=best.score - p.spawn_handicap,
                                              validity=best.validity))
        poor = best.validity < p.spawn_validity
        if not poor:
            self._poor_since_ms = None
        elif self._poor_since_ms is None:
            self._poor_since_ms = now
        # a ball-only robot (no field feature for a while) that sees the ball and a teammate
        # may be anywhere: templates as often as when lost, while the teammate's message is fresh
        searching = poor or (now - self._last_feature_ms >= p.cooperative_after_ms
                             and cues.teammates is not None and bool(percepts.teammates))
        interval = p.spawn_lost_interval_ms if searching else p.spawn_interval_ms
        if now - self._last_spawn_ms < interval:
            return
        # once poor, only what was seen since (a kidnap: the older percepts are from elsewhere)
        since = None if self._poor_since_ms is None else self._poor_since_ms - p.poor_margin_ms
        points, lines, circles = self._recent_features(now, odometry, since)
        dynamic = {}
        if teammates_ball is not None:
            dynamic["ball"] = teammates_ball[0][None, :]
            points += [PointFeature("ball", (float(z[0]), float(z[1]))) for z, _ in percepts.balls]
        if cues.teammates is not None:
            dynamic["teammate"] = cues.teammates[0]
        if len(points) + len(circles) + len(lines) < 2 and not circles:
            return
        self._last_spawn_ms = now
        candidates = self.templates.candidates(points, lines, circles, dynamic)
        if self.debug_requested("templates"):
            self.debug("templates", [(c.pose, c.support) for c in candidates])
        P = np.diag([p.spawn_std_mm ** 2, p.spawn_std_mm ** 2, p.spawn_std_rad ** 2])
        floor = min(h.score for h in self.hypotheses)
        for candidate in candidates:
            x = np.array(candidate.pose)
            if self._represented(x):
                continue
            if not poor and self._represented(_mirrored(x)):
                continue  # the twin of a hypothesis: only the symmetry cues can tell them apart
            start = (best.score - p.spawn_handicap) if poor else min(floor, best.score - p.spawn_handicap)
            self.hypotheses.append(Hypothesis(x=x, P=P.copy(), score=start, validity=0.5))

    def _represented(self, x: np.ndarray) -> bool:
        p = self.params
        return any(self._near(h.x, x, p.merge_mm, p.merge_rad) for h in self.hypotheses)

    @staticmethod
    def _near(a: np.ndarray, b: np.ndarray, distance_mm: float, angle_rad: float) -> bool:
        return (math.hypot(a[0] - b[0], a[1] - b[1]) < distance_mm
                and abs(wrap_angle(a[2] - b[2])) < angle_rad)

    def _remember(self, percepts: _Percepts, inputs: Inputs, now: int, odometry: Pose2D) -> None:
        """Buffer this frame's features with the odometry they were seen at."""
        for kind, z, _ in percepts.points:
            self._buffer.append((now, kind, (float(z[0]), float(z[1])), odometry))
        for z, _ in percepts.teammates:
            self._buffer.append((now, "teammate", (float(z[0]), float(z[1])), odometry))
        if percepts.post_pair is not None:
            for z in (percepts.post_pair[0], percepts.post_pair[2]):
                self._buffer.append((now, "post", (float(z[0]), float(z[1])), odometry))
        for start, end, _ in percepts.lines:
            self._line_buffer.append((now, LineFeature((float(start[0]), float(start[1])),
                                                       (float(end[0]), float(end[1]))), odometry))
        circle = inputs[CenterCirclePercepts].circle
        if circle is not None and circle.orientation_robot_rad is not None:
            self._circle_buffer.append((now, CircleFeature(circle.position_robot_mm,
                                                           circle.orientation_robot_rad), odometry))
        horizon = now - self.params.percept_buffer_ms
        for buffer in (self._buffer, self._line_buffer, self._circle_buffer):
            while buffer and buffer[0][0] < horizon:
                buffer.popleft()

    def _recent_features(self, now: int, odometry: Pose2D, since_ms: int | None = None):
        """The buffered features (seen at ``since_ms`` or later) in the robot frame now
        (through the odometry since)."""
        def here(seen_at: Pose2D, q) -> tuple[float, float]:
            return to_parent(pose_delta(odometry, seen_at), *q)

        start = -10 ** 12 if since_ms is None else since_ms
        points = [PointFeature(kind, here(at, q)) for t, kind, q, at in self._buffer if t >= start]
        lines = [LineFeature(here(at, line.start_robot_mm), here(at, line.end_robot_mm))
                 for t, line, at in self._line_buffer if t >= start]
        circles = []
        for t, circle, at in self._circle_buffer:
            if t < start:
                continue
            delta = pose_delta(odometry, at)
            circles.append(CircleFeature(here(at, circle.position_robot_mm),
                                         wrap_angle(circle.orientation_robot_rad + delta.theta_rad)))
        return points, lines, circles

    def _merge_and_prune(self) -> None:
        p = self.params
        best = self.hypotheses[self.best]
        order = sorted(range(len(self.hypotheses)),
                       key=lambda i: (i != self.best, -self.hypotheses[i].score))
        kept: list[Hypothesis] = []
        for i in order:
            h = self.hypotheses[i]
            if h is not best and h.score < best.score - p.prune_margin:
                continue
            near = next((k for k in kept if self._near(k.x, h.x, p.merge_mm, p.merge_rad)), None)
            if near is not None:
                if h.score > near.score:  # only the best comes before a better one: it moves
                    # there, as its twin would merge into the better one on the other side
                    near.x, near.P, near.score, near.validity = h.x, h.P, h.score, h.validity
                continue
            kept.append(h)
            if len(kept) >= p.max_hypotheses:
                break
        self.hypotheses = kept
        self.best = 0

    # ----------------------------------------------------------------------- outputs
    def _outputs(self, now: int) -> tuple[RobotPose, PoseHypotheses]:
        p = self.params
        best = self.hypotheses[self.best]
        x, P = best.x, best.P
        std_x, std_y = math.sqrt(max(P[0, 0], 0.0)), math.sqrt(max(P[1, 1], 0.0))
        std_theta = math.sqrt(max(P[2, 2], 0.0))
        spread = min(1.0 - math.hypot(std_x, std_y) / p.quality_zero_std_mm,
                     1.0 - std_theta / p.quality_zero_std_rad)
        quality = max(0.0, min(1.0, spread)) * min(1.0, best.validity / p.spawn_validity)
        symmetry = 0.0 if self._symmetry_ms is None else \
            math.exp(-(now - self._symmetry_ms) / p.symmetry_memory_ms)
        scores = np.array([h.score for h in self.hypotheses])
        weights = np.exp(scores - scores.max())
        weights /= weights.sum()
        order = [self.best] + [i for i in np.argsort(-scores) if i != self.best]
        hypotheses = PoseHypotheses(hypotheses=tuple(
            PoseHypothesis(pose_field=Pose2D(float(self.hypotheses[i].x[0]),
                                             float(self.hypotheses[i].x[1]),
                                             float(wrap_angle(self.hypotheses[i].x[2]))),
                           covariance_field=_cov3(self.hypotheses[i].P),
                           weight=float(weights[i]), validity=float(self.hypotheses[i].validity))
            for i in order))
        pose = RobotPose(pose_field=Pose2D(float(x[0]), float(x[1]), float(wrap_angle(x[2]))),
                         std_x_mm=std_x, std_y_mm=std_y, std_theta_rad=std_theta,
                         covariance_field=_cov3(P), quality=quality,
                         hypotheses=len(self.hypotheses), symmetry_confidence=symmetry)
        return pose, hypotheses
