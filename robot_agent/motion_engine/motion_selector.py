"""Motion selection: walk (standing included), kick, special actions, with safe handovers.

States and transitions (one :meth:`MotionSelector.tick` per 10 ms):

* ``walk``: the walking engine runs; a stand request makes it stop. A kick or a special
  action is requested from the walking engine as a stop first and starts only on the
  tick the engine reports ``stable_to_stop`` (standing, CoM at rest);
* ``kick``: the kick engine plays one kick from and back to the walk's standing posture
  (a kick request kicks once; it re-arms when the request kind changes); then ``walk``;
* ``special``: a special action plays to its end (it is not interrupted; its frames
  marked ``balance`` read the body angles and joint angles, see special_actions); a held
  action (``sit``, ``goalie_block``) keeps its last posture while requested, plays its
  exit frames when left, then ``transition``;
* ``transition``: joints interpolate to the walk's standing posture over
  ``crouchingDownPhaseLength``; then the walking engine restarts standing;
* ``fallen``: body roll/tilt beyond ``fallDownAngle`` (walking engine or here) or the
  hardware's fall flag: all motion stops, joints are held limp (stiff again once the body
  angles show the robot upright, see the upright handover). Stand-up: requested as a
  special action, or automatically (``auto_stand_up``) after ``fallen_settle`` s while
  the body angles show the robot lying, front or back by the sign of the body tilt; an external fall flag holds the state until it
  clears (the kinematic world lifts robots itself), then ``transition``.
* upright handover (:class:`UprightHandover`): fallen or standing up, a robot whose IMU
  shows it upright (roll and tilt small) and at rest (small angular rate) for a while is
  on its feet (a referee put it there, or the stand-up is as good as done): it hands over
  to ``transition`` at once instead of playing (the rest of) a stand-up, which would
  throw a standing robot over. During a stand-up this also needs the feet to carry the
  robot (FSRs; without FSR readings the stand-up plays to its end), and not in a frame
  marked ``onFeet`` (the robot squats on its feet there and the frames finish the rise:
  the handover's straight interpolation to the stand would throw it over);
* a stand-up that ends with the robot still lying (a roll from the back ends on the
  front) starts the stand-up for the side it now lies on.

Only the walk moves the robot: ``torso_delta`` is zero in every other state, and the
odometry is this selector's integral of it (continuous across walking engine resets).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from msgspec import Struct

from robot_agent.motion_engine import nao_model as nao
from robot_agent.motion_engine import poses
from robot_agent.motion_engine.kick_engine import KickEngine
from robot_agent.motion_engine.poses import Pose
from robot_agent.motion_engine.special_actions import SpecialActionPlayer
from robot_agent.motion_engine.walking_engine import (
    NO_SENSORS,
    WalkFrame,
    WalkingEngine,
    WalkSensors,
)

WALK, KICK, SPECIAL, TRANSITION, FALLEN = "walk", "kick", "special", "transition", "fallen"
KINDS = ("stand", "walk_speed", "walk_to", "kick", "special_action")
STAND_UP_FRONT, STAND_UP_BACK = "stand_up_front", "stand_up_back"
STAND_UPS = (STAND_UP_FRONT, STAND_UP_BACK)


class UprightHandover(Struct, frozen=True, forbid_unknown_fields=True):
    """When a fallen or standing-up robot counts as on its feet (see the module doc)."""

    upright_rad: float = 0.25  # roll and tilt at most this
    rest_radps: float = 0.3  # roll and tilt rate at most this (gyro, else the angles' change)
    rest_s: float = 0.3  # for this long
    feet_load_fraction: float = 0.8  # stand-ups: the FSRs carry this part of the robot's mass

    def __post_init__(self) -> None:
        if not 0.0 < self.upright_rad < 1.0:
            raise ValueError("UprightHandover.upright_rad must be in (0, 1) rad")
        if not self.rest_radps > 0.0:
            raise ValueError("UprightHandover.rest_radps must be > 0 rad/s")
        if not 0.0 < self.rest_s <= 5.0:
            raise ValueError("UprightHandover.rest_s must be in (0, 5] s")
        if not 0.0 < self.feet_load_fraction <= 1.0:
            raise ValueError("UprightHandover.feet_load_fraction must be in (0, 1]")


@dataclass(frozen=True, eq=False)
class MotionCommand:
    """What to do (robot frame, SI units). A new object is a new request (walk_to
    re-targets only then)."""

    kind: str = "stand"  # one of KINDS
    speed: tuple[float, float, float] = (0.0, 0.0, 0.0)  # walk_speed: m/s, m/s, rad/s
    target: Pose = (0.0, 0.0, 0.0)  # walk_to: pose relative to the robot now
    kick_target: tuple[float, float] | None = None  # kick: target point (m)
    kick_direction: float | None = None  # kick without a target: direction (rad); the
    # target is then 1 m from the ball (given to tick) in this direction
    kick_speed: float | None = None  # kick: strike speed (m/s), None: default
    special: str = ""  # special_action: its name

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"MotionCommand.kind must be one of {', '.join(KINDS)}, "
                             f"got {self.kind!r}")


STAND_COMMAND = MotionCommand()


@dataclass(frozen=True)
class KickEvent:
    """The kick's foot reaches the ball on this tick (robot frame)."""

    direction: float  # rad
    strike_speed: float  # m/s
    ball: tuple[float, float]  # m, where the kick expected it


