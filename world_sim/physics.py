"""Physics core of the world server, "kinematic" fidelity, on DART (dartpy). Pure: no I/O.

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
  the commanded torso displacement becomes a constant field-frame velocity, which the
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
``set_ball``; decel 500 mm/s^2, so about v^2 / (2 a)):
    0.5 m/s -> 0.25 m (1 s),  1 m/s -> 1.00 m (2 s),  2 m/s -> 3.99 m (4 s),
    3 m/s -> 8.99 m (6 s)
The stopping distance scales as 1 / ``ball_rolling_decel_mmps2``.

Measured cost (dartpy 6.20, FCL, 2 shared vCPUs; best of 5 x 500 ticks), 10 robots + ball
per 10 ms tick: all standing 0.23 ms; all walking (command changing every tick) 0.45-0.48
ms, of which DART's own world.step is about three quarters; three robots pushing into
each other around the ball 0.42-0.47 ms. With ``substep_s=0.005`` (2 substeps): 0.11 /
0.28 / 0.27 ms, same behaviour in the tests' scenarios.

Deterministic: no randomness; the same call sequence gives bit-identical results.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field as dataclass_field

import dartpy as dart
import numpy as np

from match_runtime.field import FIELD, FieldDimensions
from match_runtime.messages import MotionOutput, Pose2D, RobotTruth, Vec3

MM_PER_M = 1000.0
TWO_PI = 2.0 * math.pi

RobotKey = tuple[int, int]

_COLLISION_DETECTORS = {
    "fcl": "FCLCollisionDetector",
    "dart": "DARTCollisionDetector",
    "bullet": "BulletCollisionDetector",
    "ode": "OdeCollisionDetector",
}


@dataclass(frozen=True)
class PhysicsParams:
    """Every tunable of the physics world (units in the names)."""

    # --- integration
    substep_s: float = 0.002  # DART time step; a 10 ms tick is 5 substeps
    gravity_mps2: float = 9.81
    collision_detector: str = "fcl"  # "fcl", "dart", "bullet" or "ode"
    # --- ball (size and mass come from FieldDimensions)
    ball_rolling_decel_mmps2: float = 500.0  # rolling resistance on the carpet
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
    # --- falls (kinematic fidelity: a rigid body cannot tip, so falls are decided here)
    fall_impulse_ns: float = 1.5  # a push of at least this impulse knocks the robot over
    fall_collision_speed_mps: float = 0.45  # closing speed at first contact that fells the slower robot
    fallen_torso_height_mm: float = 100.0  # torso centre of a robot lying on the ground
    standup_duration_s: float = 6.0  # lying plus standing up, as a Nao stand-up motion takes
    # --- simple kick (until a kick engine exists)
    kick_reach_mm: float = 150.0  # ball centre at most this far ahead of the robot's front face
    kick_half_width_mm: float = 150.0  # and at most this far sideways from the robot's x axis
    kick_speed_limit_mmps: float = 5000.0

    def __post_init__(self) -> None:
        if not self.substep_s > 0:
            raise ValueError(f"substep_s: {self.substep_s} must be > 0")
        if self.collision_detector not in _COLLISION_DETECTORS:
            raise ValueError(f"collision_detector: {self.collision_detector!r} is not one of "
                             f"{sorted(_COLLISION_DETECTORS)}")
        if not self.robot_ground_clearance_mm > 0:
            raise ValueError("robot_ground_clearance_mm must be > 0 (robots never touch the ground)")
        if self.ball_rolling_decel_mmps2 < 0:
            raise ValueError("ball_rolling_decel_mmps2 must be >= 0")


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


def _isometry(translation_m: tuple[float, float, float], rotation: np.ndarray | None = None):
    transform = dart.math.Isometry3()
    if rotation is not None:
        transform.set_rotation(rotation)
    transform.set_translation(np.asarray(translation_m, dtype=float))
    return transform


class _Robot:
    __slots__ = ("key", "joint", "body", "active", "command", "servo", "fallen_s")

    def __init__(self, key: RobotKey, joint, body) -> None:
        self.key = key
        self.joint = joint
        self.body = body
        self.active = True
        self.fallen_s = 0.0  # > 0 while lying / standing up: seconds left
        self.command: MotionOutput | None = None  # for the next step only
        self.servo = (0.0, 0.0, 0.0)  # velocity command now in the joint (x, y in m/s; yaw rad/s)


_BALL = "ball"


class PhysicsWorld:
    """The simulated field: static goals, the ball and one rigid body per robot."""

    def __init__(self, robots: list[tuple[int, int]], params: PhysicsParams | None = None,
                 field: FieldDimensions = FIELD) -> None:
        self.params = params if params is not None else PhysicsParams()
        self.field = field
        p = self.params
        self._ball_radius_m = field.ball_radius_mm / MM_PER_M
        self._airborne_height_m = self._ball_radius_m + p.ball_airborne_margin_mm / MM_PER_M

        world = dart.simulation.World()
        world.setTimeStep(p.substep_s)
        world.setGravity(np.array([0.0, 0.0, -p.gravity_mps2]))
        world.setNumSimulationThreads(1)
        world.setCollisionDetector(getattr(dart.collision, _COLLISION_DETECTORS[p.collision_detector])())
        deactivation = world.getDeactivationOptions()
        deactivation.mEnabled = False  # no sleeping bodies: every body is always simulated
        world.setDeactivationOptions(deactivation)
        self._world = world

        # Contacts are mapped to their owners through the collision objects' shapes (shared
        # pointers, so this is safe from Python); id(shape) -> _BALL, a robot key, or None
        # for static geometry. Every shape and node is kept alive here, so the wrappers
        # dartpy hands back are these very objects and the ids stay unique.
        self._shape_owner: dict[int, object] = {}
        self._keep_alive: list[object] = []

        static_body = self._build_static()
        ball_body = self._build_ball()
        # Bodies whose contacts alone never matter (ground, goals, ball on them).
        self._quiet_bodies = {static_body, ball_body}

        self._robots: dict[RobotKey, _Robot] = {}
        self._previous_pairs: set[tuple[RobotKey, RobotKey]] = set()
        for team, player in robots:
            key = (int(team), int(player))
            if key in self._robots:
                raise ValueError(f"robot {key[0]}.{key[1]} listed twice")
            self._robots[key] = self._build_robot(key)
        for index, key in enumerate(self._robots):
            # Until placed, robots wait in a row far outside the field, apart from each other.
            self.set_robot_pose(*key, Pose2D(
                (index - len(self._robots) / 2) * 2 * p.robot_width_mm,
                field.half_width_mm + field.border_mm + p.ground_margin_mm / 2, 0.0))
        self.set_ball(0.0, 0.0)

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
        """Teleport a robot (field frame); its velocity becomes zero."""
        robot = self._robot(team, player)
        robot.joint.setPositions(np.array([pose.x_mm / MM_PER_M, pose.y_mm / MM_PER_M,
                                           wrap_angle(pose.theta_rad)]))
        robot.joint.setVelocities(np.zeros(3))
        robot.joint.setCommands(np.zeros(3))
        robot.servo = (0.0, 0.0, 0.0)
        robot.command = None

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
        """The planned torso displacement (robot frame) and kick for the next ``step`` only."""
        self._robot(team, player).command = motion

    def set_robot_active(self, team: int, player: int, active: bool) -> None:
        """An inactive robot (process down) stands still but still collides."""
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

        touches: dict[RobotKey, None] = {}  # insertion order = order of first contact
        kicks: list[RobotKey] = []
        for robot in self._robots.values():
            command = robot.command if robot.active and robot.fallen_s <= 0.0 else None
            robot.command = None
            robot.fallen_s = max(0.0, robot.fallen_s - tick_s)
            if command is None:
                servo = (0.0, 0.0, 0.0)
            else:
                x, y, theta = robot.joint.getPositions()
                delta = command.torso_delta_robot
                cos_t, sin_t = math.cos(theta), math.sin(theta)
                # Pose composition: the displacement is in the robot frame at tick start.
                servo = ((cos_t * delta.x_mm - sin_t * delta.y_mm) / MM_PER_M / tick_s,
                         (sin_t * delta.x_mm + cos_t * delta.y_mm) / MM_PER_M / tick_s,
                         delta.theta_rad / tick_s)
                if command.kick is not None and self._try_kick(x, y, theta, command.kick):
                    kicks.append(robot.key)
                    touches[robot.key] = None
            if servo != robot.servo:
                robot.joint.setCommands(np.array(servo))
                robot.servo = servo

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
        """A hard first contact fells the slower of the two (the one that was run into)."""
        va, vb = np.array(a.servo[:2]), np.array(b.servo[:2])
        closing = float(np.linalg.norm(va - vb))
        if closing >= self.params.fall_collision_speed_mps:
            slower = a if np.linalg.norm(va) < np.linalg.norm(vb) else b
            self._fall(slower)

    def _fall(self, robot: _Robot) -> None:
        if robot.fallen_s <= 0.0:
            robot.fallen_s = self.params.standup_duration_s

    def push_robot(self, team: int, player: int, impulse_x_ns: float, impulse_y_ns: float) -> bool:
        """An impulse on the torso (field frame, N*s): the body slides; a hard push fells it.

        Returns whether the robot fell.
        """
        p = self.params
        robot = self._robot(team, player)
        velocities = robot.joint.getVelocities()
        velocities[0] += impulse_x_ns / p.robot_mass_kg
        velocities[1] += impulse_y_ns / p.robot_mass_kg
        robot.joint.setVelocities(velocities)
        if math.hypot(impulse_x_ns, impulse_y_ns) >= p.fall_impulse_ns:
            self._fall(robot)
            return True
        return False

    def is_fallen(self, team: int, player: int) -> bool:
        return self._robot(team, player).fallen_s > 0.0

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

        Applied once per tick (decel * tick, 5 mm/s at the defaults) rather than per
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
        x, y, theta = self._robot(team, player).joint.getPositions()
        return Pose2D(float(x * MM_PER_M), float(y * MM_PER_M), wrap_angle(float(theta)))

    def robot_keys(self) -> list[RobotKey]:
        return list(self._robots)

    def is_robot_active(self, team: int, player: int) -> bool:
        return self._robot(team, player).active

    def robot_truths(self, active: dict[RobotKey, bool] | None = None) -> list[RobotTruth]:
        """Ground truth of every robot, in construction order.

        ``active`` maps (team, player) to whether the robot process answers; robots missing
        from it (or all, when None) report the flag given to ``set_robot_active``.
        """
        active = active or {}
        standing_m = self.params.robot_torso_height_mm / MM_PER_M
        lying_m = self.params.fallen_torso_height_mm / MM_PER_M
        return [RobotTruth(team=key[0], player=key[1], pose_field=self.robot_pose(*key),
                           torso_height_m=lying_m if robot.fallen_s > 0.0 else standing_m,
                           fallen=robot.fallen_s > 0.0, active=bool(active.get(key, robot.active)))
                for key, robot in self._robots.items()]
