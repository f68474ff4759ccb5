"""Kick and stand-up benchmark on the dynamic Nao in DART (issue 6, kick half).

The motion selector drives one articulated Nao of a ``PhysicsWorld(fidelity="dynamic")``
with the ball, in 10 ms ticks, as the robot stack would: joint targets and stiffness from
the selector, body angles (roll, tilt) from the torso's orientation.

* kicks: the robot stands 1 s (the ball out of reach), the ball is placed in front of a
  foot (robot frame ``x`` 0.15-0.165 m: the toes touch it, ``y`` +-0.04-0.06 m), the kick
  target lies 3 m from the ball in a requested direction (front kicks: -25..25 deg, side kicks: +-65..90 deg, seeded). The
  ball's travel and direction are taken when it has stopped (or after ``roll_timeout_s``);
  a fall is any fallen flag from the kick request to the end of the roll;
* stand-ups: the ball is put out of reach (``AWAY_BALL_MM``; the world starts it where the
  robot stands), the robot is laid on its front or back (yaw, +-50 mm offsets, seeded), limp
  for 0.5 s, then the selector stands it up by itself (fallen state, tilt sign). Success:
  the selector has left the special action within ``standup_timeout_s`` and for the
  following 2 s the robot is never fallen and ends with its torso within 3 cm of the
  standing height. The stand-up trials give the selector the gyro, the FSRs and the
  measured joint angles too (the upright handover and the stand-up's balance feedback
  read them); the kick trials only the body angles;
* referee: a robot that fell is put back on its feet (``referee_trial``): the selector
  must hand over to the stand instead of playing a stand-up, and the robot stays up.

``measure_standup`` runs the stand-up trials alone; ``standup_trace`` records one. The
kick and stand-up functions take ``physics`` (the world's ``PhysicsParams``; default: the
dynamic fidelity with the world's default servo model, the DC motors), e.g. to measure the
``"rated"`` servos or other contact parameters.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from match_runtime.messages import MotionOutput, Pose2D
from robot_agent.motion_engine import nao_model as nao
from robot_agent.motion_engine.motion_selector import FALLEN, SPECIAL, MotionCommand, MotionSelector
from robot_agent.motion_engine.walking_engine import WalkSensors
from world_sim.nao_model import JOINT_NAMES
from world_sim.physics import PhysicsParams, PhysicsWorld

TICK_S = 0.01
KEY = (1, 1)
FRONT_DIRECTIONS_DEG = (-25.0, 25.0)
SIDE_DIRECTIONS_DEG = (65.0, 90.0)
KICK_TARGET_DISTANCE_M = 3.0
STANDING_HEIGHT_TOLERANCE_M = 0.03
STABLE_AFTER_S = 2.0
AWAY_BALL_MM = (2000.0, 0.0)  # stand-up trials: the ball out of reach (it starts where the robot lies)


class _Trial:
    """One robot, the ball and a motion selector, stepped together."""

    def __init__(self, imu_and_fsr: bool = False, physics: PhysicsParams | None = None) -> None:
        self.imu_and_fsr = imu_and_fsr
        self.physics = PhysicsWorld([KEY], physics if physics is not None
                                    else PhysicsParams(fidelity="dynamic"))
        self.robot = self.physics.dynamic_world.robot(KEY)
        self.selector = MotionSelector()
        self.stand = self.selector.walking.stand_joints()
        self.frame = None

    def stand_up_straight(self, seconds: float) -> None:
        self.robot.reset_standing(Pose2D(0.0, 0.0, 0.0), self._names(self.stand))
        self.run(MotionCommand(), seconds)

    def stand_up_straight_without_ball(self, seconds: float) -> None:
        """Stand as ``stand_up_straight`` with the ball out of reach (stand-up trials)."""
        self.physics.set_ball(*AWAY_BALL_MM)
        self.stand_up_straight(seconds)

    @staticmethod
    def _names(joints: np.ndarray) -> dict[str, float]:
        return dict(zip(JOINT_NAMES, nao.to_names(joints, JOINT_NAMES)))

    def body_angles(self) -> tuple[float, float]:
        """(roll, tilt) of the torso, rad; tilt > 0: leaning forward."""
        r = self.robot.torso_rotation()
        return (math.atan2(r[2, 1], r[2, 2]), math.asin(min(max(-r[2, 0], -1.0), 1.0)))

    def sensors(self) -> WalkSensors:
        if not self.imu_and_fsr:
            return WalkSensors(body_angles=self.body_angles())
        truth = self.robot.truth()
        gyro = truth.gyro_radps
        return WalkSensors(gyro=(float(gyro[0]), float(gyro[1])), body_angles=self.body_angles(),
                           joint_angles=nao.from_names(truth.joint_angles_rad, JOINT_NAMES),
                           fsr_left=tuple(truth.fsr_left_kg), fsr_right=tuple(truth.fsr_right_kg))

    def tick(self, command: MotionCommand, ball: tuple[float, float] | None = None):
        self.frame = frame = self.selector.tick(command, self.sensors(), ball=ball)
        # targets and stiffness per joint, as the robot stack sends them in a match
        self.physics.command_motion(*KEY, MotionOutput(Pose2D(0.0, 0.0, 0.0), None, 0.0,
                                                       nao.to_names(frame.joints, JOINT_NAMES),
                                                       joint_stiffness=nao.to_names(frame.stiffness,
                                                                                    JOINT_NAMES)))
        self.physics.step(TICK_S)
        return frame

    def run(self, command: MotionCommand, seconds: float) -> None:
        for _ in range(round(seconds / TICK_S)):
            self.tick(command)

    def robot_frame(self) -> tuple[float, float, float]:
        """The motion engine's robot frame (field, m and rad): fixed to the feet, so that
        the standing ankles are at ``stand_feet`` (the torso sways during a kick)."""
        left, right = self.robot.sole_points_world()
        heading = math.atan2(left[1] - right[1], left[0] - right[0]) - math.pi / 2.0
        feet = self.selector.kick.stand_feet
        back = (feet[0][0] + feet[1][0]) / 2.0  # the ankles' x in the robot frame
        c, s = math.cos(heading), math.sin(heading)
        mid_x, mid_y = (left[0] + right[0]) / 2.0, (left[1] + right[1]) / 2.0
        return (mid_x - c * back, mid_y - s * back, heading)

    def ball_robot(self) -> tuple[float, float]:
        """The ball in the robot frame (m)."""
        x, y, heading = self.robot_frame()
        ball = self.physics.ball_position_mm()
        dx, dy = ball.x / 1000.0 - x, ball.y / 1000.0 - y
        c, s = math.cos(heading), math.sin(heading)
        return (c * dx + s * dy, -s * dx + c * dy)


def kick_trial(ball_robot_m: tuple[float, float], direction_rad: float,
               roll_timeout_s: float = 8.0, physics: PhysicsParams | None = None) -> dict:
    """One kick towards ``direction_rad`` (robot frame) of a ball at ``ball_robot_m``:
    the ball's travel (m), its direction error (deg) and whether the robot fell."""
    trial = _Trial(physics=physics)
    trial.stand_up_straight_without_ball(1.0)  # not in the feet while the robot settles
    x, y, heading = trial.robot_frame()
    c, s = math.cos(heading), math.sin(heading)
    bx = x + c * ball_robot_m[0] - s * ball_robot_m[1]
    by = y + s * ball_robot_m[0] + c * ball_robot_m[1]
    trial.physics.set_ball(bx * 1000.0, by * 1000.0)
    target = (ball_robot_m[0] + KICK_TARGET_DISTANCE_M * math.cos(direction_rad),
              ball_robot_m[1] + KICK_TARGET_DISTANCE_M * math.sin(direction_rad))
    command = MotionCommand("kick", kick_target=target)
    fell, kicked, started = False, False, False
    for _ in range(round((3.0 + roll_timeout_s) / TICK_S)):
        frame = trial.tick(command if not kicked else MotionCommand(), trial.ball_robot())
        started = started or frame.motion == "kick"
        kicked = kicked or (started and frame.motion != "kick")
        fell = fell or trial.robot.fallen
        speed = trial.physics.ball_velocity_mmps()
        if kicked and math.hypot(speed.x, speed.y) < 5.0:
            break
    ball = trial.physics.ball_position_mm()
    dx, dy = ball.x / 1000.0 - bx, ball.y / 1000.0 - by
    distance = math.hypot(dx, dy)
    wanted = heading + direction_rad
    error = abs(math.degrees(math.remainder(math.atan2(dy, dx) - wanted, 2.0 * math.pi)))
    return {"distance_m": distance, "angle_error_deg": error if distance > 0.01 else 180.0,
            "fell": fell}


