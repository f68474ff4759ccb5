"""Referee facts from the ball's ground truth: last touch, ball out, goals. Pure, no I/O.

Fed once per motion tick with the ball state after the physics step and the robots that
touched the ball during it (``PhysicsWorld.step(...).ball_touches``).

Rules applied (SPL, first half only: no side switch yet):
* The ball is out when the whole ball has crossed the outer edge of a touchline or goal
  line: its centre is more than line_width / 2 + ball radius beyond the line's centre.
* A goal is scored when the whole ball crosses the goal line between the posts and under
  the crossbar. Team 1 scores in the goal at +x, team 2 in the goal at -x.
* Each fact is reported once, on the tick it happens. After an out or a goal no new fact
  is reported until the ball is back inside the field (it has been placed back; the
  placement should also call ``reset``). A ball first seen outside (no previous position)
  crossed nothing here: no fact, and the tracker waits for it to come back in.
* The exit point is where the ball centre's path crossed the line (its centre line) on
  the way out; when that crossing was not seen (ball placed outside, first update), the
  ball centre projected onto the line.
"""

from __future__ import annotations

from match_runtime.field import FIELD, FieldDimensions
from match_runtime.messages import BallOut, RefereeFacts, RobotContact, RobotFact, RobotTruth, Vec3

TOUCHLINE = "touchline"
GOAL_LINE = "goal_line"


def _segment_crossing(prev: tuple[float, float], cur: tuple[float, float], axis: int,
                      value: float) -> tuple[float, float] | None:
    """Point where the segment prev -> cur passes coordinate ``axis`` = value, moving out."""
    a, b = prev[axis], cur[axis]
    if a == b or not (min(a, b) <= value <= max(a, b)) or abs(b) < abs(a):
        return None
    t = (value - a) / (b - a)
    return (prev[0] + t * (cur[0] - prev[0]), prev[1] + t * (cur[1] - prev[1]))


