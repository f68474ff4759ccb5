"""Pattern generator: speed requests or walk targets -> footsteps -> per-tick plan.

The plan lives in the walking-engine frame (reset by the engine when a walk starts: the
robot's stand pose becomes the origin). It is a queue of one :class:`PlanSample` per
motion tick, always at least ``preview + 1`` ticks long: the ZMP/IP controller needs the
reference ZMP that far ahead, so whatever is in the queue is committed. A new request
takes effect where the queue ends; :meth:`PatternGenerator.after_preview_pose` is where
the robot stands if that request is a stop (the report's "after preview" frame). From
standing too the first step starts a preview later: the controller must see the first
shift of the ZMP coming (without it the first tick asks for a ZMP far outside the feet).

Steps. A step is a single support on one foot (the other swings) followed by a double
support; ``stepDuration`` holds two steps. Step j has a reference pose R_j, the robot's
pose at the middle of its single support: the support foot was put at R_j + (0, +-w/2)
and the swing foot goes to R_(j+1) + (0, -+w/2), R_(j+1) = R_j + the displacement of
walking at the step's speed for half a ``stepDuration``. The swing target is then kept
feasible in the support foot's frame: never closer than ``footYDistance`` sideways,
turned only outwards (the leading foot opens, the other follows parallel), within the
step lengths of the speed limits. Walking sideways or turning thus alternates a wide and
a narrow step, and the feet never cross.

Speeds (request filter, per tick): clip to the per-direction limits (``maxSpeedXForward``,
``maxSpeedXBack``, ``maxSpeedYLeft``, ``maxSpeedYRight``, ``maxSpeedR``; forward limited
to ``maxSpeedXForwardOmni`` while also walking sideways or turning), moving average over
``walkRequestFilterLen`` requests, a changed request held for ``speedApplyDelay`` frames,
and per axis at most ``maxAcc*`` acceleration, for at most ``accDelay*`` frames (then the
request applies directly). Each step is planned with the speed of the tick it is planned.

Turning while walking (speed requests): the body yaw lags R by half a step's turn on
average, so each step's translation is turned back by that much (else the robot crabs:
at 0.2 m/s and 0.5 rad/s it drifts 0.014 m/s sideways in its own frame).

Heading control (speed requests): the engine's ``heading_correction`` (rad/s, from the
gyro) is added to each planned step's turn, not to the request: so the forward limit
stays the straight-walk one, and the step's reported speed is the requested one.

Walk targets: each step heads for the target from R_j, as fast as the limits allow and
braking so that the last step lands on it (v <= sqrt(2 a d), v <= d / step time).

Stopping: a stand request (or a zero speed reached, or the target) plans one closing
step that puts the swing foot parallel beside the support foot, then a double support of
``stoppingPhaseLength`` moves the ZMP between the feet: the robot stops within one step.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from robot_agent.motion_engine import nao_model as nao
from robot_agent.motion_engine import poses
from robot_agent.motion_engine import zmp_reference as zref
from robot_agent.motion_engine.parameters import WalkingParams
from robot_agent.motion_engine.poses import Pose

STAND, DOUBLE, SINGLE = 0, 1, 2
Speed = tuple[float, float, float]
ZERO_SPEED: Speed = (0.0, 0.0, 0.0)
_EPS_SPEED = 1e-4
# rad: a landing turned this much against its support foot no longer comes inwards
# (``stepAdaptationInward``: 7 mm between the inner edges, a heel 50 mm behind the ankle)
INWARD_UNTIL_TURN_RAD = 0.1


@dataclass(slots=True, frozen=True)
class PlanSample:
    """One motion tick of the plan (walking-engine frame, m, rad)."""

    phase: int  # STAND, DOUBLE or SINGLE
    support: int  # SINGLE: the support side (nao.LEFT / nao.RIGHT); otherwise -1
    left: Pose  # left foot on the floor (in SINGLE on the right foot: where it lifted off)
    right: Pose
    swing_end: Pose | None  # SINGLE: where the swing foot goes
    swing_tick: int  # SINGLE: 1 .. single support ticks
    zmp: tuple[float, float]  # reference ZMP
    left_weight: float  # share of the left foot in supporting the robot (0 .. 1)
    speed: Speed  # the step's planned speed (robot frame, m/s, m/s, rad/s)
    step: int  # number of the step (0 while standing)
    c1: bool = True  # False on a double support whose tangent points had to be clipped


@dataclass(frozen=True)
class WalkRequest:
    """What the pattern generator is asked: ``stand``, ``speed`` or ``target``."""

    kind: str = "stand"
    speed: Speed = ZERO_SPEED  # robot frame, m/s, m/s, rad/s
    target: Pose | None = None  # walking-engine frame


def _clamp(value: float, low: float, high: float) -> float:
    return low if value < low else high if value > high else value


def clip_speed(params: WalkingParams, speed: Speed) -> Speed:
    """The speed clipped to the per-direction limits (forward: omni limit if also
    walking sideways or turning)."""
    vx, vy, vr = speed
    omni = abs(vy) > _EPS_SPEED or abs(vr) > _EPS_SPEED
    forward = params.max_speed_x_forward_omni if omni else params.max_speed_x_forward
    vx = _clamp(vx, -params.max_speed_x_back, forward)
    vy = _clamp(vy, -params.max_speed_y_right, params.max_speed_y_left)
    vr = _clamp(vr, -params.max_speed_r, params.max_speed_r)
    return (vx, vy, vr)


class SpeedFilter:
    """Request filter, speed-apply delay and acceleration limit, once per tick."""

    def __init__(self, params: WalkingParams, dt: float) -> None:
        self.params = params
        self.dt = dt
        self.current: Speed = ZERO_SPEED
        self.target: Speed = ZERO_SPEED
        self._window: deque[Speed] = deque(maxlen=params.walk_request_filter_len)
        self._hold = 0
        self._acc_frames = [0, 0, 0]

    def reset(self) -> None:
        self.current = self.target = ZERO_SPEED
        self._window.clear()
        self._hold = 0
        self._acc_frames = [0, 0, 0]

    def update(self, request: Speed) -> Speed:
        p = self.params
        self._window.append(clip_speed(p, request))
        if len(self._window) == 1:
            filtered = self._window[0]
        else:
            n = len(self._window)
            sx = sy = sr = 0.0
            for vx, vy, vr in self._window:
                sx += vx
                sy += vy
                sr += vr
            filtered = (sx / n, sy / n, sr / n)
        if self._hold > 0:
            self._hold -= 1
        elif any(abs(a - b) > 1e-9 for a, b in zip(filtered, self.target)):
            self.target = filtered  # type: ignore[assignment]
            self._hold = p.speed_apply_delay
        limits = (p.max_acc_x * self.dt, p.max_acc_y * self.dt, p.max_acc_r * self.dt)
        delays = (p.acc_delay_x, p.acc_delay_y, p.acc_delay_r)
        out = []
        for i in range(3):
            diff = self.target[i] - self.current[i]
            if abs(diff) <= limits[i]:
                out.append(self.target[i])
                self._acc_frames[i] = 0
                continue
            self._acc_frames[i] += 1
            if self._acc_frames[i] >= delays[i]:
                out.append(self.target[i])
                self._acc_frames[i] = 0
            else:
                out.append(self.current[i] + math.copysign(limits[i], diff))
        self.current = (out[0], out[1], out[2])
        return self.current


class PatternGenerator:
    """Footstep planning and the per-tick plan queue (see the module doc)."""

    def __init__(self, params: WalkingParams, preview: int, dt: float = 0.01) -> None:
        self.params = params
        self.dt = dt
        self.preview = preview
        self.step_ticks = params.step_ticks(dt)
        self.ss_ticks = params.single_support_ticks(dt)
        self.ds_ticks = params.double_support_ticks(dt)
        self.start_ticks = max(1, round(params.starting_phase_length / dt))
        self.stop_ticks = max(1, round(params.stopping_phase_length / dt))
        self.half_step_s = self.step_ticks * dt
        self.speed_filter = SpeedFilter(params, dt)
        w = params.foot_y_distance
        self.feet: list[Pose] = [(0.0, w / 2.0, 0.0), (0.0, -w / 2.0, 0.0)]
        self.request = WalkRequest()
        self.heading_correction = 0.0  # rad/s added to the turn of speed-request steps
        self.walking = False  # steps planned beyond the standing samples
        self.stopping = False  # the closing step is planned; the final double support is not
        self.steps = 0  # steps planned so far
        self._next_pose: Pose = self.rest_pose()  # R of the next step to plan
        self._last_ss: tuple[zref.Polygon, int] | None = None  # control points, support side
        self._last_step_speed: Speed = ZERO_SPEED
        self._queue: deque[PlanSample] = deque()
        self._capacity = 4 * (preview + 4 * self.step_ticks + self.start_ticks + self.stop_ticks)
        self._zmp = np.zeros((self._capacity, 2))
        self._head = 0  # buffer row of the queue's first sample
        self._current: PlanSample | None = None
        self._current_row = 0
        self._fill()

    # ----------------------------------------------------------------------- requests
    def set_request(self, request: WalkRequest) -> None:
        self.request = request

    def wants_walk(self) -> bool:
        """Whether the request makes a standing robot walk."""
        r = self.request
        if r.kind == "speed":
            v = clip_speed(self.params, r.speed)
            return any(abs(c) > _EPS_SPEED for c in v)
        if r.kind == "target" and r.target is not None:
            return not self._target_reached(self.rest_pose(), r.target)
        return False

    def will_start(self) -> bool:
        """True on the tick a walk starts from standing (the engine resets its frame)."""
        return not self.walking and not self.stopping and self.wants_walk()

    # ----------------------------------------------------------------------- ticks
    def tick(self) -> PlanSample:
        """Advance one motion tick; returns the sample to execute now."""
        request = self.request
        speed = request.speed if request.kind == "speed" else ZERO_SPEED
        self.speed_filter.update(speed)
        if request.kind == "stand" and not self.walking:
            self.speed_filter.reset()
        self._fill()
        self._current = self._queue.popleft()
        self._current_row = self._head
        self._head += 1
        return self._current

    @property
    def current(self) -> PlanSample:
        if self._current is None:
            return self._queue[0]
        return self._current

    def preview_zmp(self) -> np.ndarray:
        """Reference ZMP of the current tick and the ``preview - 1`` after it (N x 2)."""
        return self._zmp[self._current_row:self._current_row + self.preview]

    def preview_samples(self) -> tuple[PlanSample, ...]:
        """The plan samples of the rows of :meth:`preview_zmp`, in order (after a
        :meth:`hold` the executing sample heads the queue in its own row)."""
        first = (self.current,) if self._current_row < self._head else ()
        return (*first, *self._queue)[:self.preview]

    def queued(self) -> tuple[PlanSample, ...]:
        """The planned samples after the current one (for tests and debugging)."""
        return tuple(self._queue)

    def is_standing(self) -> bool:
        """Standing: no step executing or planned."""
        return (not self.walking and not self.stopping and self.current.phase == STAND
                and all(s.phase == STAND for s in self._queue))

    def rest_pose(self) -> Pose:
        """Where the robot rests on the planning-front feet (ZMP rest point, mean yaw)."""
        left, right = self.feet
        x, y = zref.rest_point(self.params, left, right)
        return (x, y, poses.mean(left, right)[2])

    def after_preview_pose(self) -> Pose:
        """Where the robot stands if the next request it can still act on is a stop
        (walking-engine frame): the planned steps, then the closing step beside the foot
        that lands last. The report's "after preview" frame, for behaviour to plan in."""
        if not self.walking or self.stopping or self._last_ss is None:
            return self.rest_pose()
        return self._stop_pose(1 - self._last_ss[1])  # the foot that swung last supports next

    # ----------------------------------------------------------------------- frame reset
    def rebase(self, transform: Pose) -> None:
        """Express everything in a new frame: p' = transform o p."""
        def tp(p: Pose) -> Pose:
            return poses.compose(transform, p)

        def tpt(point: tuple[float, float]) -> tuple[float, float]:
            x, y, _ = poses.compose(transform, (point[0], point[1], 0.0))
            return (x, y)

        self.feet = [tp(f) for f in self.feet]
        self._next_pose = tp(self._next_pose)
        if self._last_ss is not None:
            points, side = self._last_ss
            self._last_ss = (tuple(tpt(p) for p in points), side)  # type: ignore[assignment]
        if self.request.target is not None:
            self.request = replace(self.request, target=tp(self.request.target))

        def ts(s: PlanSample) -> PlanSample:
            return replace(s, left=tp(s.left), right=tp(s.right),
                           swing_end=None if s.swing_end is None else tp(s.swing_end),
                           zmp=tpt(s.zmp))

        self._queue = deque(ts(s) for s in self._queue)
        if self._current is not None:
            self._current = ts(self._current)
        c, s = math.cos(transform[2]), math.sin(transform[2])
        rows = self._zmp[self._current_row:self._head + len(self._queue)]
        rotated = rows @ np.array([[c, s], [-s, c]]) + np.array(transform[:2])
        self._zmp[self._current_row:self._head + len(self._queue)] = rotated

    # ----------------------------------------------------------------------- adaptation
    def shift_landings(self, offset: tuple[float, float]) -> tuple[float, float]:
        """Step adaptation: move the executing step's landing and every landing planned
        after it by ``offset`` (walking-engine frame, m), each kept feasible from its
        (moved) support foot as :meth:`_constrain` keeps planned steps, but allowed
        ``stepAdaptationInward`` closer beside it (a pushed robot lands its swing foot
        under the body, so that the next step can go out); the reference ZMP
        of the queued ticks follows the feet by their support share, the planning front
        (feet, last single support, next R) moves too. Returns how far the next landing
        (the executing step's in single support) moved."""
        cur = self._current
        if cur is None or cur.phase == STAND:
            return (0.0, 0.0)
        dx, dy = offset
        moved: dict[Pose, Pose] = {}
        for sample in (cur, *self._queue):
            if sample.phase != SINGLE or sample.swing_end is None or sample.swing_end in moved:
                continue
            support = sample.left if sample.support == nao.LEFT else sample.right
            end = sample.swing_end
            moved[end] = self._constrain(sample.support, moved.get(support, support),
                                         (end[0] + dx, end[1] + dy, end[2]),
                                         self.params.step_adaptation_inward)

        def shift(sample: PlanSample) -> PlanSample:
            left, right = moved.get(sample.left, sample.left), moved.get(sample.right,
                                                                          sample.right)
            w = sample.left_weight
            zmp = (sample.zmp[0] + w * (left[0] - sample.left[0])
                   + (1.0 - w) * (right[0] - sample.right[0]),
                   sample.zmp[1] + w * (left[1] - sample.left[1])
                   + (1.0 - w) * (right[1] - sample.right[1]))
            end = None if sample.swing_end is None else moved.get(sample.swing_end,
                                                                  sample.swing_end)
            return replace(sample, left=left, right=right, swing_end=end, zmp=zmp)

        queued = tuple(self._queue)
        self._current = shift(cur)
        self._queue = deque(shift(s) for s in queued)
        rows = self._zmp[self._head:self._head + len(self._queue)]
        rows[:] = [s.zmp for s in self._queue]
        if self._last_ss is not None:
            points, side = self._last_ss
            old = self.feet[side]
            new = moved.get(old, old)
            self._last_ss = (tuple((x + new[0] - old[0], y + new[1] - old[1])
                                   for x, y in points), side)  # type: ignore[assignment]
        self.feet = [moved.get(f, f) for f in self.feet]
        self._next_pose = (self._next_pose[0] + dx, self._next_pose[1] + dy,
                           self._next_pose[2])
        for before, after in zip((cur, *queued), (self._current, *self._queue)):
            if before.swing_end is not None and after.swing_end is not None:
                return (after.swing_end[0] - before.swing_end[0],
                        after.swing_end[1] - before.swing_end[1])
        return (0.0, 0.0)

    def hold(self) -> None:
        """Re-phasing (the engine's sensor feedback): the executing sample is executed
        again on the next tick, so the whole queue (reference ZMP rows, feet, planning
        front) waits one tick: the executing step lasts a tick longer and every queued
        one comes a tick later."""
        if self._current is not None:
            self._queue.appendleft(self._current)
            self._head = self._current_row

    # ----------------------------------------------------------------------- queue
    def _push(self, sample: PlanSample) -> None:
        row = self._head + len(self._queue)
        if row >= self._capacity:
            self._compact()
            row = self._head + len(self._queue)
        self._zmp[row] = sample.zmp
        self._queue.append(sample)

    def _compact(self) -> None:
        start = min(self._current_row, self._head)
        count = self._head + len(self._queue) - start
        self._zmp[:count] = self._zmp[start:start + count].copy()
        self._head -= start
        self._current_row -= start

    def _fill(self) -> None:
        while len(self._queue) < self.preview + 1:
            self._plan()

    def _plan(self) -> None:
        if self.stopping:
            self._emit_final_double_support()
            return
        if not self.walking:
            if self.wants_walk():
                self.walking = True
                self._next_pose = self.rest_pose()
                self._last_step_speed = ZERO_SPEED
                self._plan_step(self._first_support())
            else:
                self._emit_stand(self.step_ticks)
            return
        support = nao.RIGHT if self._last_ss is None or self._last_ss[1] == nao.LEFT \
            else nao.LEFT
        self._plan_step(support)

    def _first_support(self) -> int:
        """The first swing foot is the one leading towards the motion."""
        r = self.request
        if r.kind == "speed":
            _, vy, vr = clip_speed(self.params, r.speed)
        elif r.target is not None:
            rel = poses.relative(self.rest_pose(), r.target)
            vy, vr = rel[1], rel[2]
        else:
            vy = vr = 0.0
        lead = vy if abs(vy) > _EPS_SPEED else vr
        swing = nao.RIGHT if lead < 0.0 else nao.LEFT
        return 1 - swing

    # ----------------------------------------------------------------------- steps
    def _target_reached(self, pose: Pose, target: Pose) -> bool:
        rel = poses.relative(pose, target)
        return (math.hypot(rel[0], rel[1]) <= self.params.walk_to_tolerance_xy
                and abs(rel[2]) <= self.params.walk_to_tolerance_r)

    def _stop_pose(self, support: int) -> Pose:
        """Where the robot stands if the step on ``support`` closes the walk."""
        lateral = self.params.foot_y_distance * (1.0 if support == nao.RIGHT else -1.0)
        foot = self.feet[support]
        partner = poses.compose(foot, (0.0, lateral, 0.0))
        left, right = (foot, partner) if support == nao.LEFT else (partner, foot)
        x, y = zref.rest_point(self.params, left, right)
        return (x, y, poses.mean(left, right)[2])

    def _step_displacement(self, reference: Pose, support: int) -> tuple[Pose, Speed] | None:
        """The step's displacement of R and its speed; None: this step closes the walk."""
        r = self.request
        half = self.half_step_s
        if r.kind == "speed":
            v = self.speed_filter.current
            wanted = clip_speed(self.params, r.speed)
            if (all(abs(c) <= _EPS_SPEED for c in v)
                    and all(abs(c) <= _EPS_SPEED for c in wanted)):
                return None
            turn = v[2] + self.heading_correction
            dx, dy, dth = poses.arc((v[0], v[1], turn), half)
            # Turning, the body yaw (the mean of the feet, the trailing foot only follows
            # parallel) lags R by half a step's turn on average: over the single support
            # of a step from R_j to R_(j+1) it goes from R_j's yaw less one step's turn to
            # R_j's. R's translation is turned back by that lag, so that the body moves at
            # the requested (vx, vy) in its own frame.
            c, s = math.cos(dth / 2.0), math.sin(dth / 2.0)
            return (c * dx + s * dy, -s * dx + c * dy, dth), v
        if r.kind == "target" and r.target is not None:
            # Reached when the robot would stand on the target after closing now (the
            # feet can lag R: they turn only outwards and keep their distance).
            if self._target_reached(self._stop_pose(support), r.target):
                return None
            return self._walk_to(reference, r.target)
        return None

    def _walk_to(self, reference: Pose, target: Pose) -> tuple[Pose, Speed]:
        p = self.params
        half = self.half_step_s
        rem = poses.relative(reference, target)
        limits = ((p.max_speed_x_forward, p.max_speed_x_back, p.max_acc_x),
                  (p.max_speed_y_left, p.max_speed_y_right, p.max_acc_y),
                  (p.max_speed_r, p.max_speed_r, p.max_acc_r))
        v = []
        for d, previous, (forward, back, acc) in zip(rem, self._last_step_speed, limits):
            top = forward if d >= 0.0 else back
            magnitude = min(top, math.sqrt(2.0 * acc * abs(d)), abs(d) / half)
            wanted = math.copysign(magnitude, d)
            v.append(_clamp(wanted, previous - acc * half, previous + acc * half))
        speed = clip_speed(p, (v[0], v[1], v[2]))
        return (speed[0] * half, speed[1] * half, speed[2] * half), speed

    def _constrain(self, support_side: int, support: Pose, target: Pose,
                   inward: float = 0.0) -> Pose:
        """``target`` kept feasible from ``support`` (see the module doc); ``inward``: how
        much closer than ``footYDistance`` it may come beside the support foot."""
        p = self.params
        x, y, th = poses.relative(support, target)
        x = _clamp(x, -p.max_speed_x_back * p.step_duration,
                   p.max_speed_x_forward * p.step_duration)
        lateral = max(p.max_speed_y_left, p.max_speed_y_right) * p.step_duration
        opening = p.max_speed_r * p.step_duration
        th = _clamp(th, 0.0, opening) if support_side == nao.RIGHT else _clamp(th, -opening, 0.0)
        # A turned foot's heel sweeps inwards: only a straight landing comes the full
        # ``inward`` closer.
        w = p.foot_y_distance - inward * max(0.0, 1.0 - abs(th) / INWARD_UNTIL_TURN_RAD)
        if support_side == nao.RIGHT:  # the left foot swings
            y = _clamp(y, w, w + lateral)
        else:
            y = _clamp(y, -w - lateral, -w)
        return poses.compose(support, (x, y, th))

    def _plan_step(self, support: int) -> None:
        p = self.params
        swing = 1 - support
        foot = self.feet[support]
        start = self.feet[swing]
        reference = self._next_pose
        lateral = p.foot_y_distance / 2.0 * (1.0 if swing == nao.LEFT else -1.0)
        step = self._step_displacement(reference, support)
        if step is None:
            target = poses.compose(foot, (0.0, 2.0 * lateral, 0.0))
            rel = poses.relative(start, target)
            if math.hypot(rel[0], rel[1]) < 1e-3 and abs(rel[2]) < 0.01:
                self.stopping = True  # the feet are together already: just settle
                self._emit_final_double_support()
                return
            speed = ZERO_SPEED
            next_pose = reference
            self.stopping = True
        else:
            delta, speed = step
            next_pose = poses.compose(reference, delta)
            target = self._constrain(support, foot,
                                     poses.compose(next_pose, (0.0, lateral, 0.0)))
        self._last_step_speed = speed
        # ZMP spread: the step's speed over the single support, in the support foot frame
        # (none on the first step: the body only starts moving).
        spread_time = self.ss_ticks * self.dt if self._last_ss is not None else 0.0
        c, s = math.cos(foot[2] - reference[2]), math.sin(foot[2] - reference[2])
        sx, sy = speed[0] * spread_time, speed[1] * spread_time
        spread = (c * sx + s * sy, -s * sx + c * sy)
        points = zref.single_support_points(p, support, foot, spread)
        # Double support into this step (from the previous one, or from standing).
        if self._last_ss is None:
            before: zref.Polygon | tuple[float, float] = zref.rest_point(p, *self.feet)
            ds_ticks, ss_before = self.start_ticks, self.ss_ticks
            before_weight = 0.5
        else:
            before, prev_side = self._last_ss
            ds_ticks, ss_before = self.ds_ticks, self.ss_ticks
            before_weight = 1.0 if prev_side == nao.LEFT else 0.0
        self._emit_double_support(before, points, ds_ticks, ss_before, self.ss_ticks,
                                  before_weight, 1.0 if support == nao.LEFT else 0.0, speed)
        self.steps += 1
        left, right = self.feet
        weight = 1.0 if support == nao.LEFT else 0.0
        zmps = zref.sample(points, self.ss_ticks)
        for i in range(self.ss_ticks):
            self._push(PlanSample(SINGLE, support, left, right, target, i + 1,
                                  (float(zmps[i, 0]), float(zmps[i, 1])), weight, speed,
                                  self.steps))
        self.feet[swing] = target
        self._last_ss = (points, support)
        self._next_pose = next_pose

    def _emit_double_support(self, before: zref.Polygon | tuple[float, float],
                             after: zref.Polygon | tuple[float, float], ticks: int,
                             ss_before: int, ss_after: int, weight_from: float,
                             weight_to: float, speed: Speed) -> None:
        left, right = self.feet
        hull = zref.support_polygon(left, right, self.params.zmp_foot_margin)
        points, c1 = zref.double_support_points(before, after, ticks, ss_before, ss_after,
                                                hull)
        zmps = zref.sample(points, ticks)
        for i in range(ticks):
            f = (i + 1) / ticks
            f = f * f * (3.0 - 2.0 * f)
            weight = weight_from + (weight_to - weight_from) * f
            self._push(PlanSample(DOUBLE, -1, left, right, None, 0,
                                  (float(zmps[i, 0]), float(zmps[i, 1])), weight, speed,
                                  self.steps, c1))

    def _emit_final_double_support(self) -> None:
        rest = zref.rest_point(self.params, *self.feet)
        if self._last_ss is not None:
            before, side = self._last_ss
            self._emit_double_support(before, rest, self.stop_ticks, self.ss_ticks,
                                      self.ss_ticks, 1.0 if side == nao.LEFT else 0.0, 0.5,
                                      ZERO_SPEED)
        self.stopping = False
        self.walking = False
        self._last_ss = None
        self._last_step_speed = ZERO_SPEED
        self.speed_filter.reset()
        self._next_pose = self.rest_pose()
        self._emit_stand(self.step_ticks)

    def _emit_stand(self, ticks: int) -> None:
        left, right = self.feet
        rest = zref.rest_point(self.params, left, right)
        for _ in range(ticks):
            self._push(PlanSample(STAND, -1, left, right, None, 0, rest, 0.5, ZERO_SPEED, 0))