def standup_trial(face_down: bool, yaw_rad: float, offset_mm: tuple[float, float],
                  standup_timeout_s: float = 12.0, physics: PhysicsParams | None = None) -> bool:
    """Lay the robot down, let the selector stand it up; see the module doc for success."""
    trial = _Trial(imu_and_fsr=True, physics=physics)
    trial.stand_up_straight_without_ball(0.5)
    standing_height = trial.robot.torso_height_m()
    trial.physics.lay_robot_down(*KEY, Pose2D(offset_mm[0], offset_mm[1], yaw_rad), face_down)
    trial.robot.set_stiffness(0.0)
    for _ in range(50):  # limp, settling
        trial.physics.step(TICK_S)
    command = MotionCommand()
    played = False
    for _ in range(round(standup_timeout_s / TICK_S)):
        frame = trial.tick(command)
        played = played or frame.motion == SPECIAL
        if played and frame.motion != SPECIAL:
            break
    else:
        return False
    return _stays_up(trial, command, standing_height)


def standup_trace(face_down: bool, yaw_rad: float, seconds: float,
                  physics: PhysicsParams | None = None) -> dict:
    """Lay the robot down and record ``seconds`` of the selector standing it up: per tick
    the special action playing, the torso's tilt from vertical (rad) and height (m), and
    the measured joint angles (rad, ``JOINT_NAMES`` order)."""
    trial = _Trial(imu_and_fsr=True, physics=physics)
    trial.stand_up_straight_without_ball(0.5)
    trial.physics.lay_robot_down(*KEY, Pose2D(0.0, 0.0, yaw_rad), face_down)
    trial.robot.set_stiffness(0.0)
    for _ in range(50):
        trial.physics.step(TICK_S)
    special, tilt, height, joints = [], [], [], []
    for _ in range(round(seconds / TICK_S)):
        special.append(trial.tick(MotionCommand()).special)
        tilt.append(trial.robot.torso_tilt_rad())
        height.append(trial.robot.torso_height_m())
        joints.append(trial.robot.joint_angles_true())
    return {"special": special, "tilt_rad": np.array(tilt), "height_m": np.array(height),
            "joints_rad": np.array(joints)}


