"""DortmundWalkProvider: the motion engine as the motion-cycle walk of the robot stack.

It provides ``WalkOutput`` and ``Odometry`` (the kinematic body's interfaces) plus
``MotionEngineState`` (joint targets and stiffness for the articulated robot, the
after-preview pose for behaviour, the active motion). ``DortmundWalkSensorProvider`` is
the same module reading the robot's sensors from ``MotionSensorData`` (the hardware
layer builds it every tick with :func:`motion_sensor_data`): the gyro drives the heading
control, gyro and accelerometer through an inertial filter the fall detection, and FSRs
and measured joint angles the ZMP/IP observer, the gyro the GyroTilt PID and the step
adaptation where the walking parameters turn these on (the default file does not). The
stack runs the sensor variant on the articulated robot
(``physics: dynamic``) and the plain one on the kinematic body, whose sensors are
synthesized (see ``robot_agent.stack``).

* ``MotionRequest`` ``walk_speed`` / ``walk_to`` / ``stand`` drive the walking engine
  (mm and mm/s converted to m); ``walk_to`` takes a new target when the request object
  changes (a pose relative to the robot now, kept in the walking-engine frame);
* ``kick``: the robot stops, then kicks once towards ``KickRequest.direction_robot_rad``
  from the ball of ``BallModel`` (re-armed when the kind changes); ``WalkOutput.kick`` is
  set on the tick the foot reaches the ball, with the requested ball speed (the kinematic
  world applies it there), also when the request has changed since the kick started. The strike speed of the foot is the requested ball speed
  divided by ``ball_speed_per_foot_speed``;
* ``FallDownState.fallen`` (the hardware's flag) stops all motion until it clears; the
  sensor variant with an IMU detects falls itself and stands up (its class doc);
* ``WalkOutput.torso_delta_robot``: the planned body motion of the tick (the planned
  CoM's ground point and body yaw) in mm / rad; ``standing``: stable to stop.

Parameters (block ``DortmundWalkProvider``): the four engine parameter files (empty: the
package's ``params/``) and strict overrides for the walking, controller and kick files.
"""

from __future__ import annotations

from typing import Any

import msgspec
from msgspec import Struct

from match_runtime.messages import KickRequest, Pose2D
from robot_agent.framework import Inputs, Module, ModuleContext
from robot_agent.geometry import compose
from robot_agent.motion_engine import parameters as mp
from robot_agent.motion_engine import poses
from robot_agent.motion_engine.kick_engine import KickEngine
from robot_agent.motion_engine.motion_selector import MotionCommand, MotionFrame, MotionSelector
from robot_agent.motion_engine.special_actions import SpecialActionPlayer, load_special_actions
from robot_agent.motion_engine import nao_model as nao
from robot_agent.motion_engine.walking_engine import (
    NO_SENSORS,
    SensorAdapter,
    WalkingEngine,
    WalkSensors,
)
from robot_agent.motion_engine.zmp_controller import ZmpIpController
from robot_agent.representations import (
    BallModel,
    FallDownState,
    MotionEngineState,
    MotionRequest,
    MotionSensorData,
    Odometry,
    Speed2D,
    WalkOutput,
)

__all__ = ("DortmundWalkProvider", "DortmundWalkSensorProvider", "MotionEngineState",
           "MotionSensorData", "build_selector", "motion_sensor_data")

MM = 1000.0
_NOT_UPRIGHT = ("special", "fallen")  # motions in which the gyro's z is no yaw rate


def motion_sensor_data(frame: Any) -> MotionSensorData:
    """MotionSensorData from a ``match_runtime.messages.SensorFrame``."""
    def vec(v: Any) -> tuple[float, float, float] | None:
        return None if v is None else (float(v.x), float(v.y), float(v.z))

    return MotionSensorData(joint_angles_rad=tuple(frame.joint_angles_rad),
                            accelerometer_mps2=vec(frame.accelerometer_mps2),
                            gyro_radps=vec(frame.gyro_radps),
                            fsr_left_kg=tuple(frame.fsr_left_kg),
                            fsr_right_kg=tuple(frame.fsr_right_kg))


