"""Automatic referee: the world's ``RefereeFacts`` -> calls on ``GameControllerRules``. Pure.

One ``observe(facts, now_ms)`` per tick, after the game controller's timers. What it judges
(SPL rules; thresholds in the profile's ``referee`` block):

* Goal (Playing): the whole ball in a goal. The side is taken from the ball position
  (beyond a goal line) and the scoring team is the one attacking that goal now, so the
  world's ``goal_for_team`` is only used when the position does not tell.
* Ball out (Playing): over a touchline a kick-in for the team that did not touch it last, at
  the exit point; over a goal line a corner kick (last touched by the defending team) or a
  goal kick (by the attacking team, or nobody). Robots standing on the spot are moved away.
* Pushing (Ready, Set, Playing): a robot-robot contact of two teams where one robot moves
  into the other (its speed towards the other >= ``pushing_min_speed_mmps``; the faster one
  is the pusher), held for ``pushing_contact_s`` or at ``charging_speed_mmps`` or more
  (charging). Not a pusher: a fallen robot, the goalkeeper in its own goal area, front to
  front with the ball between them. Within ``pushing_ball_radius_mm`` of the ball in Playing
  without a set play: a pushing free kick, or a penalty kick when the pushed robot is in the
  pusher's own penalty area; otherwise only the player pushing penalty.
* Leaving the field: the robot's centre beyond the outer edge of the lines by more than
  ``leaving_field_margin_mm`` (not inside a goal).
* Positions: at the start of Set for a kick-off (own half, the centre circle for one robot
  of the kicking team only, defenders outside it) and for a penalty kick (only the
  goalkeeper and one attacker in the penalty area; a goalkeeper in the goal area is put
  back on its goal line); in Playing before the ball is free of a kick-off (own half,
  defenders out of the centre circle), during a free kick (opponents clear of
  ``free_kick_radius_mm`` after ``encroachment_grace_s``; only clear violations, the whole
  robot inside it), during a penalty kick; at all times
  at most ``penalty_area_max_players`` robots of a team in a penalty area.
* Motion in Standby / Set: moving more than the tolerance after ``motion_grace_s``.
* Fallen for ``fallen_s``, or missing from the facts (process not answering) for
  ``inactive_s``: inactive player.
* Game stuck (Playing, no set play): no ball progress for ``game_stuck_s``: a global game
  stuck (dropped ball) when no robot is within ``global_game_stuck_distance_mm`` of the ball
  and the ball was touched since the last kick-off, else a local game stuck penalty for the
  robot nearest to the ball.
* Set plays end ("ball free") when the kicking team touches the ball.
* Penalties whose time is over are lifted in Ready and Playing; the robot comes back at its
  return position.
"""

from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING, Any

from game_controller import placement
from match_runtime.messages import Pose2D, RefereeFacts, RobotFact

if TYPE_CHECKING:
    from game_controller.rules import GameControllerRules

Key = tuple[int, int]
HISTORY_MS = 200
MAX_SPEED_MMPS = 3000.0  # faster between two observations: the robot was placed, not walking
SHOT_BALL_STILL_MMPS = 20.0
SHOT_BALL_STILL_MS = 1000
ON_GOAL_LINE_MM = 100.0
BALL_MOVED_MM = 100.0