def _stays_up(trial: _Trial, command: MotionCommand, standing_height: float) -> bool:
    """Never fallen for ``STABLE_AFTER_S``, then the torso near the standing height."""
    for _ in range(round(STABLE_AFTER_S / TICK_S)):
        trial.tick(command)
        if trial.robot.fallen:
            return False
    return trial.robot.torso_height_m() >= standing_height - STANDING_HEIGHT_TOLERANCE_M


def referee_trial(face_down: bool, lying_s: float = 1.0) -> dict:
    """A robot falls (laid on its front or back, the selector takes it as fallen), lies
    ``lying_s`` and is then put back on its feet standing (as a referee does): whether the
    selector played a stand-up after that, and whether the robot stayed up."""
    trial = _Trial(imu_and_fsr=True)
    trial.stand_up_straight_without_ball(0.5)
    standing_height = trial.robot.torso_height_m()
    trial.selector.auto_stand_up = False  # lying still until the referee comes
    trial.physics.lay_robot_down(*KEY, Pose2D(0.0, 0.0, 0.0), face_down)
    command = MotionCommand()
    for _ in range(round(lying_s / TICK_S)):
        trial.tick(command)
    fallen_before = trial.selector.state == FALLEN
    trial.selector.auto_stand_up = True
    trial.robot.reset_standing(Pose2D(0.0, 0.0, 0.0), trial._names(trial.stand))
    played = False
    for _ in range(round(1.0 / TICK_S)):
        played = played or trial.tick(command).motion == SPECIAL
    return {"fallen_before": fallen_before, "played_stand_up": played,
            "stayed_up": _stays_up(trial, command, standing_height)}