@dataclass(frozen=True)
class MotionFrame:
    motion: str  # WALK, KICK, SPECIAL, TRANSITION, FALLEN
    joints: np.ndarray  # 26 angles (rad)
    stiffness: np.ndarray  # 26, 0 .. 1
    torso_delta: Pose  # planned body motion over this tick, robot frame (m, rad)
    odometry: Pose
    speed: tuple[float, float, float]
    standing: bool  # not moving and stable: another motion may start
    after_preview: Pose  # where the robot will be when a new request takes effect
    kick: KickEvent | None
    fallen: bool
    special: str  # the special action playing, "" otherwise
    walk: WalkFrame | None  # the walking engine's frame on walk ticks


class MotionSelector:
    """See the module doc."""

    def __init__(self, walking: WalkingEngine | None = None, kick: KickEngine | None = None,
                 special: SpecialActionPlayer | None = None, auto_stand_up: bool = True,
                 fallen_settle: float = 0.5, upright: UprightHandover | None = None) -> None:
        self.walking = walking if walking is not None else WalkingEngine()
        w = self.walking
        if kick is None:
            pose = w.pose
            feet = tuple(poses.relative(pose, f)[:2] for f in w.pattern.feet)
            kick = KickEngine(w.params, w.stand_joints(), feet, w.zh, dt=w.dt)  # type: ignore[arg-type]
        self.kick = kick
        self.special = special if special is not None else SpecialActionPlayer(dt=w.dt)
        self.auto_stand_up = auto_stand_up
        self.fallen_settle_ticks = max(1, round(fallen_settle / w.dt))
        self.upright = upright if upright is not None else UprightHandover()
        self._upright_ticks = max(1, round(self.upright.rest_s / w.dt))
        self._upright_count = 0
        self._last_angles: tuple[float, float] | None = None
        self.state = WALK
        self.odometry: Pose = poses.ZERO
        self._joints = w.stand_joints()
        self._stiffness = np.zeros(nao.NUM_JOINTS)
        self._command: MotionCommand | None = None
        self._kick_armed = True
        self._special_played = ""  # played once per request: re-armed when it changes
        self._fallen_ticks = 0
        self._external_fall = False
        self._transition_from = self._joints.copy()
        self._transition_count = 0
        self._transition_ticks = max(1, round(w.params.crouching_down_phase_length / w.dt))
        self._ball: tuple[float, float] | None = None

    # ----------------------------------------------------------------------- one tick
    def tick(self, command: MotionCommand = STAND_COMMAND, sensors: WalkSensors = NO_SENSORS,
             ball: tuple[float, float] | None = None, head: tuple[float, float] = (0.0, 0.0),
             fallen: bool = False) -> MotionFrame:
        """``ball``: the ball (robot frame, m) for the kick; ``fallen``: the hardware's
        fall flag (kinematic world)."""
        fresh = command is not self._command
        self._command = command
        self._ball = ball
        if command.kind != "kick":
            self._kick_armed = True
        if command.kind != "special_action" or command.special != self._special_played:
            self._special_played = ""
        if fallen and self.state != FALLEN:
            self._enter_fallen(external=True)
        if self.state != FALLEN and self.state != SPECIAL and self._tilted(sensors):
            self._enter_fallen(external=False)
        at_rest = self._upright_at_rest(sensors)

        if self.state == FALLEN:
            if at_rest and not self._external_fall:
                return self._hand_over_upright(head)
            return self._fallen(command, fresh, sensors, head, fallen)
        if self.state == KICK:
            return self._kick_tick(ball, head)
        if self.state == SPECIAL:
            if (at_rest and self.special.name in STAND_UPS and not self.special.on_feet
                    and self._feet_loaded(sensors)):
                return self._hand_over_upright(head)
            return self._special_tick(command, head, sensors)
        if self.state == TRANSITION:
            return self._transition_tick(head)
        return self._walk_tick(command, fresh, sensors, head)

    # ----------------------------------------------------------------------- states
    def _walk_tick(self, command: MotionCommand, fresh: bool, sensors: WalkSensors,
                   head: tuple[float, float]) -> MotionFrame:
        w = self.walking
        kind = command.kind
        if kind == "walk_speed":
            w.request_speed(*command.speed)
        elif kind == "walk_to":
            if fresh or w.pattern.request.kind != "target":
                w.request_target(command.target)
        else:
            w.request_stand()
        frame = w.tick(sensors, head)
        if frame.fallen:
            self._enter_fallen(external=False)
            return self._fallen(command, False, sensors, head, False)
        self.odometry = poses.wrapped(poses.compose(self.odometry, frame.torso_delta))
        self._joints, self._stiffness = frame.joints, frame.stiffness
        out = MotionFrame(WALK, frame.joints, frame.stiffness, frame.torso_delta,
                          self.odometry, frame.speed, frame.stable_to_stop,
                          frame.after_preview, None, False, "", frame)
        if frame.stable_to_stop:
            if kind == "kick" and self._kick_armed:
                self._kick_armed = False
                target = self._kick_target(command)
                self.kick.stand_joints = w.stand_joints()
                self.kick.start(target, command.kick_speed, self._ball)
                self.state = KICK
            elif (kind == "special_action" and command.special
                  and command.special != self._special_played):
                self._start_special(command.special)
        return out

    def _kick_target(self, command: MotionCommand) -> tuple[float, float]:
        if command.kick_target is not None:
            return command.kick_target
        ball = self._ball if self._ball is not None else (0.15, 0.0)
        direction = command.kick_direction or 0.0
        return (ball[0] + math.cos(direction), ball[1] + math.sin(direction))

    def _kick_tick(self, ball: tuple[float, float] | None,
                   head: tuple[float, float]) -> MotionFrame:
        frame = self.kick.tick(ball)
        event = None
        if frame.contact and frame.plan is not None:
            event = KickEvent(frame.plan.direction, frame.plan.strike_speed, frame.plan.ball)
        joints = frame.joints.copy()
        joints[nao.HEAD_YAW], joints[nao.HEAD_PITCH] = head
        self._joints, self._stiffness = joints, frame.stiffness
        if frame.done:
            self.walking.reset()  # standing at rest on both feet again
            self.state = WALK
        return self._still(KICK, event=event, standing=False)

    def _start_special(self, name: str) -> None:
        self.special.start(name, self._joints)
        self._special_played = name
        self.state = SPECIAL

    def _special_tick(self, command: MotionCommand, head: tuple[float, float],
                      sensors: WalkSensors = NO_SENSORS) -> MotionFrame:
        player = self.special
        frame = player.tick(sensors.body_angles, sensors.joint_angles)  # balance feedback
        self._joints, self._stiffness = frame.joints, frame.stiffness
        if frame.done:
            action = player.actions[frame.name]
            requested = command.kind == "special_action" and command.special == frame.name
            if frame.name in STAND_UPS and self._lying(sensors):
                self._start_special(self._stand_up_for(sensors))  # try again from this side
            elif not frame.exiting and action.hold and requested:
                pass  # keep the posture while it is requested
            elif not frame.exiting and action.hold and player.leave():
                pass  # the exit frames play from the next tick
            elif (command.kind == "special_action" and command.special
                  and command.special != frame.name):
                self._start_special(command.special)
            else:
                self._begin_transition()
        return self._still(SPECIAL, special=frame.name)

    def _begin_transition(self) -> None:
        self.state = TRANSITION
        self._transition_from = np.array(self._joints, dtype=float)
        self._transition_count = 0

    def _transition_tick(self, head: tuple[float, float]) -> MotionFrame:
        w = self.walking
        self._transition_count += 1
        u = min(1.0, self._transition_count / self._transition_ticks)
        target = w.stand_joints()
        joints = self._transition_from + (target - self._transition_from) * u
        joints[nao.HEAD_YAW], joints[nao.HEAD_PITCH] = head
        self._joints = joints
        self._stiffness = np.maximum(self._stiffness, w.params.leg_joint_hardness * u)
        if u >= 1.0:
            w.reset()
            self.state = WALK
        return self._still(TRANSITION)

    def _enter_fallen(self, external: bool) -> None:
        self.state = FALLEN
        self._fallen_ticks = 0
        self._external_fall = external

    def _fallen(self, command: MotionCommand, fresh: bool, sensors: WalkSensors,
                head: tuple[float, float], flag: bool) -> MotionFrame:
        self._fallen_ticks += 1
        # limp while lying; held (stiff) once upright, so that a robot put on its feet
        # does not fold up while the upright handover waits for it to be at rest
        held = not self._external_fall and self._upright(sensors)
        self._stiffness = np.full(nao.NUM_JOINTS, self.walking.params.leg_joint_hardness if held
                                  else 0.0)
        if self._external_fall:
            if not flag:
                self._begin_transition()
                return self._still(TRANSITION)
        else:
            name = ""
            if command.kind == "special_action" and command.special in (STAND_UP_FRONT,
                                                                        STAND_UP_BACK):
                name = command.special
            elif (self.auto_stand_up and self._fallen_ticks >= self.fallen_settle_ticks
                  and (sensors.body_angles is None or self._lying(sensors))):
                name = self._stand_up_for(sensors)  # lying: not when put (half) upright
            if name:
                self._start_special(name)
                return self._special_tick(command, head, sensors)
        return self._still(FALLEN, fallen=True)

    @staticmethod
    def _stand_up_for(sensors: WalkSensors) -> str:
        tilt = sensors.body_angles[1] if sensors.body_angles is not None else 0.0
        return STAND_UP_FRONT if tilt > 0.0 else STAND_UP_BACK

    def _lying(self, sensors: WalkSensors) -> bool:
        if sensors.body_angles is None:
            return False
        limit = self.walking.params.fall_down_angle
        return max(abs(sensors.body_angles[0]), abs(sensors.body_angles[1])) > limit

    def _tilted(self, sensors: WalkSensors) -> bool:
        if self.state == WALK:
            return False  # the walking engine checks itself
        return self._lying(sensors)

    def _upright(self, sensors: WalkSensors) -> bool:
        angles = sensors.body_angles
        return angles is not None and max(abs(angles[0]), abs(angles[1])) <= self.upright.upright_rad

    def _upright_at_rest(self, sensors: WalkSensors) -> bool:
        """Upright and at rest for ``rest_s`` (counted every tick, whatever the state)."""
        angles = sensors.body_angles
        last, self._last_angles = self._last_angles, angles
        if angles is None:
            self._upright_count = 0
            return False
        h = self.upright
        if sensors.gyro is not None:
            rate = max(abs(sensors.gyro[0]), abs(sensors.gyro[1]))
        elif last is not None:
            rate = max(abs(angles[0] - last[0]), abs(angles[1] - last[1])) / self.walking.dt
        else:
            rate = math.inf
        upright = self._upright(sensors)
        self._upright_count = self._upright_count + 1 if upright and rate <= h.rest_radps else 0
        return self._upright_count >= self._upright_ticks

    def _feet_loaded(self, sensors: WalkSensors) -> bool:
        if sensors.fsr_left is None or sensors.fsr_right is None:
            return False
        load = sum(sensors.fsr_left) + sum(sensors.fsr_right)
        return load >= self.upright.feet_load_fraction * nao.TOTAL_MASS

    def _hand_over_upright(self, head: tuple[float, float]) -> MotionFrame:
        """On its feet: stiffen the legs now (a limp robot would fold) and go to the stand."""
        self._stiffness = np.maximum(self._stiffness, self.walking.params.leg_joint_hardness)
        self._begin_transition()
        return self._transition_tick(head)

    def _still(self, motion: str, event: KickEvent | None = None, standing: bool = False,
               special: str = "", fallen: bool = False) -> MotionFrame:
        return MotionFrame(motion, np.array(self._joints, dtype=float),
                           np.array(self._stiffness, dtype=float), poses.ZERO, self.odometry,
                           (0.0, 0.0, 0.0), standing, poses.ZERO, event, fallen, special, None)