class DortmundWalkParameters(Struct, frozen=True, forbid_unknown_fields=True):
    walking_file: str = ""  # "" : robot_agent/motion_engine/params/walking.json
    controller_file: str = ""  # "" : params/zmp_ip_controller.json
    kick_file: str = ""  # "" : params/kick.json
    special_actions_file: str = ""  # "" : params/special_actions.json
    walking: dict[str, Any] = msgspec.field(default_factory=dict)  # overrides, strict
    controller: dict[str, Any] = msgspec.field(default_factory=dict)
    kick: dict[str, Any] = msgspec.field(default_factory=dict)
    ball_speed_per_foot_speed: float = 1.6  # requested ball speed / strike speed
    auto_stand_up: bool = True

    def __post_init__(self) -> None:
        if not 0.5 <= self.ball_speed_per_foot_speed <= 3.0:
            raise ValueError("ball_speed_per_foot_speed must be in [0.5, 3]")


def build_selector(p: DortmundWalkParameters, source: str = "DortmundWalkProvider"
                   ) -> MotionSelector:
    """The engines from the parameter files (validated; errors name file and key)."""
    walking = mp.load(mp.WalkingParams, p.walking_file or mp.WALKING_FILE, p.walking,
                      f"{source}.walking")
    controller_file = p.controller_file or mp.CONTROLLER_FILE
    controller_params = mp.load(mp.ZmpControllerParams, controller_file, p.controller,
                                f"{source}.controller")
    controller = ZmpIpController(controller_params, source=str(controller_file))
    engine = WalkingEngine(walking, controller)
    kick_params = mp.load(mp.KickParams, p.kick_file or mp.KICK_FILE, p.kick,
                          f"{source}.kick")
    feet = tuple(poses.relative(engine.pose, f)[:2] for f in engine.pattern.feet)
    kick = KickEngine(walking, engine.stand_joints(), feet, engine.zh,  # type: ignore[arg-type]
                      kick_params, engine.dt)
    special = SpecialActionPlayer(load_special_actions(p.special_actions_file
                                                       or mp.SPECIAL_ACTIONS_FILE), engine.dt)
    return MotionSelector(engine, kick, special, auto_stand_up=p.auto_stand_up)


class DortmundWalkProvider(Module):
    REQUIRES = (MotionRequest, FallDownState, BallModel)
    PROVIDES = (WalkOutput, Odometry, MotionEngineState)
    Parameters = DortmundWalkParameters
    DEBUG_OUTPUTS = ("frame",)

    def __init__(self, params: DortmundWalkParameters, context: ModuleContext) -> None:
        super().__init__(params, context)
        self.selector = build_selector(params)
        self._request: MotionRequest | None = None
        self._command = MotionCommand()
        self._kick_speed_mmps = 0.0  # of the last kick request: the kick plays to its end

    def provide(self, inputs: Inputs) -> tuple[WalkOutput, Odometry, MotionEngineState]:
        request = inputs[MotionRequest]
        if request is not self._request:
            self._request = request
            self._command = self._to_command(request)
        ball_model = inputs[BallModel]
        ball = None
        if ball_model.known:
            bx, by = ball_model.position_robot_mm
            ball = (bx / MM, by / MM)
        frame = self.selector.tick(self._command, self._sensors(inputs), ball=ball,
                                   fallen=self._fall_flag(inputs))
        if self.debug_requested("frame"):
            self.debug("frame", frame)
        return self._outputs(frame, self._odometry(frame, inputs))

    def _sensors(self, inputs: Inputs) -> WalkSensors:
        return NO_SENSORS

    def _odometry(self, frame: MotionFrame, inputs: Inputs) -> Pose2D:
        """The integrated planned body motion (mm, rad)."""
        ox, oy, otheta = frame.odometry
        return Pose2D(ox * MM, oy * MM, otheta)

    def _fall_flag(self, inputs: Inputs) -> bool:
        """The hardware's fall flag: the selector holds all motion while it is set (the
        kinematic world lays the body down and stands it up by itself)."""
        return inputs[FallDownState].fallen

    def _to_command(self, request: MotionRequest) -> MotionCommand:
        if request.kind == "walk_speed":
            s = request.speed_robot
            return MotionCommand("walk_speed", speed=(s.x_mmps / MM, s.y_mmps / MM,
                                                      s.theta_radps))
        if request.kind == "walk_to":
            t = request.target_robot
            return MotionCommand("walk_to", target=(t.x_mm / MM, t.y_mm / MM, t.theta_rad))
        if request.kind == "kick" and request.kick is not None:
            self._kick_speed_mmps = request.kick.speed_mmps
            strike = max(request.kick.speed_mmps, 0.0) / MM / self.params.ball_speed_per_foot_speed
            return MotionCommand("kick", kick_direction=request.kick.direction_robot_rad,
                                 kick_speed=strike if strike > 0.0 else None)
        return MotionCommand("stand")

    def _outputs(self, frame: MotionFrame, odometry: Pose2D
                 ) -> tuple[WalkOutput, Odometry, MotionEngineState]:
        dx, dy, dtheta = frame.torso_delta
        vx, vy, vr = frame.speed
        kick = None
        if frame.kick is not None:
            kick = KickRequest(frame.kick.direction, self._kick_speed_mmps)
        walk = WalkOutput(torso_delta_robot=Pose2D(dx * MM, dy * MM, dtheta),
                          speed_robot=Speed2D(vx * MM, vy * MM, vr), kick=kick,
                          standing=frame.standing)
        ax, ay, atheta = frame.after_preview
        joints = frame.joints.tolist()
        state = MotionEngineState(motion=frame.motion, joints_rad=tuple(joints),
                                  stiffness=tuple(frame.stiffness.tolist()),
                                  joint_targets_rad=tuple(nao.to_names(joints,
                                                                       nao.SENSOR_JOINT_NAMES)),
                                  joint_stiffness=tuple(nao.to_names(frame.stiffness,
                                                                     nao.SENSOR_JOINT_NAMES)),
                                  after_preview_robot=Pose2D(ax * MM, ay * MM, atheta),
                                  special_action=frame.special, fallen=frame.fallen)
        return walk, Odometry(pose_odometry=odometry), state