def measure_standup(seed: int = 0, trials: int = 10, physics: PhysicsParams | None = None) -> dict:
    """Stand-up success fractions from front and back (``trials`` each, seeded poses)."""
    return _standup_series(np.random.default_rng(seed), trials, physics)


def _standup_series(rng: np.random.Generator, standups: int,
                    physics: PhysicsParams | None = None) -> dict:
    successes = {}
    for face_down, name in ((True, "front"), (False, "back")):
        count = 0
        for i in range(standups):
            yaw = float(rng.uniform(-math.pi, math.pi))
            offset = (float(rng.uniform(-50.0, 50.0)), float(rng.uniform(-50.0, 50.0)))
            ok = standup_trial(face_down, yaw, offset, physics=physics)
            count += ok
            print(f"stand up from {name} {i + 1}/{standups}: yaw {math.degrees(yaw):.0f} deg: "
                  f"{'up' if ok else 'FAILED'}", file=sys.stderr, flush=True)
        successes[name] = count / standups if standups else 0.0
    return {"standup_trials": standups, "standup_success_front": successes["front"],
            "standup_success_back": successes["back"]}


def _kick_series(rng: np.random.Generator, kicks: int, side: bool,
                 physics: PhysicsParams | None = None) -> list[dict]:
    results = []
    low, high = SIDE_DIRECTIONS_DEG if side else FRONT_DIRECTIONS_DEG
    for i in range(kicks):
        foot = 1.0 if rng.random() < 0.5 else -1.0
        ball = (float(rng.uniform(0.15, 0.165)), foot * float(rng.uniform(0.04, 0.06)))
        direction = math.radians(float(rng.uniform(low, high)))
        if side:
            direction *= -foot  # the inner side of the foot: the ball goes across the robot
        result = kick_trial(ball, direction, physics=physics)
        results.append(result)
        print(f"{'side' if side else 'front'} kick {i + 1}/{kicks}: ball ({ball[0]:.3f}, "
              f"{ball[1]:.3f}) m, {math.degrees(direction):.1f} deg: "
              f"{result['distance_m']:.2f} m, error {result['angle_error_deg']:.1f} deg"
              f"{', FELL' if result['fell'] else ''}", file=sys.stderr, flush=True)
    return results


def measure_kick_and_standup(seed: int = 0, kicks: int = 20, standups: int = 10,
                             physics: PhysicsParams | None = None) -> dict:
    """Kick distance and direction error and falls (front kicks ``kicks``, side kicks half
    as many, at least one), and stand-up success fractions from front and back."""
    rng = np.random.default_rng(seed)
    front = _kick_series(rng, kicks, False, physics)
    side = _kick_series(rng, max(1, kicks // 2), True, physics)
    standup = _standup_series(rng, standups, physics)

    def mean(rows, key):
        return float(np.mean([r[key] for r in rows])) if rows else 0.0

    return {
        "kicks": len(front),
        "kick_distance_m_mean": mean(front, "distance_m"),
        "kick_distance_m_min": min((r["distance_m"] for r in front), default=0.0),
        "kick_angle_error_deg_mean": mean(front, "angle_error_deg"),
        "kick_falls": sum(r["fell"] for r in front),
        "side_kicks": len(side),
        "side_kick_distance_m_mean": mean(side, "distance_m"),
        "side_kick_angle_error_deg_mean": mean(side, "angle_error_deg"),
        "side_kick_falls": sum(r["fell"] for r in side),
        **standup,
    }


def measure_kick(seed: int = 0, kicks: int = 20, physics: PhysicsParams | None = None) -> dict:
    """The kick figures alone: the same seeded kicks as :func:`measure_kick_and_standup`."""
    figures = measure_kick_and_standup(seed, kicks, standups=0, physics=physics)
    return {key: value for key, value in figures.items() if not key.startswith("standup")}