class RefereeFactsTracker:
    """Tracks the last toucher and reports ball-out and goal facts once each."""

    def __init__(self, field: FieldDimensions = FIELD, plus_x_scoring_team: int = 1) -> None:
        """``plus_x_scoring_team``: the team that scores in the goal at +x (1 in the first half)."""
        self.field = field
        self.set_plus_x_scoring_team(plus_x_scoring_team)
        margin = field.line_width_mm / 2 + field.ball_radius_mm
        self._out_x_mm = field.half_length_mm + margin  # whole ball beyond the goal line
        self._out_y_mm = field.half_width_mm + margin  # whole ball beyond the touchline
        self._crossbar_underside_mm = field.goal_height_mm - field.goal_post_diameter_mm
        self.reset()

    def set_plus_x_scoring_team(self, team: int) -> None:
        """Sides switch at half-time: the game controller says who attacks +x now."""
        self.plus_x_scoring_team = team
        self.minus_x_scoring_team = 2 if team == 1 else 1

    def reset(self) -> None:
        """Forget the ball's history (after the ball was placed): no last touch, facts armed."""
        self.last_touch: tuple[int, int] | None = None
        self._previous: tuple[float, float, float] | None = None
        self._waiting_for_return = False
        # (axis, side) -> where the ball centre last crossed that line outwards
        self._line_crossings: dict[tuple[int, int], tuple[float, float, float]] = {}

    def update(self, ball_mm: Vec3, ball_velocity: Vec3, touches: list[tuple[int, int]]) -> RefereeFacts:
        """One tick: ``touches`` are the robots that touched the ball during it.

        When several robots touched the ball in one tick, the last one in the list counts
        (``StepContacts.ball_touches`` lists them in the order of their first contact).
        """
        if touches:
            team, player = touches[-1]
            self.last_touch = (int(team), int(player))
        current = (ball_mm.x, ball_mm.y, ball_mm.z)
        self._record_line_crossings(current)

        ball_out: BallOut | None = None
        goal_for_team = 0
        if self._waiting_for_return:
            if self.field.is_inside_field(ball_mm.x, ball_mm.y):
                self._waiting_for_return = False
                self._line_crossings.clear()  # crossings seen while outside are stale
        elif self._previous is None and self._is_out(current):
            self._waiting_for_return = True  # first seen outside: it never crossed a line here
        else:
            ball_out, goal_for_team = self._check_exit(current)
            if ball_out is not None or goal_for_team:
                self._waiting_for_return = True
                self._line_crossings.clear()
        self._previous = current
        return RefereeFacts(ball_field_mm=(ball_mm.x, ball_mm.y),
                            ball_velocity_mmps=(ball_velocity.x, ball_velocity.y),
                            last_touch=self.last_touch, ball_out=ball_out, goal_for_team=goal_for_team)

    # ------------------------------------------------------------------ internals
    def _line_value(self, axis: int, side: int) -> float:
        return side * (self.field.half_length_mm if axis == 0 else self.field.half_width_mm)

    def _record_line_crossings(self, current: tuple[float, float, float]) -> None:
        if self._previous is None:
            return
        prev = self._previous
        for axis in (0, 1):
            for side in (-1, 1):
                point = _segment_crossing(prev[:2], current[:2], axis, self._line_value(axis, side))
                if point is not None:
                    # height interpolated along the same segment
                    span = current[axis] - prev[axis]
                    t = (point[axis] - prev[axis]) / span
                    self._line_crossings[(axis, side)] = (point[0], point[1], prev[2] + t * (current[2] - prev[2]))

    def _exit_point(self, axis: int, side: int, current: tuple[float, float, float]) -> tuple[float, float, float]:
        crossing = self._line_crossings.get((axis, side))
        if crossing is not None:
            return crossing
        hl, hw = self.field.half_length_mm, self.field.half_width_mm
        if axis == 0:
            return (side * hl, min(max(current[1], -hw), hw), current[2])
        return (min(max(current[0], -hl), hl), side * hw, current[2])

    def _is_out(self, current: tuple[float, float, float]) -> bool:
        return abs(current[0]) > self._out_x_mm or abs(current[1]) > self._out_y_mm

    def _check_exit(self, current: tuple[float, float, float]) -> tuple[BallOut | None, int]:
        x, y = current[0], current[1]
        beyond_x = abs(x) > self._out_x_mm
        beyond_y = abs(y) > self._out_y_mm
        if not (beyond_x or beyond_y):
            return None, 0
        if beyond_x and beyond_y and self._previous is not None:
            # Both at once (a corner): the threshold the path crossed first decides.
            px, py = abs(self._previous[0]), abs(self._previous[1])
            t_x = (self._out_x_mm - px) / (abs(x) - px) if abs(x) != px else 0.0
            t_y = (self._out_y_mm - py) / (abs(y) - py) if abs(y) != py else 0.0
            beyond_x, beyond_y = t_x <= t_y, t_y < t_x
        if beyond_x:
            side = 1 if x > 0 else -1
            exit_x, exit_y, exit_z = self._exit_point(0, side, current)
            if abs(exit_y) < self.field.goal_inner_width_mm / 2 and exit_z < self._crossbar_underside_mm:
                return None, self.plus_x_scoring_team if side > 0 else self.minus_x_scoring_team
            return BallOut(GOAL_LINE, (exit_x, exit_y), self._last_touch_team()), 0
        side = 1 if y > 0 else -1
        exit_x, exit_y, _ = self._exit_point(1, side, current)
        return BallOut(TOUCHLINE, (exit_x, exit_y), self._last_touch_team()), 0

    def _last_touch_team(self) -> int:
        return self.last_touch[0] if self.last_touch is not None else 0


class RobotFactsTracker:
    """Per-robot facts (outside the field, in a penalty area) and robot contact durations."""

    def __init__(self, field: FieldDimensions = FIELD, tick_ms: int = 10) -> None:
        self.field = field
        self.tick_ms = tick_ms
        self._contact_ms: dict[tuple[tuple[int, int], tuple[int, int]], int] = {}

    def update(self, truths: list[RobotTruth],
               contacts: list[tuple[tuple[int, int], tuple[int, int]]]) -> tuple[list[RobotFact], list[RobotContact]]:
        robots = [RobotFact(t.team, t.player, t.pose_field, t.fallen,
                            not self.field.is_inside_field(t.pose_field.x_mm, t.pose_field.y_mm),
                            self.field.penalty_area_side(t.pose_field.x_mm, t.pose_field.y_mm))
                  for t in truths if t.active]
        now = {tuple(sorted(pair)) for pair in contacts}
        self._contact_ms = {pair: self._contact_ms.get(pair, 0) + self.tick_ms for pair in sorted(now)}
        return robots, [RobotContact(a, b, ms) for (a, b), ms in self._contact_ms.items()]