class DortmundWalkSensorProvider(DortmundWalkProvider):
    """DortmundWalkProvider reading the robot's sensors (``MotionSensorData``).

    With an IMU the selector detects falls itself (body roll/tilt from the inertial
    filter) and plays the stand-up special action, front or back by the sign of the
    tilt; the hardware's fall flag is then not passed on, since a flag the selector
    cannot clear itself would hold the robot lying (an articulated body only gets up
    by its own stand-up). Without an IMU reading the flag holds all motion as in
    DortmundWalkProvider.

    Odometry is gyro-aided: the planned translation of each tick, the heading change
    measured by the gyro's yaw rate while the torso is upright (walk, kick, hand-over;
    the planned one without a gyro reading). An articulated body turns unlike its plan
    (foot slip), and an odometry that misses it misleads the self-locator.
    """

    REQUIRES = (*DortmundWalkProvider.REQUIRES, MotionSensorData)

    @classmethod
    def name(cls) -> str:
        """One parameter block, timing and debug name for both variants, so a robot's
        parameter file works with either physics."""
        return DortmundWalkProvider.__name__

    def __init__(self, params: DortmundWalkParameters, context: ModuleContext) -> None:
        super().__init__(params, context)
        self.adapter = SensorAdapter(self.selector.walking.dt)
        self._odometry_pose = Pose2D(0.0, 0.0, 0.0)

    def _sensors(self, inputs: Inputs) -> WalkSensors:
        data = inputs[MotionSensorData]
        return self.adapter(data.joint_angles_rad or None, nao.SENSOR_JOINT_NAMES,
                            data.accelerometer_mps2, data.gyro_radps,
                            data.fsr_left_kg or None, data.fsr_right_kg or None)

    def _fall_flag(self, inputs: Inputs) -> bool:
        return inputs[MotionSensorData].accelerometer_mps2 is None \
            and inputs[FallDownState].fallen

    def _odometry(self, frame: MotionFrame, inputs: Inputs) -> Pose2D:
        dx, dy, dtheta = frame.torso_delta
        gyro = inputs[MotionSensorData].gyro_radps
        if gyro is not None and frame.motion not in _NOT_UPRIGHT:
            dtheta = gyro[2] * self.selector.walking.dt
        self._odometry_pose = compose(self._odometry_pose, Pose2D(dx * MM, dy * MM, dtheta))
        return self._odometry_pose
