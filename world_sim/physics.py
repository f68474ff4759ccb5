"""Physics core of the world server on DART (dartpy), both fidelities. Pure: no I/O.

``PhysicsParams.fidelity`` chooses how robots are simulated: "kinematic" (the default:
rigid boxes that follow the walking engine's plan, described first) or "dynamic"
(articulated Naos, ``world_sim.dynamic_robot``; see "Dynamic fidelity" below). Field, goals,
nets, ball and the public API are the same for both.

Model
-----
* Ground: one static box whose top face is z = 0, larger than the carpet.
* Goals (per side): two posts (cylinders standing on the goal line at
  ``FieldDimensions.goal_post_centres``), a crossbar whose top is at the goal height, and a
  net made of thin static boxes (back wall at the goal depth behind the goal line, two
  side walls, a roof). Net boxes absorb the ball (restitution 0) so it stays in the goal.
  All static geometry is one immobile skeleton, so static-static pairs are never tested.
* Ball: a free-joint sphere (diameter and mass from ``FieldDimensions``) with restitution.
  DART alone does not stop a rolling sphere, so a constant rolling-resistance deceleration
  (``PhysicsParams.ball_rolling_decel_mmps2``) is taken off the horizontal speed of a
  ball on the ground, once per tick (decel * tick; the substeps in between are pure DART).
  Linear and angular velocity are scaled together, so a ball rolling without slip keeps
  rolling. Velocities set from outside (``set_ball``, kicks) come with the matching spin.
* Robots: one skeleton each, a box on a planar joint (x, y, yaw in the field frame;
  always upright, a small clearance above the ground so it never touches it). The joint is
  a DART velocity servo with force and torque limits (``robot_push_*_limit``): each tick
  the commanded torso displacement, perturbed by the robot's odometry slip
  (``world_sim.odometry_slip``, ``PhysicsParams.odometry_slip``: scale errors, noise and a
  heading drift, so the robot's odometry of its plan is not the truth; off by default,
  on in matches; teleports bypass it), becomes a constant field-frame velocity, which the
  servo tracks unless a contact (ball, post, net, another robot) resists with more than
  the limit. So a robot pushes the ball, is stopped by posts and nets, two robots walking
  head-on stall, and a robot walking into a standing one pushes it (at about half speed).
  Robot contacts are frictionless by default (robots slide along each other and along
  posts; it also keeps DART's contact problems small).
  ``set_robot_active(..., False)`` commands zero velocity (the body still collides).
  A motion command is used for one ``step`` only: without a new one the robot stands.
* Kicks: ``MotionOutput.kick`` sets the ball's velocity directly (direction in the robot
  frame) when the ball centre lies in the reach box in front of the robot: a stand-in
  until a kick engine exists.
* Contacts: after every substep DART's contact list is scanned (only when a robot is in
  contact with anything) for robot-ball and robot-robot pairs.

Units at the interface: mm, mm/s, rad (messages.py); DART works in m, kg, s.

Measured rolling distances (default parameters, ball set rolling on open ground with
``set_ball``; decel 350 mm/s^2, so about v^2 / (2 a)):
    0.5 m/s -> 0.35 m (1.4 s),  1 m/s -> 1.42 m (2.9 s),  2 m/s -> 5.70 m (5.7 s),
    3 m/s -> 12.84 m (8.6 s)
The stopping distance scales as 1 / ``ball_rolling_decel_mmps2``.

Measured cost (dartpy 6.20, FCL, 2 shared vCPUs; best of 5 x 500 ticks), 10 robots + ball
per 10 ms tick: all standing 0.23 ms; all walking (command changing every tick) 0.45-0.48
ms, of which DART's own world.step is about three quarters; three robots pushing into
each other around the ball 0.42-0.47 ms. With ``substep_s=0.005`` (2 substeps): 0.11 /
0.28 / 0.27 ms, same behaviour in the tests' scenarios.

Dynamic fidelity (``PhysicsParams(fidelity="dynamic")``)
----------------
* The robots are ``DynamicNao``s of a ``DynamicWorld`` living in this world's DART world
  (``add_ground=False``: they stand on the field's ground box and collide with the ball,
  posts and nets). ``substep_s`` must be 1 or 2 ms; ``PhysicsParams.dynamic`` holds the
  Nao parameters (its substep, gravity, collision detector and sensor noise are replaced
  by this block's).
* ``command_motion``: ``joint_targets_rad`` become the servo targets (held until the next
  command); None: the stand pose with the head angles of the command. The torso
  displacement and ``MotionOutput.kick`` move nothing: a dynamic robot walks and kicks
  with its joints. ``StepContacts.kicks`` lists the robots whose foot touched the ball in a
  tick whose command carried a kick request.
* ``step``: per substep ``before_substep`` / ``world.step(False)`` / ``after_substep``, then
  ``end_tick`` (sensor truth). Ball touches (any body part) and robot-robot contacts come
  from two collision queries of their own run before each substep's ``world.step`` (so
  they see the positions its contact detection sees): the ball against all Naos, and the
  Naos among each other (pairs within one Nao filtered out). They run only in ticks where
  the ball, or two robots, are within reach (``dynamic_robot_reach_m`` from a torso).
  (Scanning world.step's own contact list instead costs about 20 times more: it is
  mostly feet on the ground.)
* Falls are real: ``is_fallen`` is the Nao's torso-tilt flag, ``robot_truths`` reports the
  real torso height (m). ``push_robot`` pushes the torso (``KNOCK_OVER_IMPULSE_NS`` = 4 N*s
  knocks a standing Nao over, fallen within 0.3-0.4 s). A fallen Nao whose commands carry no
  joint targets (it has no stand-up motion of its own) is stood up where it lies after
  ``standup_duration_s`` (``dynamic_auto_standup``).
* No kinematic-fidelity falls (impulse or collision thresholds) and no kick stand-in.
* Cost: ``world_sim.dynamic_bench.bench_physics_dynamic`` (about 3x real time for one Nao
  at 1 ms, 0.3x / 0.6x for ten at 1 / 2 ms on 2 shared vCPUs; 88-98 % of a bare
  ``DynamicWorld``).

Sensors
-------
``sensors(team, player)`` gives a ``world_sim.sensors.RobotSensorReadings`` (the SensorFrame
sensor fields) after each step: dynamic, from ``DynamicNao.sensors()``; kinematic,
synthesized by ``world_sim.sensors.KinematicSensorModel`` (from the commanded joints, the
body's planar motion, the fall and a gait clock). Noise from ``PhysicsParams.sensors``, one
generator per robot spawned from ``seed``. A kinematic read costs about 25-35 us (the step
itself is unchanged: the gait clock is the only per-tick bookkeeping).

Deterministic: the same call sequence and seed give bit-identical results.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field as dataclass_field, replace

import dartpy as dart
import msgspec
import numpy as np

from match_runtime.field import FIELD, FieldDimensions
from match_runtime.messages import MotionOutput, Pose2D, RobotTruth, Vec3
from world_sim.dynamic_robot import COLLISION_DETECTORS, DynamicNao, DynamicParams, DynamicWorld
from world_sim.nao_model import JOINT_NAMES, STAND_POSE
from world_sim.odometry_slip import OdometrySlip, OdometrySlipParams
from world_sim.sensors import KinematicSensorModel, RobotSensorReadings, SensorParams

MM_PER_M = 1000.0
TWO_PI = 2.0 * math.pi

RobotKey = tuple[int, int]


FIDELITIES = ("kinematic", "dynamic")
_FEET = ("LFoot", "RFoot")


@dataclass(frozen=True)
class PhysicsParams:
    """Every tunable of the physics world (units in the names)."""

    # --- fidelity: "kinematic" (robots are boxes on planar joints) or "dynamic" (articulated Naos)
    fidelity: str = "kinematic"
    # --- integration
    substep_s: float = 0.002  # DART time step; a 10 ms tick is 5 substeps (dynamic: 0.001 or 0.002)
    gravity_mps2: float = 9.81
    collision_detector: str = "fcl"  # "fcl", "dart", "bullet" or "ode"
    # --- ball (size and mass come from FieldDimensions)
    # rolling resistance of the SPL foam ball on the carpet: B-Human's ball model uses
    # -0.35 m/s^2 (ballSpecification.cfg, BHumanCodeRelease), fitted on real fields
    ball_rolling_decel_mmps2: float = 350.0
    ball_airborne_margin_mm: float = 5.0  # centre this far above resting height: no rolling resistance
    ball_restitution: float = 0.6  # DART multiplies the two bodies' coefficients
    ball_friction: float = 1.0  # DART takes the smaller of the two bodies' coefficients
    # --- static world
    ground_margin_mm: float = 5000.0  # ground extends this far beyond the carpet on each side
    ground_thickness_mm: float = 100.0
    ground_restitution: float = 0.5
    ground_friction: float = 1.0
    post_restitution: float = 1.0  # posts and crossbar
    post_friction: float = 0.3
    net_thickness_mm: float = 20.0
    net_restitution: float = 0.0  # the net swallows the ball
    net_friction: float = 1.0
    # --- robots (a Nao: about 0.3 m wide, 0.2 m deep, 0.57 m tall, 5.3 kg)
    robot_depth_mm: float = 200.0  # along the robot's x (forward)
    robot_width_mm: float = 300.0  # along the robot's y (left)
    robot_height_mm: float = 570.0
    robot_ground_clearance_mm: float = 5.0  # body box floats this far above the ground
    robot_mass_kg: float = 5.3
    robot_torso_height_mm: float = 320.0  # torso centre above ground, reported in RobotTruth
    robot_push_force_limit_n: float = 150.0  # servo force limit of the x and y motion
    robot_push_torque_limit_nm: float = 20.0  # servo torque limit of the yaw motion
    robot_restitution: float = 0.2
    robot_friction: float = 0.0  # frictionless: robots slide along each other and posts (and it is cheaper)
    # how the executed displacement departs from the plan (world_sim.odometry_slip). Off
    # here (the body follows the plan exactly); matches (world_sim.server) use the defaults
    # of OdometrySlipParams, the DART Nao's slip.
    odometry_slip: OdometrySlipParams = dataclass_field(default_factory=OdometrySlipParams.off)
    # --- falls (kinematic fidelity: a rigid body cannot tip, so falls are decided here)
    fall_impulse_ns: float = 1.5  # a push of at least this impulse knocks the robot over
    fall_collision_speed_mps: float = 0.45  # closing speed at first contact that fells the slower robot
    fallen_torso_height_mm: float = 100.0  # torso centre of a robot lying on the ground
    standup_duration_s: float = 6.0  # lying plus standing up, as a Nao stand-up motion takes
    # --- simple kick (until a kick engine exists)
    kick_reach_mm: float = 150.0  # ball centre at most this far ahead of the robot's front face
    kick_half_width_mm: float = 150.0  # and at most this far sideways from the robot's x axis
    kick_speed_limit_mmps: float = 5000.0
    # --- sensors (both fidelities: noise; kinematic: the synthesis' model constants)
    sensors: SensorParams = dataclass_field(default_factory=SensorParams)
    # --- dynamic fidelity: the Nao's servo, contact and fall parameters. Its substep_s,
    # gravity_mps2, collision_detector and sensors are replaced by this block's.
    dynamic: DynamicParams = dataclass_field(default_factory=DynamicParams)
    dynamic_auto_standup: bool = True  # a fallen Nao without joint targets of its own is stood up
    dynamic_robot_reach_m: float = 0.6  # no part of a Nao is further than this from its torso (xy)

    def __post_init__(self) -> None:
        if self.fidelity not in FIDELITIES:
            raise ValueError(f"fidelity: {self.fidelity!r} is not one of {list(FIDELITIES)}")
        if not self.substep_s > 0:
            raise ValueError(f"substep_s: {self.substep_s} must be > 0")
        if self.fidelity == "dynamic":
            if self.substep_s > 0.002 + 1e-12:
                raise ValueError(f"substep_s: {self.substep_s} is too long for the dynamic fidelity (1 or 2 ms)")
            if not self.dynamic_robot_reach_m > 0:
                raise ValueError("dynamic_robot_reach_m must be > 0")
            self.dynamic_params()  # validates the combination
        if self.collision_detector not in COLLISION_DETECTORS:
            raise ValueError(f"collision_detector: {self.collision_detector!r} is not one of "
                             f"{sorted(COLLISION_DETECTORS)}")
        if not self.robot_ground_clearance_mm > 0:
            raise ValueError("robot_ground_clearance_mm must be > 0 (robots never touch the ground)")
        if self.ball_rolling_decel_mmps2 < 0:
            raise ValueError("ball_rolling_decel_mmps2 must be >= 0")

    def dynamic_params(self) -> DynamicParams:
        """The ``DynamicParams`` the articulated Naos are built with."""
        return replace(self.dynamic, substep_s=self.substep_s, gravity_mps2=self.gravity_mps2,
                       collision_detector=self.collision_detector, sensors=self.sensors.nao_params())


@dataclass(frozen=True)
class StepContacts:
    """What touched what during one ``step`` (each entry once).

    ``ball_touches``: robots that kicked or touched the ball, in the order of their first
    contact in the tick (kicks first; robots first touching in the same substep sorted),
    so the last entry is the most recent new toucher.
    """

    ball_touches: list[RobotKey] = dataclass_field(default_factory=list)
    robot_contacts: list[tuple[RobotKey, RobotKey]] = dataclass_field(default_factory=list)  # (a, b), a < b
    kicks: list[RobotKey] = dataclass_field(default_factory=list)  # robots whose kick was executed


def wrap_angle(angle_rad: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    wrapped = math.remainder(angle_rad, TWO_PI)
    if wrapped <= -math.pi:
        wrapped += TWO_PI
    return wrapped


def _joint_values_ok(values) -> bool:
    """One finite value per Nao joint (``JOINT_NAMES`` order)."""
    return len(values) == len(JOINT_NAMES) and math.isfinite(sum(values))


def _isometry(translation_m: tuple[float, float, float], rotation: np.ndarray | None = None):
    transform = dart.math.Isometry3()
    if rotation is not None:
        transform.set_rotation(rotation)
    transform.set_translation(np.asarray(translation_m, dtype=float))
    return transform


class _Robot:
    __slots__ = ("key", "joint", "body", "active", "command", "servo", "fallen_s", "fall_direction",
                 "walking", "sensor_model", "slip", "nao", "own_joints", "kick_requested")

    def __init__(self, key: RobotKey, joint=None, body=None, nao: DynamicNao | None = None) -> None:
        self.key = key
        self.joint = joint  # kinematic: the planar joint and its box
        self.body = body
        self.nao = nao  # dynamic: the articulated Nao
        self.active = True
        # kinematic: > 0 while lying / standing up: seconds left; dynamic: seconds lying so far
        self.fallen_s = 0.0
        self.fall_direction = (-1.0, 0.0)  # kinematic: field-frame direction of the last fall
        self.command: MotionOutput | None = None  # for the next step only
        self.servo = (0.0, 0.0, 0.0)  # velocity command now in the joint (x, y in m/s; yaw rad/s)
        self.walking = False  # kinematic: the executed command moved the robot (gait clock)
        self.sensor_model: KinematicSensorModel | None = None
        self.slip: OdometrySlip | None = None  # kinematic: plan -> executed displacement
        self.own_joints = False  # dynamic: the last command carried joint targets
        self.kick_requested = False  # dynamic: this tick's command carried a kick


_BALL = "ball"


class PhysicsWorld:
    """The simulated field: static goals, the ball and one body (kinematic) or one
    articulated Nao (dynamic) per robot.

    ``seed`` seeds the sensor noise (one generator per robot, spawned in ``robots`` order)
    and the odometry slip (one generator per team and player, whatever the order).
    """

    def __init__(self, robots: list[tuple[int, int]], params: PhysicsParams | None = None,
                 field: FieldDimensions = FIELD, seed: int = 0) -> None:
        self.params = params if params is not None else PhysicsParams()
        self.field = field
        p = self.params
        self._dynamic_mode = p.fidelity == "dynamic"
        self._ball_radius_m = field.ball_radius_mm / MM_PER_M
        self._airborne_height_m = self._ball_radius_m + p.ball_airborne_margin_mm / MM_PER_M

        world = dart.simulation.World()
        world.setTimeStep(p.substep_s)
        world.setGravity(np.array([0.0, 0.0, -p.gravity_mps2]))
        world.setNumSimulationThreads(1)
        world.setCollisionDetector(getattr(dart.collision, COLLISION_DETECTORS[p.collision_detector])())
        deactivation = world.getDeactivationOptions()
        deactivation.mEnabled = False  # no sleeping bodies: every body is always simulated
        world.setDeactivationOptions(deactivation)
        self._world = world

        # Contacts are mapped to their owners through the collision objects' shapes (shared
        # pointers, so this is safe from Python); id(shape) -> _BALL, a robot key, or None
        # for static geometry. Every shape and node is kept alive here, so the wrappers
        # dartpy hands back are these very objects and the ids stay unique.
        self._shape_owner: dict[int, object] = {}
        self._foot_shapes: set[int] = set()  # dynamic: the shapes of the Naos' feet
        self._keep_alive: list[object] = []
        self.invalid_commands: dict[RobotKey, int] = {}  # robot -> commands with unusable joint targets

        static_body = self._build_static()
        ball_body = self._build_ball()
        # Bodies whose contacts alone never matter (ground, goals, ball on them).
        self._quiet_bodies = {static_body, ball_body}

        keys: list[RobotKey] = []
        for team, player in robots:
            key = (int(team), int(player))
            if key in keys:
                raise ValueError(f"robot {key[0]}.{key[1]} listed twice")
            keys.append(key)
        self._robots: dict[RobotKey, _Robot] = {}
        self._previous_pairs: set[tuple[RobotKey, RobotKey]] = set()
        self._dynamic: DynamicWorld | None = None
        if self._dynamic_mode:
            # the Naos' noise generators: spawned from the seed in robot order (DynamicWorld)
            self._dynamic = DynamicWorld(keys, p.dynamic_params(), seed=seed, add_ground=False, world=world)
            # Contact queries of their own (world.step's contact list is mostly feet on the
            # ground): the ball against every Nao, and the Naos among each other (the filter
            # drops pairs within one Nao, whose self-collision is off).
            detector = world.getCollisionDetector()
            self._ball_group = detector.createCollisionGroup()
            self._ball_group.addShapeFramesOf(ball_body)
            self._naos_group = detector.createCollisionGroup()
            self._robot_filter = dart.collision.BodyNodeCollisionFilter()
            self._ball_query = dart.collision.CollisionOption(True, 64)
            self._robots_query = dart.collision.CollisionOption(True, 64, self._robot_filter)
            self._query_result = dart.collision.CollisionResult()
            for key in keys:
                nao = self._dynamic.robot(key)
                self._robots[key] = _Robot(key, nao=nao)
                self._naos_group.addShapeFramesOf(nao.skeleton)
                for shape_id, link in nao.model.shapes.items():
                    self._shape_owner[shape_id] = key
                    if link in _FEET:
                        self._foot_shapes.add(shape_id)
        else:
            for key, child in zip(keys, np.random.SeedSequence(seed).spawn(len(keys))):
                robot = self._build_robot(key)
                robot.sensor_model = KinematicSensorModel(p.sensors, np.random.default_rng(child),
                                                          p.robot_mass_kg, p.gravity_mps2)
                robot.slip = OdometrySlip(p.odometry_slip, seed, *key)
                self._robots[key] = robot
        self._robot_list = list(self._robots.values())
        for index, key in enumerate(self._robots):
            # Until placed, robots wait in a row far outside the field, apart from each other.
            self.set_robot_pose(*key, Pose2D(
                (index - len(self._robots) / 2) * 2 * p.robot_width_mm,
                field.half_width_mm + field.border_mm + p.ground_margin_mm / 2, 0.0))
        self.set_ball(0.0, 0.0)

    @property
    def fidelity(self) -> str:
        return self.params.fidelity

    @property
    def dynamic_world(self) -> DynamicWorld | None:
        """The articulated Naos (dynamic fidelity), None in the kinematic one."""
        return self._dynamic

    @property
    def time_s(self) -> float:
        return float(self._world.getTime())

    # ------------------------------------------------------------------ construction
    def _add_shape(self, body, shape, owner, translation_m, rotation=None,
                   restitution: float = 0.0, friction: float = 1.0):
        node = body.createShapeNode(shape)
        node.createCollisionAspect()
        dynamics = node.createDynamicsAspect()
        dynamics.setRestitutionCoeff(restitution)
        dynamics.setFrictionCoeff(friction)
        node.setRelativeTransform(_isometry(translation_m, rotation))
        self._shape_owner[id(shape)] = owner
        self._keep_alive.extend((shape, node))
        return node

    def _build_static(self):
        p, f = self.params, self.field
        skeleton = dart.dynamics.Skeleton("static")
        joint, body = skeleton.createWeldJointAndBodyNodePair(None)
        self._keep_alive.extend((skeleton, joint, body))

        ground_x = (f.length_mm + 2 * (f.border_mm + p.ground_margin_mm)) / MM_PER_M
        ground_y = (f.width_mm + 2 * (f.border_mm + p.ground_margin_mm)) / MM_PER_M
        thickness = p.ground_thickness_mm / MM_PER_M
        self._add_shape(body, dart.dynamics.BoxShape(np.array([ground_x, ground_y, thickness])), None,
                        (0.0, 0.0, -thickness / 2), restitution=p.ground_restitution,
                        friction=p.ground_friction)

        post_radius = f.goal_post_diameter_mm / 2 / MM_PER_M
        height = f.goal_height_mm / MM_PER_M
        depth = f.goal_depth_mm / MM_PER_M
        net = p.net_thickness_mm / MM_PER_M
        inner_half = f.goal_inner_width_mm / 2 / MM_PER_M
        outer_half = inner_half + net
        half_length = f.half_length_mm / MM_PER_M
        along_y = dart.math.eulerXYZToMatrix(np.array([math.pi / 2, 0.0, 0.0]))  # cylinder axis z -> y
        post = {"restitution": p.post_restitution, "friction": p.post_friction}
        netting = {"restitution": p.net_restitution, "friction": p.net_friction}
        for side in (-1, 1):
            posts = f.goal_post_centres(side)
            for x_mm, y_mm in posts:
                self._add_shape(body, dart.dynamics.CylinderShape(post_radius, height), None,
                                (x_mm / MM_PER_M, y_mm / MM_PER_M, height / 2), **post)
            span = abs(posts[0][1] - posts[1][1]) / MM_PER_M
            self._add_shape(body, dart.dynamics.CylinderShape(post_radius, span), None,
                            (side * half_length, 0.0, height - post_radius), along_y, **post)
            # Net around the goal interior: x from the goal line outwards to the goal depth,
            # |y| up to the inner half width, z up to the goal height.
            self._add_shape(body, dart.dynamics.BoxShape(np.array([net, 2 * outer_half, height])), None,
                            (side * (half_length + depth + net / 2), 0.0, height / 2), **netting)
            for wall_side in (-1, 1):
                self._add_shape(body, dart.dynamics.BoxShape(np.array([depth + net, net, height])), None,
                                (side * (half_length + (depth + net) / 2), wall_side * (inner_half + net / 2),
                                 height / 2), **netting)
            self._add_shape(body, dart.dynamics.BoxShape(np.array([depth + net, 2 * outer_half, net])), None,
                            (side * (half_length + (depth + net) / 2), 0.0, height + net / 2), **netting)
        skeleton.setMobile(False)
        self._world.addSkeleton(skeleton)
        return body

    def _build_ball(self):
        p, f = self.params, self.field
        skeleton = dart.dynamics.Skeleton("ball")
        joint, body = skeleton.createFreeJointAndBodyNodePair(None)
        radius = self._ball_radius_m
        self._add_shape(body, dart.dynamics.SphereShape(radius), _BALL, (0.0, 0.0, 0.0),
                        restitution=p.ball_restitution, friction=p.ball_friction)
        body.setMass(f.ball_mass_kg)
        inertia = 2.0 / 5.0 * f.ball_mass_kg * radius * radius  # treated as a solid sphere
        body.setMomentOfInertia(inertia, inertia, inertia, 0.0, 0.0, 0.0)
        self._world.addSkeleton(skeleton)
        self._keep_alive.extend((skeleton, joint, body))
        self._ball_joint = joint
        return body

    def _build_robot(self, key: RobotKey) -> _Robot:
        """A robot is its own skeleton: a box on a planar joint driven by a velocity servo.

        (One skeleton per robot keeps DART's constrained groups small when robots touch; a
        single multi-tree skeleton was measured slower as soon as two robots are in contact.)
        """
        p = self.params
        skeleton = dart.dynamics.Skeleton(f"robot_{key[0]}_{key[1]}")
        joint, body = skeleton.createPlanarJointAndBodyNodePair(None)
        joint.setXYPlane()
        depth, width = p.robot_depth_mm / MM_PER_M, p.robot_width_mm / MM_PER_M
        box_height = (p.robot_height_mm - p.robot_ground_clearance_mm) / MM_PER_M
        self._add_shape(body, dart.dynamics.BoxShape(np.array([depth, width, box_height])), key,
                        (0.0, 0.0, p.robot_ground_clearance_mm / MM_PER_M + box_height / 2),
                        restitution=p.robot_restitution, friction=p.robot_friction)
        mass = p.robot_mass_kg
        body.setMass(mass)
        body.setMomentOfInertia(mass * (width ** 2 + box_height ** 2) / 12,
                                mass * (depth ** 2 + box_height ** 2) / 12,
                                mass * (depth ** 2 + width ** 2) / 12, 0.0, 0.0, 0.0)
        body.setGravityMode(False)  # the planar joint carries the weight
        joint.setActuatorType(dart.dynamics.ActuatorType.SERVO)
        limits = (p.robot_push_force_limit_n, p.robot_push_force_limit_n, p.robot_push_torque_limit_nm)
        for dof, limit in enumerate(limits):
            joint.setForceLowerLimit(dof, -limit)
            joint.setForceUpperLimit(dof, limit)
        self._world.addSkeleton(skeleton)
        self._keep_alive.extend((skeleton, joint, body))
        return _Robot(key, joint, body)

    def _robot(self, team: int, player: int) -> _Robot:
        try:
            return self._robots[(team, player)]
        except KeyError:
            raise KeyError(f"no robot {team}.{player} in this world") from None

    # ------------------------------------------------------------------ commands
    def set_robot_pose(self, team: int, player: int, pose: Pose2D) -> None:
        """Teleport a robot (field frame); its velocity becomes zero and it stands.

        Dynamic: ``DynamicNao.reset_standing`` (stand pose, soles on the ground, at rest,
        fallen flag cleared; the servo targets become the stand pose).
        """
        robot = self._robot(team, player)
        robot.command = None
        robot.fallen_s = 0.0
        if robot.nao is not None:
            robot.nao.reset_standing(pose)
            return
        robot.joint.setPositions(np.array([pose.x_mm / MM_PER_M, pose.y_mm / MM_PER_M,
                                           wrap_angle(pose.theta_rad)]))
        robot.joint.setVelocities(np.zeros(3))
        robot.joint.setCommands(np.zeros(3))
        robot.servo = (0.0, 0.0, 0.0)
        robot.walking = False
        robot.sensor_model.reset(self._world.getTime())

    def lay_robot_down(self, team: int, player: int, pose: Pose2D, face_down: bool,
                       joint_angles: dict[str, float] | None = None) -> None:
        """Dynamic only: teleport a Nao lying on its front or back (``DynamicNao.reset_lying``),
        at rest, fallen flag set (for stand-up trials)."""
        robot = self._robot(team, player)
        if robot.nao is None:
            raise ValueError("lay_robot_down needs the dynamic fidelity")
        robot.command = None
        robot.fallen_s = 0.0
        robot.nao.reset_lying(pose, face_down, joint_angles)

    def set_ball(self, x_mm: float, y_mm: float, vx_mmps: float = 0.0, vy_mmps: float = 0.0) -> None:
        """Place the ball on the ground, rolling (without slip) at the given velocity."""
        positions = np.zeros(6)
        positions[3:6] = (x_mm / MM_PER_M, y_mm / MM_PER_M, self._ball_radius_m)
        self._ball_joint.setPositions(positions)
        self._set_ball_rolling(vx_mmps / MM_PER_M, vy_mmps / MM_PER_M)

    def _set_ball_rolling(self, vx_mps: float, vy_mps: float) -> None:
        # FreeJoint generalized velocities are (angular, linear), both in world coordinates.
        # Rolling without slip on the ground: omega = z x v / r.
        r = self._ball_radius_m
        self._ball_joint.setVelocities(np.array([-vy_mps / r, vx_mps / r, 0.0, vx_mps, vy_mps, 0.0]))

    def command_motion(self, team: int, player: int, motion: MotionOutput) -> None:
        """The motion cycle's output for the next ``step`` only.

        Kinematic: the planned torso displacement (robot frame) and kick move the body; the
        joint targets (or the head angles) become the joint angle readings.
        Dynamic: ``joint_targets_rad`` (``JOINT_NAMES`` order) become the servo targets;
        None: the stand pose with ``HeadYaw`` / ``HeadPitch`` from ``head_yaw_rad`` /
        ``head_pitch_rad``. ``joint_stiffness`` (``JOINT_NAMES`` order, clipped to 0..1)
        scales each servo's torque; None: all 1. Targets and stiffness are held until the
        next command (a tick without one keeps them). ``torso_delta_robot`` and ``kick`` do
        not move anything: the robot walks and kicks with its joints only.
        Joint targets or stiffness that are not 24 finite values are ignored (as if None)
        and counted in ``invalid_commands``; non-finite head angles count as 0.
        """
        robot = self._robot(team, player)
        targets, stiffness = motion.joint_targets_rad, motion.joint_stiffness
        if targets is not None and not _joint_values_ok(targets):
            self.invalid_commands[robot.key] = self.invalid_commands.get(robot.key, 0) + 1
            motion = msgspec.structs.replace(motion, joint_targets_rad=None)
        if stiffness is not None and not _joint_values_ok(stiffness):
            self.invalid_commands[robot.key] = self.invalid_commands.get(robot.key, 0) + 1
            motion = msgspec.structs.replace(motion, joint_stiffness=None)
        if not (math.isfinite(motion.head_yaw_rad) and math.isfinite(motion.head_pitch_rad)):
            motion = msgspec.structs.replace(
                motion, head_yaw_rad=motion.head_yaw_rad if math.isfinite(motion.head_yaw_rad) else 0.0,
                head_pitch_rad=motion.head_pitch_rad if math.isfinite(motion.head_pitch_rad) else 0.0)
        robot.command = motion

    def set_robot_active(self, team: int, player: int, active: bool) -> None:
        """An inactive robot (process down) gets no commands: kinematic, it stands still;
        dynamic, its servos hold their last targets. It still collides."""
        robot = self._robot(team, player)
        robot.active = bool(active)
        if not robot.active:
            robot.command = None

    # ------------------------------------------------------------------ stepping
    def step(self, tick_s: float = 0.01) -> StepContacts:
        """Advance one motion tick (a whole number of substeps) and report the contacts."""
        p = self.params
        substeps = round(tick_s / p.substep_s)
        if substeps < 1 or abs(substeps * p.substep_s - tick_s) > 1e-9:
            raise ValueError(f"tick_s {tick_s} is not a positive multiple of substep_s {p.substep_s}")
        if self._dynamic_mode:
            return self._step_dynamic(tick_s, substeps)

        touches: dict[RobotKey, None] = {}  # insertion order = order of first contact
        kicks: list[RobotKey] = []
        walk_speed = p.sensors.walk_speed_threshold_mmps * tick_s
        walk_turn = p.sensors.walk_turn_threshold_radps * tick_s
        for robot in self._robot_list:
            if robot.active and robot.command is not None:
                robot.sensor_model.command(robot.command)  # joints follow even while down
            command = robot.command if robot.active and robot.fallen_s <= 0.0 else None
            robot.command = None
            robot.fallen_s = max(0.0, robot.fallen_s - tick_s)
            if command is None:
                servo = (0.0, 0.0, 0.0)
                robot.walking = False
            else:
                x, y, theta = robot.joint.getPositions()
                planned = command.torso_delta_robot
                delta = robot.slip.perturb(planned, tick_s)
                cos_t, sin_t = math.cos(theta), math.sin(theta)
                # Pose composition: the displacement is in the robot frame at tick start.
                servo = ((cos_t * delta.x_mm - sin_t * delta.y_mm) / MM_PER_M / tick_s,
                         (sin_t * delta.x_mm + cos_t * delta.y_mm) / MM_PER_M / tick_s,
                         delta.theta_rad / tick_s)
                robot.walking = (math.hypot(planned.x_mm, planned.y_mm) >= walk_speed
                                 or abs(planned.theta_rad) >= walk_turn)
                if command.kick is not None and self._try_kick(x, y, theta, command.kick):
                    kicks.append(robot.key)
                    touches[robot.key] = None
            if servo != robot.servo:
                robot.joint.setCommands(np.array(servo))
                robot.servo = servo
            robot.sensor_model.advance_gait(tick_s, robot.walking)

        self._apply_rolling_resistance(tick_s)
        pairs: set[tuple[RobotKey, RobotKey]] = set()
        world = self._world
        owners = self._shape_owner
        quiet = self._quiet_bodies
        for _ in range(substeps):
            world.step(False)  # False: keep the servo commands for every substep
            result = world.getLastCollisionResult()
            if result.getCollidingBodyNodes() <= quiet:
                continue  # only the ball on the ground or against a goal: nothing to report
            touching: set[RobotKey] = set()
            for contact in result.getContacts():
                a = owners.get(id(contact.collisionObject1.getShape()))
                b = owners.get(id(contact.collisionObject2.getShape()))
                if a is None or b is None:
                    continue
                if a == _BALL:
                    touching.add(b)
                elif b == _BALL:
                    touching.add(a)
                else:
                    pairs.add((a, b) if a < b else (b, a))
            for key in sorted(touching):
                touches.setdefault(key)
        new_pairs = pairs - self._previous_pairs
        self._previous_pairs = pairs
        for a, b in sorted(new_pairs):
            self._fell_by_collision(self._robots[a], self._robots[b])
        return StepContacts(list(touches), sorted(pairs), kicks)

    def _fell_by_collision(self, a: _Robot, b: _Robot) -> None:
        """A hard first contact fells the slower of the two (the one that was run into),
        in the direction the other one was moving relative to it."""
        va, vb = np.array(a.servo[:2]), np.array(b.servo[:2])
        closing = float(np.linalg.norm(va - vb))
        if closing >= self.params.fall_collision_speed_mps:
            if np.linalg.norm(va) < np.linalg.norm(vb):
                self._fall(a, vb - va)
            else:
                self._fall(b, va - vb)

    def _fall(self, robot: _Robot, direction_field) -> None:
        if robot.fallen_s <= 0.0:
            robot.fallen_s = self.params.standup_duration_s
            dx, dy = float(direction_field[0]), float(direction_field[1])
            norm = math.hypot(dx, dy)
            if norm > 0.0:
                robot.fall_direction = (dx / norm, dy / norm)

    def push_robot(self, team: int, player: int, impulse_x_ns: float, impulse_y_ns: float) -> bool:
        """An impulse on the torso (field frame, N*s). Returns whether the robot fell now.

        Kinematic: the body slides; a push of at least ``fall_impulse_ns`` fells it (in the
        push direction). Dynamic: ``DynamicNao.push`` at the torso's centre of mass, spread
        over ``dynamic.push_duration_s``; whether it falls shows in the following ticks
        (``is_fallen``; ``dynamic_robot.KNOCK_OVER_IMPULSE_NS`` = 4 N*s fells a standing Nao
        within 0.3-0.4 s), so this returns False.
        """
        p = self.params
        robot = self._robot(team, player)
        if robot.nao is not None:
            robot.nao.push((float(impulse_x_ns), float(impulse_y_ns), 0.0))
            return False
        velocities = robot.joint.getVelocities()
        velocities[0] += impulse_x_ns / p.robot_mass_kg
        velocities[1] += impulse_y_ns / p.robot_mass_kg
        robot.joint.setVelocities(velocities)
        if math.hypot(impulse_x_ns, impulse_y_ns) >= p.fall_impulse_ns:
            self._fall(robot, (impulse_x_ns, impulse_y_ns))
            return True
        return False

    def is_fallen(self, team: int, player: int) -> bool:
        """Kinematic: lying or standing up; dynamic: the Nao's torso tilt flag (hysteresis)."""
        robot = self._robot(team, player)
        if robot.nao is not None:
            return robot.nao.fallen
        return robot.fallen_s > 0.0

    # ------------------------------------------------------------------ dynamic fidelity
    def _step_dynamic(self, tick_s: float, substeps: int) -> StepContacts:
        """One tick of articulated Naos: servo targets, substeps with the hooks, contacts."""
        p = self.params
        dynamic = self._dynamic
        robots = self._robot_list
        for robot in robots:
            command = robot.command if robot.active else None
            robot.command = None
            robot.kick_requested = False
            if command is None:
                continue
            robot.kick_requested = command.kick is not None
            robot.nao.set_stiffness(1.0 if command.joint_stiffness is None else command.joint_stiffness)
            if command.joint_targets_rad is not None:
                robot.nao.set_targets(dict(zip(JOINT_NAMES, command.joint_targets_rad)))
                robot.own_joints = True
            else:
                robot.nao.set_targets({**STAND_POSE, "HeadYaw": command.head_yaw_rad,
                                       "HeadPitch": command.head_pitch_rad})
                robot.own_joints = False

        self._apply_rolling_resistance(tick_s)
        ball_near, robots_near = self._contacts_possible(tick_s)
        touches: dict[RobotKey, None] = {}  # insertion order = order of first contact
        foot_touches: set[RobotKey] = set()
        pairs: set[tuple[RobotKey, RobotKey]] = set()
        world = self._world
        owners = self._shape_owner
        feet = self._foot_shapes
        result = self._query_result
        for _ in range(substeps):
            dynamic.before_substep()
            # The queries see the positions the substep's own collision detection sees.
            if ball_near and self._ball_group.collide(self._naos_group, self._ball_query, result):
                touching: set[RobotKey] = set()
                for contact in result.getContacts():
                    for shape in (contact.collisionObject1.getShape(), contact.collisionObject2.getShape()):
                        owner = owners.get(id(shape))
                        if owner is not None and owner != _BALL:
                            touching.add(owner)
                            if id(shape) in feet:
                                foot_touches.add(owner)
                for key in sorted(touching):
                    touches.setdefault(key)
            if robots_near and self._naos_group.collide(self._robots_query, result):
                for contact in result.getContacts():
                    a = owners.get(id(contact.collisionObject1.getShape()))
                    b = owners.get(id(contact.collisionObject2.getShape()))
                    if a is not None and b is not None and a != b:
                        pairs.add((a, b) if a < b else (b, a))
            world.step(False)  # False: keep the servo commands for every substep
            dynamic.after_substep()
        dynamic.end_tick(tick_s)

        if p.dynamic_auto_standup:
            for robot in robots:
                nao = robot.nao
                if nao.fallen and not robot.own_joints:
                    robot.fallen_s += tick_s
                    if robot.fallen_s >= p.standup_duration_s - 1e-9:
                        self.set_robot_pose(*robot.key, nao.pose())
                else:
                    robot.fallen_s = 0.0
        kicks = [key for key in touches if key in foot_touches and self._robots[key].kick_requested]
        return StepContacts(list(touches), sorted(pairs), kicks)

    def _contacts_possible(self, tick_s: float) -> tuple[bool, bool]:
        """Whether the ball can touch a robot, and whether two robots can touch each other,
        within this tick: only then are the contact queries run every substep."""
        reach = self.params.dynamic_robot_reach_m
        ball = self._ball_joint.getPositions()
        ball_speed = float(np.linalg.norm(self._ball_joint.getVelocities()[3:6]))
        margin = 0.05 + 3.0 * tick_s  # robots move well under 3 m/s, even falling
        ball_reach = reach + self._ball_radius_m + margin + ball_speed * tick_s
        pair_reach = 2.0 * reach + 2.0 * margin
        bx, by = float(ball[3]), float(ball[4])
        ball_near = robots_near = False
        torsos = []
        for robot in self._robot_list:
            positions = robot.nao.skeleton.getPositions()
            x, y = float(positions[3]), float(positions[4])
            if not ball_near and math.hypot(x - bx, y - by) < ball_reach:
                ball_near = True
            if not robots_near:
                for x2, y2 in torsos:
                    if abs(x - x2) < pair_reach and abs(y - y2) < pair_reach \
                            and math.hypot(x - x2, y - y2) < pair_reach:
                        robots_near = True
                        break
                torsos.append((x, y))
        return ball_near, robots_near

    def _try_kick(self, x_m: float, y_m: float, theta: float, kick) -> bool:
        p = self.params
        ball = self._ball_joint.getPositions()
        if ball[5] > self._airborne_height_m:
            return False
        dx, dy = ball[3] - x_m, ball[4] - y_m
        cos_t, sin_t = math.cos(theta), math.sin(theta)
        ahead_mm = (cos_t * dx + sin_t * dy) * MM_PER_M - p.robot_depth_mm / 2
        side_mm = (-sin_t * dx + cos_t * dy) * MM_PER_M
        if not (0.0 <= ahead_mm <= p.kick_reach_mm and abs(side_mm) <= p.kick_half_width_mm):
            return False
        speed = min(max(kick.speed_mmps, 0.0), p.kick_speed_limit_mmps) / MM_PER_M
        direction = theta + kick.direction_robot_rad
        self._set_ball_rolling(speed * math.cos(direction), speed * math.sin(direction))
        return True

    def _apply_rolling_resistance(self, tick_s: float) -> None:
        """Take the tick's rolling-resistance speed loss off a ball on the ground.

        Applied once per tick (decel * tick, 3.5 mm/s at the defaults) rather than per
        substep: the same deceleration at a fifth of the calls into DART. Linear and angular
        velocity are scaled together, so a ball rolling without slip keeps doing so.
        """
        joint = self._ball_joint
        if joint.getPositions()[5] > self._airborne_height_m:
            return
        velocities = joint.getVelocities()
        speed = math.hypot(velocities[3], velocities[4])
        if speed == 0.0:
            return
        loss = self.params.ball_rolling_decel_mmps2 / MM_PER_M * tick_s
        if speed <= loss:
            velocities[0:5] = 0.0  # stopped: no spin, no horizontal motion
        else:
            velocities[0:5] *= (speed - loss) / speed
        joint.setVelocities(velocities)

    # ------------------------------------------------------------------ state
    def ball_position_mm(self) -> Vec3:
        x, y, z = self._ball_joint.getPositions()[3:6]
        return Vec3(float(x * MM_PER_M), float(y * MM_PER_M), float(z * MM_PER_M))

    def ball_velocity_mmps(self) -> Vec3:
        vx, vy, vz = self._ball_joint.getVelocities()[3:6]
        return Vec3(float(vx * MM_PER_M), float(vy * MM_PER_M), float(vz * MM_PER_M))

    def robot_pose(self, team: int, player: int) -> Pose2D:
        """Kinematic: the body's planar pose; dynamic: the torso's position on the ground
        and the heading of its x axis."""
        robot = self._robot(team, player)
        if robot.nao is not None:
            return robot.nao.pose()
        x, y, theta = robot.joint.getPositions()
        return Pose2D(float(x * MM_PER_M), float(y * MM_PER_M), wrap_angle(float(theta)))

    def robot_keys(self) -> list[RobotKey]:
        return list(self._robots)

    def is_robot_active(self, team: int, player: int) -> bool:
        return self._robot(team, player).active

    def torso_height_m(self, team: int, player: int) -> float:
        """Kinematic: the configured standing or lying height; dynamic: the torso frame's
        origin above the ground."""
        robot = self._robot(team, player)
        if robot.nao is not None:
            return robot.nao.torso_height_m()
        p = self.params
        return (p.fallen_torso_height_mm if robot.fallen_s > 0.0 else p.robot_torso_height_mm) / MM_PER_M

    def robot_truths(self, active: dict[RobotKey, bool] | None = None) -> list[RobotTruth]:
        """Ground truth of every robot, in construction order.

        ``active`` maps (team, player) to whether the robot process answers; robots missing
        from it (or all, when None) report the flag given to ``set_robot_active``.
        ``torso_height_m`` and ``fallen`` as ``torso_height_m`` and ``is_fallen``.
        """
        active = active or {}
        return [RobotTruth(team=key[0], player=key[1], pose_field=self.robot_pose(*key),
                           torso_height_m=self.torso_height_m(*key), fallen=self.is_fallen(*key),
                           active=bool(active.get(key, robot.active)))
                for key, robot in self._robots.items()]

    # ------------------------------------------------------------------ sensors
    def sensors(self, team: int, player: int) -> RobotSensorReadings:
        """The robot's sensor readings after the last ``step``, with noise (fresh noise on
        every call). Dynamic: ``DynamicNao.sensors()``; kinematic: synthesized
        (``world_sim.sensors``)."""
        robot = self._robot(team, player)
        if robot.nao is not None:
            return RobotSensorReadings.from_nao(robot.nao.sensors())
        return self._observed(robot).read()

    def sensor_truth(self, team: int, player: int) -> RobotSensorReadings:
        """The same readings without noise (tests, dashboards)."""
        robot = self._robot(team, player)
        if robot.nao is not None:
            return RobotSensorReadings.from_nao(robot.nao.truth())
        return self._observed(robot).truth()

    def _observed(self, robot: _Robot) -> KinematicSensorModel:
        model = robot.sensor_model
        x, y, theta = robot.joint.getPositions()
        vx, vy, omega = robot.joint.getVelocities()
        model.observe(self._world.getTime(), float(vx), float(vy), float(omega), float(theta),
                      robot.fall_direction if robot.fallen_s > 0.0 else None)
        return model