def _angle_diff(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


class AutoReferee:
    def __init__(self, rules: GameControllerRules) -> None:
        self.rules = rules
        self.p = rules.profile.referee
        self.field = rules.field
        self.facts: RefereeFacts | None = None
        self.robots: dict[Key, RobotFact] = {}
        self._history: dict[Key, deque[tuple[int, float, float]]] = {}
        self._last_seen: dict[Key, int] = {}
        self._fallen_since: dict[Key, int] = {}
        self._motion_ref: dict[Key, Pose2D] = {}
        self._motion_for: tuple[str, int] | None = None
        self._judged_contacts: set[tuple[Key, Key]] = set()
        self._progress: tuple[tuple[float, float], tuple[int, int] | None, int] | None = None
        self._touched_since_kick_off = False
        self._area_entry: dict[Key, tuple[int, int]] = {}
        self._area_excess_since: dict[tuple[int, int], int] = {}
        self._set_check_pending = False
        self._set_play_ref: tuple[tuple[float, float], tuple[int, int] | None] | None = None
        self._placed_ball: tuple[float, float] | None = None
        self._penalty_taker: Key | None = None
        self._ball_still_since: int | None = None
        self._pending: dict[Key, Pose2D] = {}  # teleported after the facts were taken
        self.now_ms = 0

    # ----------------------------------------------------------------------- hooks
    def on_set(self) -> None:
        """Entering Set: judge positions on the next observation."""
        self._set_check_pending = True

    def on_set_play(self) -> None:
        """A set play (or its Playing part) starts: new reference for 'ball free'."""
        self._set_play_ref = None
        self._penalty_taker = None if self.rules.game.state != "playing" else self._penalty_taker
        if self.rules.game.set_play == "kick_off":
            self._touched_since_kick_off = False
        self._progress = None

    def ball_placed(self, spot: tuple[float, float]) -> None:
        self._placed_ball = spot
        self._progress = None
        self._set_play_ref = None

    def forget(self, team: int, player: int, pose: Pose2D | None = None) -> None:
        """A robot was moved by the referee: its speed history and references are stale,
        and until the facts show it there, it is where it was put."""
        key = (team, player)
        self._history.pop(key, None)
        self._motion_ref.pop(key, None)
        self._fallen_since.pop(key, None)
        if pose is not None:
            self._pending[key] = pose
            if key in self.robots:
                self.robots[key] = self._fact_at(key, pose, self.robots[key].fallen)

    def _fact_at(self, key: Key, pose: Pose2D, fallen: bool) -> RobotFact:
        """A robot fact as the world would report it at ``pose``."""
        f = self.field
        x, y = pose.x_mm, pose.y_mm
        return RobotFact(key[0], key[1], pose, fallen, not f.is_inside_field(x, y), f.penalty_area_side(x, y))

    # ----------------------------------------------------------------------- queries
    def ball_mm(self) -> tuple[float, float]:
        if self._placed_ball is not None:
            return self._placed_ball
        if self.facts is None:
            return (0.0, 0.0)
        return (float(self.facts.ball_field_mm[0]), float(self.facts.ball_field_mm[1]))

    def occupied(self, exclude: Key | None = None) -> list[tuple[float, float]]:
        return [(r.pose_field.x_mm, r.pose_field.y_mm) for key, r in self.robots.items()
                if key != exclude and not self.rules.is_penalized(*key)]

    def clear_spot(self, spot: tuple[float, float], kicking_team: int) -> list[tuple[Key, Pose2D]]:
        """Robots on a ball placement spot, and where they go (opponents of the kicking
        team out of the free-kick circle, the kicking team just off the ball)."""
        moves = []
        others = self.occupied()
        for key, robot in sorted(self.robots.items()):
            if self.rules.is_penalized(*key):
                continue
            pose = robot.pose_field
            if math.hypot(pose.x_mm - spot[0], pose.y_mm - spot[1]) >= self.p.placement_clearance_mm:
                continue
            if kicking_team and key[0] != kicking_team:
                distance = self.p.free_kick_radius_mm + self.p.robot_radius_mm
            else:
                distance = self.p.placement_clearance_mm + self.p.robot_radius_mm
            mine = (pose.x_mm, pose.y_mm)
            new = placement.move_away(spot, pose, distance, [o for o in others if o != mine], self.field)
            moves.append((key, new))
            others.append((new.x_mm, new.y_mm))
        return moves

    def velocity(self, key: Key) -> tuple[float, float]:
        history = self._history.get(key)
        if not history or len(history) < 2:
            return (0.0, 0.0)
        (t0, x0, y0), (t1, x1, y1) = history[0], history[-1]
        if t1 <= t0:
            return (0.0, 0.0)
        dt = (t1 - t0) / 1000
        return ((x1 - x0) / dt, (y1 - y0) / dt)

    def _active(self) -> list[tuple[Key, RobotFact]]:
        return [(key, r) for key, r in sorted(self.robots.items())
                if key[0] in (1, 2) and 1 <= key[1] <= self.rules.config.players[key[0] - 1]
                and not self.rules.is_penalized(*key)]

    # ----------------------------------------------------------------------- main
    def observe(self, facts: RefereeFacts, now_ms: int) -> None:
        self.now_ms = now_ms
        self.facts = facts
        self._placed_ball = None
        self._update_robots(facts, now_ms)
        try:
            if self.p.enabled:
                self._judge(facts, now_ms)
        finally:
            self._pending.clear()  # the next facts show every placement of this step

    def _judge(self, facts: RefereeFacts, now_ms: int) -> None:
        rules = self.rules
        g = rules.game
        if g.state == "playing":
            if facts.goal_for_team in (1, 2):
                if self._on_goal(facts):
                    return
            if facts.ball_out is not None:
                self._on_ball_out(facts)
                return
        if g.state in ("ready", "set", "playing"):
            self._check_inactive(now_ms)
            self._check_fallen(now_ms)
            self._check_leaving()
            self._check_pushing(facts)
        if g.state in ("standby", "set"):
            self._check_motion(now_ms)
        if g.state == "set" and self._set_check_pending:
            self._set_check_pending = False
            self._check_set_positions()
        if g.state in ("ready", "set", "playing") and g.phase != "penalty_shootout":
            self._check_penalty_areas(now_ms)
        if g.state == "playing" and g.phase != "penalty_shootout":
            if g.set_play != "none":
                self._check_set_play(facts, now_ms)
            else:
                self._check_game_stuck(facts, now_ms)
        if g.state == "playing" and g.phase == "penalty_shootout":
            self._check_shot_over(facts, now_ms)
        if g.state in ("ready", "playing"):
            self._lift_penalties()

    # ----------------------------------------------------------------------- robots
    def _update_robots(self, facts: RefereeFacts, now: int) -> None:
        present: dict[Key, RobotFact] = {}
        for robot in facts.robots:
            key = (int(robot.team), int(robot.player))
            if key in self._pending:
                robot = self._fact_at(key, self._pending[key], robot.fallen)
            present[key] = robot
            history = self._history.setdefault(key, deque())
            if history:
                t, x, y = history[-1]
                jump = math.hypot(robot.pose_field.x_mm - x, robot.pose_field.y_mm - y)
                if jump > MAX_SPEED_MMPS * max(now - t, 1) / 1000:
                    history.clear()  # placed by hand (a teleport): no speed from that
            history.append((now, robot.pose_field.x_mm, robot.pose_field.y_mm))
            while len(history) > 2 and now - history[1][0] >= HISTORY_MS:
                history.popleft()
            self._last_seen[key] = now
            if robot.fallen:
                self._fallen_since.setdefault(key, now)
            else:
                self._fallen_since.pop(key, None)
        for key in list(self._fallen_since):
            if key not in present:
                self._fallen_since.pop(key)
        self.robots = present

    def _penalize(self, key: Key, penalty: str, reason: str, facts: dict[str, Any]) -> bool:
        try:
            self.rules.penalize(key[0], key[1], penalty, reason=reason, source="referee", facts=facts)
        except ValueError:
            return False
        return True

    def _pose_facts(self, robot: RobotFact) -> dict[str, Any]:
        pose = robot.pose_field
        return {"pose": [pose.x_mm, pose.y_mm, pose.theta_rad], "ball": list(self.ball_mm())}

    def _check_inactive(self, now: int) -> None:
        if not self.robots:
            return  # no per-robot facts this tick: nothing to judge
        limit = round(self.p.inactive_s * 1000)
        for key in self.rules.config.robots():
            seen = self._last_seen.get(key)
            if key in self.robots or seen is None or self.rules.is_penalized(*key):
                continue
            if now - seen >= limit:
                if self._penalize(key, "inactive_player", f"not active for {(now - seen) / 1000:g} s",
                                  {"last_seen_ms": seen}):
                    self._last_seen.pop(key, None)

    def _check_fallen(self, now: int) -> None:
        limit = round(self.p.fallen_s * 1000)
        for key, since in list(self._fallen_since.items()):
            if now - since >= limit and not self.rules.is_penalized(*key):
                robot = self.robots[key]
                if self._penalize(key, "inactive_player", f"fallen for {(now - since) / 1000:g} s",
                                  {**self._pose_facts(robot), "fallen_since_ms": since}):
                    self._fallen_since.pop(key, None)

    def _check_leaving(self) -> None:
        f = self.field
        edge_x = f.half_length_mm + f.line_width_mm / 2
        edge_y = f.half_width_mm + f.line_width_mm / 2
        for key, robot in self._active():
            if not robot.outside_field:
                continue
            x, y = robot.pose_field.x_mm, robot.pose_field.y_mm
            if abs(y) < f.goal_inner_width_mm / 2 and abs(x) <= f.half_length_mm + f.goal_depth_mm:
                continue  # inside a goal
            beyond = max(abs(x) - edge_x, abs(y) - edge_y)
            if beyond > self.p.leaving_field_margin_mm:
                self._penalize(key, "leaving_the_field",
                               f"centre {beyond:.0f} mm beyond the field lines",
                               {**self._pose_facts(robot), "beyond_mm": beyond})

    def _approach_speed(self, key: Key, towards: RobotFact) -> float:
        robot = self.robots[key]
        dx = towards.pose_field.x_mm - robot.pose_field.x_mm
        dy = towards.pose_field.y_mm - robot.pose_field.y_mm
        norm = math.hypot(dx, dy)
        if norm < 1e-6:
            return 0.0
        vx, vy = self.velocity(key)
        return (vx * dx + vy * dy) / norm

    def _in_own_goal_area(self, key: Key, robot: RobotFact) -> bool:
        f = self.field
        defend = self.rules.defend_sign(key[0])
        x, y = robot.pose_field.x_mm, robot.pose_field.y_mm
        return abs(y) <= f.goal_area_width_mm / 2 and defend * x >= f.half_length_mm - f.goal_area_depth_mm

    def _check_pushing(self, facts: RefereeFacts) -> None:
        now_pairs = set()
        for contact in facts.robot_contacts:
            a, b = tuple(contact.first), tuple(contact.second)
            pair = (a, b)
            now_pairs.add(pair)
            if a[0] == b[0] or pair in self._judged_contacts:
                continue
            if a not in self.robots or b not in self.robots:
                continue
            if self.rules.is_penalized(*a) or self.rules.is_penalized(*b):
                continue
            ra, rb = self.robots[a], self.robots[b]
            va, vb = self._approach_speed(a, rb), self._approach_speed(b, ra)
            pusher, pushed, speed, other_speed = (a, b, va, vb) if va >= vb else (b, a, vb, va)
            if speed < self.p.pushing_min_speed_mmps:
                continue
            rp = self.robots[pusher]
            if rp.fallen:
                continue
            if pusher[1] == self.rules.goalkeeper[pusher[0] - 1] and self._in_own_goal_area(pusher, rp):
                continue
            ball = self.ball_mm()
            mid = ((ra.pose_field.x_mm + rb.pose_field.x_mm) / 2, (ra.pose_field.y_mm + rb.pose_field.y_mm) / 2)
            if other_speed >= self.p.pushing_min_speed_mmps and \
                    math.hypot(ball[0] - mid[0], ball[1] - mid[1]) <= self.field.ball_diameter_mm + 100:
                continue  # front to front with the ball between them
            charging = speed >= self.p.charging_speed_mmps
            sustained = contact.duration_ms >= round(self.p.pushing_contact_s * 1000)
            if not (charging or sustained):
                continue
            self._judged_contacts.add(pair)
            self._call_pushing(pusher, pushed, contact.duration_ms, speed, charging)
        self._judged_contacts &= now_pairs

    def _call_pushing(self, pusher: Key, pushed: Key, duration_ms: int, speed: float,
                      charging: bool) -> None:
        rules = self.rules
        g = rules.game
        rp, rq = self.robots[pusher], self.robots[pushed]
        ball = self.ball_mm()
        near = min(math.hypot(r.pose_field.x_mm - ball[0], r.pose_field.y_mm - ball[1])
                   for r in (rp, rq)) <= self.p.pushing_ball_radius_mm
        how = f"charging at {speed:.0f} mm/s" if charging else f"pushing for {duration_ms / 1000:g} s"
        facts = {"pusher": list(pusher), "pushed": list(pushed), "speed_mmps": speed,
                 "contact_ms": duration_ms, "near_ball": near, "ball": list(ball),
                 "pusher_pose": [rp.pose_field.x_mm, rp.pose_field.y_mm],
                 "pushed_pose": [rq.pose_field.x_mm, rq.pose_field.y_mm],
                 "pushed_penalty_area_side": rq.penalty_area_side}
        if not self._penalize(pusher, "player_pushing", f"{how} into {pushed[0]}.{pushed[1]}", facts):
            return
        if near and g.state == "playing" and g.set_play == "none" and g.phase != "penalty_shootout":
            in_area = rq.penalty_area_side != 0 and rq.penalty_area_side == rules.defend_sign(pusher[0])
            kind = "penalty_kick" if in_area else "pushing_free_kick"
            why = (f"{pusher[0]}.{pusher[1]} pushed near the ball"
                   + (" in its own penalty area" if in_area else ""))
            rules._start_set_play(kind, pushed[0], why, "referee",
                                  ball=rules.field.penalty_mark(rules.defend_sign(pusher[0]))
                                  if in_area else None, facts=facts)

    def _check_motion(self, now: int) -> None:
        g = self.rules.game
        token = (g.state, self.rules.state_since_ms)
        if token != self._motion_for:
            self._motion_for = token
            self._motion_ref = {}
        if now - self.rules.state_since_ms < round(self.p.motion_grace_s * 1000):
            return
        penalty = "illegal_motion_in_set" if g.state == "set" else "illegal_motion_in_standby"
        for key, robot in self._active():
            if robot.fallen:
                self._motion_ref.pop(key, None)
                continue
            ref = self._motion_ref.get(key)
            if ref is None:
                self._motion_ref[key] = robot.pose_field
                continue
            pose = robot.pose_field
            moved = math.hypot(pose.x_mm - ref.x_mm, pose.y_mm - ref.y_mm)
            turned = _angle_diff(pose.theta_rad, ref.theta_rad)
            if moved > self.p.motion_tolerance_mm or turned > self.p.motion_tolerance_rad:
                self._penalize(key, penalty, f"moved {moved:.0f} mm / turned {turned:.2f} rad in {g.state}",
                               {**self._pose_facts(robot), "reference": [ref.x_mm, ref.y_mm, ref.theta_rad]})

    # ----------------------------------------------------------------------- positions
    def _in_own_half(self, team: int, robot: RobotFact) -> bool:
        f = self.field
        defend = self.rules.defend_sign(team)
        x, y = robot.pose_field.x_mm, robot.pose_field.y_mm
        if defend * x <= f.line_width_mm / 2:
            return False  # the halfway line is not part of the own half
        if abs(y) <= f.half_width_mm + f.line_width_mm / 2 and abs(x) <= f.half_length_mm + f.line_width_mm / 2:
            return True
        return abs(y) < f.goal_inner_width_mm / 2 and defend * x <= f.half_length_mm + f.goal_depth_mm

    def _centre_distance(self, robot: RobotFact) -> float:
        return math.hypot(robot.pose_field.x_mm, robot.pose_field.y_mm)

    def _check_set_positions(self) -> None:
        g = self.rules.game
        if g.phase == "penalty_shootout":
            return
        if g.set_play == "penalty_kick":
            self._check_penalty_kick_positions(in_set=True)
            mark = self.field.penalty_mark(self.rules.defend_sign(3 - g.kicking_team))
            self.rules.place_ball(mark[0], mark[1], "penalty kick: ball on the penalty mark",
                                  kicking_team=g.kicking_team)
            return
        self._check_kick_off_positions(in_set=True)
        ball = self.facts.ball_field_mm if self.facts is not None else (0.0, 0.0)
        if math.hypot(ball[0], ball[1]) > BALL_MOVED_MM:
            self.rules.place_ball(0.0, 0.0, "kick-off: ball on the centre mark", clear_robots=False)

    def _check_kick_off_positions(self, in_set: bool) -> None:
        """At the start of Set: every robot in its own half, defenders outside the centre
        circle, one robot of the kicking team at most inside it (it may stand in the
        opponent half of the circle). In Playing before the ball is free: defenders stay
        out of the centre circle, nobody leaves its own half (the kicking team may go into
        the centre circle)."""
        g = self.rules.game
        radius = self.field.centre_circle_diameter_mm / 2 + self.field.line_width_mm / 2
        kicking = g.kicking_team
        where = "at the start of Set" if in_set else "before the ball is free"
        in_circle = [(self._centre_distance(r), key, r) for key, r in self._active()
                     if key[0] == kicking and self._centre_distance(r) <= radius]
        kick_off_player = min(in_circle)[1] if in_circle else None
        for key, robot in self._active():
            facts = self._pose_facts(robot)
            distance = self._centre_distance(robot)
            if key[0] == kicking and distance <= radius:
                if in_set and key != kick_off_player:
                    self._penalize(key, "illegal_position",
                                   f"second robot of the kicking team in the centre circle {where}", facts)
                continue
            if key[0] != kicking and distance <= radius:
                self._penalize(key, "illegal_position", f"defender in the centre circle {where}", facts)
                continue
            if in_set:
                if not self._in_own_half(key[0], robot):
                    self._penalize(key, "illegal_position", f"not in its own half {where}", facts)
            else:
                defend = self.rules.defend_sign(key[0])
                if defend * robot.pose_field.x_mm < -(self.field.line_width_mm / 2 + self.p.robot_radius_mm):
                    self._penalize(key, "illegal_position", f"left its own half {where}", facts)

    def _check_penalty_kick_positions(self, in_set: bool) -> None:
        rules = self.rules
        g = rules.game
        f = self.field
        attackers = g.kicking_team
        defenders = 3 - attackers
        side = rules.defend_sign(defenders)
        mark = f.penalty_mark(side)
        keeper = rules.goalkeeper[defenders - 1]
        blocking = self.p.robot_radius_mm + f.ball_radius_mm
        taker_candidates = []
        for key, robot in self._active():
            if robot.penalty_area_side != side:
                continue
            facts = self._pose_facts(robot)
            x, y = robot.pose_field.x_mm, robot.pose_field.y_mm
            if key[0] == defenders:
                if key[1] != keeper:
                    self._penalize(key, "illegal_position", "defender in the penalty area for a penalty kick",
                                   facts)
                elif abs(x - side * f.half_length_mm) > ON_GOAL_LINE_MM:
                    if in_set and self._in_own_goal_area(key, robot):
                        limit = f.goal_inner_width_mm / 2 - self.p.robot_radius_mm
                        pose = Pose2D(side * f.half_length_mm, min(max(y, -limit), limit), robot.pose_field.theta_rad)
                        rules._teleport(key[0], key[1], pose, "goalkeeper put back on its goal line")
                    else:
                        self._penalize(key, "illegal_position",
                                       "goalkeeper in the penalty area off its goal line", facts)
                continue
            distance = math.hypot(x - mark[0], y - mark[1])
            if distance < blocking:
                self._penalize(key, "illegal_position", "blocking the penalty mark", facts)
                continue
            if self._penalty_taker is not None and not in_set:
                if key != self._penalty_taker:
                    self._penalize(key, "illegal_position", "second attacker in the penalty area", facts)
                continue
            taker_candidates.append((distance, key, robot))
        taker_candidates.sort()
        if in_set or self._penalty_taker is None:
            for _, key, robot in taker_candidates[1:]:
                self._penalize(key, "illegal_position", "second attacker in the penalty area",
                               self._pose_facts(robot))
            if taker_candidates:
                self._penalty_taker = taker_candidates[0][1]

    def _check_penalty_areas(self, now: int) -> None:
        counts: dict[tuple[int, int], list[tuple[int, Key, RobotFact]]] = {}
        for key, robot in self._active():
            side = robot.penalty_area_side
            entry = self._area_entry.get(key)
            if side == 0:
                self._area_entry.pop(key, None)
                continue
            if entry is None or entry[0] != side:
                entry = (side, now)
                self._area_entry[key] = entry
            counts.setdefault((key[0], side), []).append((entry[1], key, robot))
        limit = self.p.penalty_area_max_players
        for group in list(self._area_excess_since):
            if len(counts.get(group, [])) <= limit:
                self._area_excess_since.pop(group)
        for group, members in counts.items():
            if len(members) <= limit:
                continue
            since = self._area_excess_since.setdefault(group, now)
            if now - since < round(self.p.penalty_area_grace_s * 1000):
                continue
            members.sort()
            for _, key, robot in members[limit:]:
                self._penalize(key, "illegal_position",
                               f"more than {limit} robots of team {key[0]} in a penalty area",
                               {**self._pose_facts(robot), "in_area": len(members)})
            self._area_excess_since.pop(group, None)

    # ----------------------------------------------------------------------- set plays
    def _check_set_play(self, facts: RefereeFacts, now: int) -> None:
        rules = self.rules
        g = rules.game
        ball = (float(facts.ball_field_mm[0]), float(facts.ball_field_mm[1]))
        if self._set_play_ref is None:
            self._set_play_ref = (ball, tuple(facts.last_touch) if facts.last_touch else None)
        ref_ball, ref_touch = self._set_play_ref
        touch = tuple(facts.last_touch) if facts.last_touch else None
        if touch is not None and (g.kicking_team == 0 or touch[0] == g.kicking_team):
            moved = math.hypot(ball[0] - ref_ball[0], ball[1] - ref_ball[1]) > BALL_MOVED_MM
            if touch != ref_touch or moved:
                self._touched_since_kick_off = True
                rules._finish_set_play(f"ball free: touched by {touch[0]}.{touch[1]}", "referee")
                return
        elapsed = now - rules.set_play_since_ms
        if g.set_play == "kick_off":
            self._check_kick_off_positions(in_set=False)
        elif g.set_play == "penalty_kick":
            self._check_penalty_kick_positions(in_set=False)
        elif elapsed >= round(self.p.encroachment_grace_s * 1000):
            for key, robot in self._active():
                if key[0] == g.kicking_team:
                    continue
                if key[1] == rules.goalkeeper[key[0] - 1] and self._in_own_goal_area(key, robot):
                    continue
                distance = math.hypot(robot.pose_field.x_mm - ball[0], robot.pose_field.y_mm - ball[1])
                # only clear violations: the whole robot inside the circle
                if distance < self.p.free_kick_radius_mm - self.p.robot_radius_mm:
                    self._penalize(key, "illegal_position",
                                   f"within {distance:.0f} mm of the ball during a {g.set_play}",
                                   {**self._pose_facts(robot), "distance_mm": distance})

    def _check_game_stuck(self, facts: RefereeFacts, now: int) -> None:
        ball = (float(facts.ball_field_mm[0]), float(facts.ball_field_mm[1]))
        touch = tuple(facts.last_touch) if facts.last_touch else None
        if self._progress is None:
            self._progress = (ball, touch, now)
            return
        ref_ball, ref_touch, since = self._progress
        if touch != ref_touch:
            self._touched_since_kick_off = self._touched_since_kick_off or touch is not None
            self._progress = (ball, touch, now)
            return
        if math.hypot(ball[0] - ref_ball[0], ball[1] - ref_ball[1]) > self.p.ball_progress_mm:
            self._progress = (ball, touch, now)
            return
        if now - since < round(self.p.game_stuck_s * 1000):
            return
        self._progress = (ball, touch, now)
        robots = [(math.hypot(r.pose_field.x_mm - ball[0], r.pose_field.y_mm - ball[1]), key, r)
                  for key, r in self._active()]
        facts_used = {"ball": list(ball), "stuck_s": (now - since) / 1000,
                      "touched_since_kick_off": self._touched_since_kick_off}
        nearest = min(robots) if robots else None
        if nearest is not None:
            facts_used["nearest"] = [nearest[1][0], nearest[1][1], nearest[0]]
        if (nearest is None or nearest[0] > self.p.global_game_stuck_distance_mm):
            if self._touched_since_kick_off:
                self.rules.global_game_stuck(
                    f"no ball progress for {(now - since) / 1000:g} s and no robot near the ball",
                    source="referee", facts=facts_used)
            return
        self._penalize(nearest[1], "local_game_stuck",
                       f"no ball progress for {(now - since) / 1000:g} s; nearest robot to the ball",
                       facts_used)

    def _check_shot_over(self, facts: RefereeFacts, now: int) -> None:
        rules = self.rules
        touch = tuple(facts.last_touch) if facts.last_touch else None
        speed = math.hypot(*facts.ball_velocity_mmps)
        if touch is None or speed > SHOT_BALL_STILL_MMPS:
            self._ball_still_since = None
            return
        if self._ball_still_since is None:
            self._ball_still_since = now
        elif now - self._ball_still_since >= SHOT_BALL_STILL_MS:
            self._ball_still_since = None
            rules._finish_penalty_shot(f"the ball stopped after a touch by {touch[0]}.{touch[1]}", "referee")

    # ----------------------------------------------------------------------- goals, out
    def _on_goal(self, facts: RefereeFacts) -> bool:
        rules = self.rules
        g = rules.game
        f = self.field
        x = float(facts.ball_field_mm[0])
        goal_side = (1 if x > 0 else -1) if abs(x) > f.half_length_mm else 0
        if goal_side:
            team = rules.plus_x_team if goal_side > 0 else 3 - rules.plus_x_team
        else:
            team = facts.goal_for_team
        used = {"ball": [x, float(facts.ball_field_mm[1])], "goal_side": goal_side,
                "world_goal_for_team": facts.goal_for_team,
                "last_touch": list(facts.last_touch) if facts.last_touch else None}
        if g.phase == "penalty_shootout":
            if goal_side and goal_side != rules.profile.referee.penalty_shootout_goal_side:
                return False
            team = g.kicking_team
        try:
            rules.goal(team, f"the whole ball is in the goal at {'+' if goal_side >= 0 else '-'}x",
                       source="referee", facts=used)
        except ValueError:
            return False
        return True

    def ball_out_call(self, facts: RefereeFacts) -> tuple[str, int, tuple[float, float]]:
        """(set play, team, ball spot) for the ball that left the field."""
        out = facts.ball_out
        assert out is not None
        rules = self.rules
        x, y = out.exit_field_mm
        touched = out.last_touch_team
        if out.line == "touchline":
            if touched in (1, 2):
                team = 3 - touched
            else:  # nobody touched it: the team defending that half
                team = 3 - rules.plus_x_team if x >= 0 else rules.plus_x_team
            return "kick_in", team, placement.kick_in_spot((x, y), self.field)
        if out.line != "goal_line":
            raise ValueError(f"BallOut.line {out.line!r} is not 'touchline' or 'goal_line'")
        side = 1 if x >= 0 else -1
        defenders = 3 - rules.plus_x_team if side > 0 else rules.plus_x_team
        if touched == defenders:
            return "corner_kick", 3 - defenders, placement.corner_kick_spot((x, y), self.field)
        return "goal_kick", defenders, placement.goal_kick_spot((x, y), self.field)

    def _on_ball_out(self, facts: RefereeFacts) -> None:
        rules = self.rules
        g = rules.game
        out = facts.ball_out
        assert out is not None
        if g.phase == "penalty_shootout":
            rules._finish_penalty_shot("the ball left the field", "referee")
            return
        kind, team, spot = self.ball_out_call(facts)
        used = {"line": out.line, "exit": list(out.exit_field_mm), "last_touch_team": out.last_touch_team,
                "spot": list(spot)}
        if g.set_play != "none" and g.kicking_team == team:
            rules._finish_set_play("the ball left the field", "referee")
        what = {"kick_in": "over a touchline", "corner_kick": "over the goal line by the defending team",
                "goal_kick": "over the goal line by the attacking team"}[kind]
        rules._start_set_play(kind, team, f"ball out {what}", "referee", ball=spot, facts=used)

    # ----------------------------------------------------------------------- penalties
    def _lift_penalties(self) -> None:
        rules = self.rules
        for (team, player), pen in sorted(rules.penalties.items()):
            if pen.name == "manual" or pen.remaining_ms not in (None, 0):
                continue
            if rules.penalty_of(team, player) == "substitute":
                continue
            rules.unpenalize(team, player, reason="the penalty time is over", source="referee")
