"""RoleProvider: one striker by time to the ball, goalie player 1 from two robots, the
others by the formation table, hysteresis, agreement on the same picture and under
message loss."""

from __future__ import annotations

import math
from itertools import permutations

import numpy as np
import pytest

from match_runtime.config import MatchConfig
from match_runtime.field import FIELD
from match_runtime.messages import Pose2D
from robot_agent.framework import Inputs, ModuleContext
from robot_agent.modules.cognition.role_provider import (
    RoleParameters,
    RoleProvider,
    formation_slots,
    role_counts,
    time_to_ball_ms,
)
from robot_agent.representations import (
    ROLE_CODES,
    BallModel,
    FallDownState,
    FrameInfo,
    GameState,
    RoleAssignment,
    RobotPose,
    TeamBallModel,
    Teammate,
    TeammateData,
)

NOW = 100_000
PLAYING = GameState(state="playing")
GOAL = (FIELD.half_length_mm, 0.0)


def provider(player: int, players: int = 5, team: int = 1, **overrides) -> RoleProvider:
    config = MatchConfig(players=(players, players))
    return RoleProvider.create(ModuleContext(team=team, player=player, config=config), overrides)


def mate(player: int, x: float, y: float, theta: float = 0.0, sent_ms: int = NOW,
         received_ms: int | None = None, quality: float = 1.0, fallen: bool = False,
         role: str | None = None) -> Teammate:
    return Teammate(player=player, sent_ms=sent_ms,
                    received_ms=sent_ms if received_ms is None else received_ms,
                    pose_field=Pose2D(x, y, theta), pose_quality=quality, ball_field_mm=None,
                    ball_velocity_field_mmps=(0.0, 0.0), ball_age_ms=-1, fallen=fallen,
                    role=ROLE_CODES[role] if role else 0)


def run(module: RoleProvider, pose: Pose2D, ball=(1000.0, 0.0), mates=(), now: int = NOW,
        game: GameState = PLAYING, fallen: bool = False, quality: float = 1.0) -> RoleAssignment:
    team_ball = TeamBallModel() if ball is None else TeamBallModel(position_field_mm=ball,
                                                                     age_ms=0)
    board = {RobotPose: RobotPose(pose_field=pose, quality=quality), TeamBallModel: team_ball,
             BallModel: BallModel(), TeammateData: TeammateData(teammates=tuple(mates)),
             GameState: game, FrameInfo: FrameInfo(tick=now // 10, time_ms=now),
             FallDownState: FallDownState(fallen=fallen)}
    return module.provide(Inputs(board, RoleProvider.REQUIRES, "test"))


def team_views(poses: dict[int, Pose2D], ball=(1000.0, 0.0), game: GameState = PLAYING,
               roles: dict[int, str] | None = None) -> dict[int, RoleAssignment]:
    """Every robot of a team run on the same picture: fresh messages of all the others."""
    roles = roles or {}
    views = {}
    for player, pose in poses.items():
        mates = [mate(q, other.x_mm, other.y_mm, other.theta_rad, role=roles.get(q))
                 for q, other in poses.items() if q != player]
        views[player] = run(provider(player, len(poses)), pose, ball, mates, game=game)
    return views


# ------------------------------------------------------------------------------ time model
def test_time_to_ball_counts_distance_turning_and_going_around_the_ball():
    p = RoleParameters()
    behind = time_to_ball_ms(Pose2D(0.0, 0.0, 0.0), 1.0, False, (1000.0, 0.0), GOAL, p)
    assert behind == pytest.approx(1000.0 * 800.0 / p.walk_speed_mmps)
    turned = time_to_ball_ms(Pose2D(0.0, 0.0, math.pi), 1.0, False, (1000.0, 0.0), GOAL, p)
    assert turned == pytest.approx(behind + 1000.0 * math.pi / p.turn_speed_radps)
    # In front of the ball, as far from the kick pose: walks around it.
    in_front = time_to_ball_ms(Pose2D(1600.0, 0.0, math.pi), 1.0, False, (1000.0, 0.0), GOAL, p)
    assert in_front > 1000.0 * (800.0 + p.ball_detour_mm * 0.99) / p.walk_speed_mmps
    fallen = time_to_ball_ms(Pose2D(0.0, 0.0, 0.0), 1.0, True, (1000.0, 0.0), GOAL, p)
    lost = time_to_ball_ms(Pose2D(0.0, 0.0, 0.0), 0.25, False, (1000.0, 0.0), GOAL, p)
    assert fallen == pytest.approx(behind + p.fallen_penalty_ms)
    assert lost == pytest.approx(behind + 0.75 * p.pose_quality_penalty_ms)


def test_turn_is_wrapped_at_plus_minus_pi():
    """Team 2 attacks -x: the kick heading is pi; a robot facing -pi + 0.01 turns by 0.01 rad."""
    p = RoleParameters()
    goal = (-FIELD.half_length_mm, 0.0)
    t = time_to_ball_ms(Pose2D(0.0, 0.0, -math.pi + 0.01), 1.0, False, (-1000.0, 0.0), goal, p)
    assert t == pytest.approx(1000.0 * 800.0 / p.walk_speed_mmps + 1000.0 * 0.01 / p.turn_speed_radps)


# ------------------------------------------------------------------------------ team sizes
def test_a_lone_robot_is_a_striker_even_as_player_1():
    result = run(provider(1, players=1), Pose2D(-3000.0, 0.0, 0.0))
    assert result.role == "striker" and result.striker_player == 1


@pytest.mark.parametrize("supporters_defenders", [(2, (0, 0)), (3, (0, 1)), (4, (1, 1)),
                                                  (5, (1, 2)), (6, (2, 2)), (7, (2, 3))])
def test_every_team_size_one_goalie_one_striker_and_the_table(supporters_defenders):
    size, (supporters, defenders) = supporters_defenders
    rng = np.random.default_rng(size)
    poses = {1: Pose2D(-4200.0, 0.0, 0.0)}
    for player in range(2, size + 1):
        poses[player] = Pose2D(float(rng.uniform(-3500, 3500)), float(rng.uniform(-2500, 2500)),
                               float(rng.uniform(-math.pi, math.pi)))
    ball = (1500.0, -500.0)
    poses[size] = Pose2D(1100.0, -500.0, 0.0)  # right behind the ball: clearly the striker
    views = team_views(poses, ball)
    roles = [view.role for view in views.values()]
    assert views[1].role == "goalie"
    assert views[size].role == "striker"
    assert {view.striker_player for view in views.values()} == {size}
    assert roles.count("striker") == 1 and roles.count("goalie") == 1
    assert (roles.count("supporter"), roles.count("defender")) == (supporters, defenders)
    assert role_counts(size - 2) == (supporters, defenders)
    targets = [view.target_field_mm for view in views.values()
               if view.role in ("supporter", "defender")]
    assert len(set(targets)) == len(targets)  # distinct slots, one per robot
    for x, y in targets:  # inside the field, out of the own penalty area
        assert abs(x) < FIELD.half_length_mm and abs(y) < FIELD.half_width_mm
        assert FIELD.penalty_area_side(x, y) != -1


def test_the_same_picture_gives_the_same_assignment_and_the_cheapest_slots():
    poses = {1: Pose2D(-4200.0, 0.0, 0.0), 2: Pose2D(-2000.0, 1500.0, 0.0),
             3: Pose2D(-2000.0, -1500.0, 0.0), 4: Pose2D(0.0, 0.0, 0.0),
             5: Pose2D(-500.0, 2000.0, 0.0)}
    views = team_views(poses, ball=(0.0, 0.0))
    assert {v.striker_player for v in views.values()} == {4}  # nearest the ball, not this robot
    slots = formation_slots(3, (0.0, 0.0), 1, False, FIELD, RoleParameters())
    taken = {player: views[player].target_field_mm for player in (2, 3, 5)}
    assert sorted(taken.values()) == sorted(point for _, point in slots)
    # Total distance minimal over all assignments of the three robots to the three slots.
    def total(assignment):
        return sum(math.hypot(poses[q].x_mm - x, poses[q].y_mm - y)
                   for q, (x, y) in zip((2, 3, 5), assignment))
    best = min(total(order) for order in permutations(point for _, point in slots))
    assert total([taken[q] for q in (2, 3, 5)]) == pytest.approx(best)


def test_a_teammate_nearer_the_ball_is_the_striker_not_this_robot():
    result = run(provider(2), Pose2D(-1000.0, 0.0, 0.0),
                 mates=[mate(3, 500.0, 0.0), mate(4, -2000.0, 1000.0)])
    assert result.striker_player == 3 and result.role in ("supporter", "defender")
    assert dict(result.times_ms)[3] < dict(result.times_ms)[2]


def test_ready_slots_are_a_legal_kickoff_formation():
    poses = {p: Pose2D(-1000.0 * p, 400.0 * (p % 3 - 1), 0.0) for p in range(1, 8)}
    for team, first_half in ((1, True), (2, True), (1, False)):
        attack = (1 if team == 1 else -1) * (1 if first_half else -1)
        game = GameState(state="ready", first_half=first_half)
        for player, pose in poses.items():
            mates = [mate(q, -attack * abs(o.x_mm), o.y_mm) for q, o in poses.items() if q != player]
            me = Pose2D(-attack * abs(pose.x_mm), pose.y_mm, 0.0)
            result = run(provider(player, 7, team=team), me, ball=(2000.0, 0.0), mates=mates,
                         game=game)
            if result.target_field_mm is None:
                continue
            x, y = result.target_field_mm
            assert x * attack < 0.0  # own half
            assert math.hypot(x, y) > FIELD.centre_circle_diameter_mm / 2.0


# ------------------------------------------------------------------------------ stability
def test_hysteresis_holds_the_striker_against_a_slightly_nearer_teammate():
    module = provider(2)
    me = Pose2D(0.0, 0.0, 0.0)
    assert run(module, me, mates=[mate(3, -1000.0, 0.0)]).role == "striker"
    later = NOW + 5000
    slightly = [mate(3, 60.0, 0.0, sent_ms=later)]  # 60 mm nearer: 270 ms < the bonus
    assert run(module, me, mates=slightly, now=later).role == "striker"
    clearly = [mate(3, 500.0, 0.0, sent_ms=later + 100)]  # 500 mm nearer: 2.3 s
    result = run(module, me, mates=clearly, now=later + 100)
    assert result.striker_player == 3 and result.role != "striker"
    # Without the own bonus, the slightly nearer teammate would have won.
    fresh = run(provider(2), me, mates=slightly, now=later)
    assert fresh.striker_player == 3


def test_a_new_striker_is_kept_for_the_minimum_time():
    module = provider(2)
    me = Pose2D(0.0, 0.0, 0.0)
    assert run(module, me, mates=[mate(3, 500.0, 0.0)]).striker_player == 3
    held = run(module, me, ball=(-600.0, 0.0), mates=[mate(3, 500.0, 0.0, sent_ms=NOW + 300)],
               now=NOW + 300)
    assert held.striker_player == 3
    moved = run(module, me, ball=(-600.0, 0.0), mates=[mate(3, 500.0, 0.0, sent_ms=NOW + 1100)],
                now=NOW + 1100)
    assert moved.striker_player == 2


def test_a_stale_teammate_fades_and_a_silent_one_drops_out():
    me = Pose2D(-200.0, 0.0, 0.0)
    fresh = run(provider(2), me, mates=[mate(3, 200.0, 0.0)])
    assert fresh.striker_player == 3
    stale = run(provider(2), me, mates=[mate(3, 200.0, 0.0, sent_ms=NOW - 6000)])
    assert stale.striker_player == 2
    assert dict(stale.times_ms)[3] == pytest.approx(dict(fresh.times_ms)[3] + 0.5 * 5000, abs=1)
    silent = run(provider(2), me, mates=[mate(3, 200.0, 0.0, sent_ms=NOW - 11_000)])
    assert 3 not in dict(silent.times_ms)


def test_a_fallen_teammate_loses_the_striker_role():
    module = provider(2)
    me = Pose2D(-500.0, 0.0, 0.0)
    assert run(module, me, mates=[mate(3, 300.0, 0.0, role="striker")]).striker_player == 3
    later = NOW + 2000
    result = run(module, me, mates=[mate(3, 300.0, 0.0, sent_ms=later, fallen=True,
                                         role="striker")], now=later)
    assert result.role == "striker" and result.striker_player == 2


def test_a_penalized_goalie_has_no_role_and_nobody_keeps_goal():
    goalie = run(provider(1), Pose2D(-4200.0, 0.0, 0.0), mates=[mate(2, 0.0, 0.0)],
                 game=GameState(state="playing", penalty=5))
    assert goalie.role is None and goalie.striker_player == 2
    assert 1 not in dict(goalie.times_ms)
    poses = {2: Pose2D(0.0, 0.0, 0.0), 3: Pose2D(-2000.0, 1000.0, 0.0),
             4: Pose2D(-2000.0, -1000.0, 0.0), 5: Pose2D(-1000.0, 2000.0, 0.0)}
    views = {}
    for player, pose in poses.items():  # player 1 is silent: penalized robots do not send
        mates = [mate(q, o.x_mm, o.y_mm) for q, o in poses.items() if q != player]
        views[player] = run(provider(player, 5), pose, mates=mates)
    roles = sorted(v.role for v in views.values())
    assert roles == ["defender", "defender", "striker", "supporter"]


def test_double_striker_yields_to_the_lower_number():
    """Both believe they play the ball; the higher number yields once it hears the other."""
    me = Pose2D(700.0, 0.0, 0.0)  # player 3, nearer than player 2 as it sees it
    module = provider(3)
    assert run(module, me, mates=[mate(2, -2000.0, 0.0)]).role == "striker"
    later = NOW + 3000
    claim = [mate(2, 400.0, 0.0, sent_ms=later - 500, role="striker")]
    result = run(module, me, mates=claim, now=later)
    assert result.role != "striker" and result.striker_player == 2
    # The lower number keeps it when it hears the higher one's claim, unless that one is
    # faster by more than the bonus (its claim gives it none).
    low = provider(2)
    assert run(low, Pose2D(400.0, 0.0, 0.0), mates=[mate(3, -2000.0, 0.0)]).role == "striker"
    heard = [mate(3, 600.0, 0.0, sent_ms=later - 500, role="striker")]  # 0.9 s faster
    assert run(low, Pose2D(400.0, 0.0, 0.0), mates=heard, now=later).role == "striker"
    faster = [mate(3, 700.0, 0.0, sent_ms=later + 100, role="striker")]  # 1.4 s faster
    assert run(low, Pose2D(400.0, 0.0, 0.0), mates=faster, now=later + 100).striker_player == 3


def test_no_ball_keeps_the_striker_else_nearest_the_centre():
    module = provider(2)
    me = Pose2D(-3000.0, 0.0, 0.0)
    assert run(module, me, ball=(-2500.0, 0.0), mates=[mate(3, 0.0, 0.0)]).role == "striker"
    kept = run(module, me, ball=None, mates=[mate(3, 0.0, 0.0, sent_ms=NOW + 2000)], now=NOW + 2000)
    assert kept.role == "striker"
    fresh = run(provider(2), me, ball=None, mates=[mate(3, -300.0, 0.0)])
    assert fresh.striker_player == 3


# ------------------------------------------------------------------------------ message loss
class LossyTeam:
    """Field players 2..n standing still, one RoleProvider each, messages every
    ``interval_ms`` carrying pose and role, each lost with probability ``loss``."""

    def __init__(self, poses: dict[int, Pose2D], loss: float, seed: int, interval_ms: int = 2000):
        self.poses = poses
        self.modules = {p: provider(p, len(poses) + 1) for p in poses}
        self.inbox: dict[int, dict[int, Teammate]] = {p: {} for p in poses}
        self.roles: dict[int, RoleAssignment] = {}
        self.rng = np.random.default_rng(seed)
        self.loss, self.interval_ms = loss, interval_ms
        self.phase = {p: 100 * int(self.rng.integers(0, interval_ms // 100)) for p in poses}

    def step(self, now: int, ball) -> None:
        for p, module in self.modules.items():
            mates = tuple(self.inbox[p][q] for q in sorted(self.inbox[p]))
            self.roles[p] = run(module, self.poses[p], ball, mates, now=now)
        for p in self.modules:
            if (now - self.phase[p]) % self.interval_ms == 0:
                pose = self.poses[p]
                message = mate(p, pose.x_mm, pose.y_mm, pose.theta_rad, sent_ms=now,
                               role=self.roles[p].role if self.roles[p].role != "goalie" else None)
                for q in self.modules:
                    if q != p and self.rng.random() >= self.loss:
                        self.inbox[q][p] = message

    def strikers(self) -> list[int]:
        return [p for p, r in self.roles.items() if r.role == "striker"]


def test_message_loss_disagreement_resolves_within_a_few_messages():
    """Robot 2's view lacks robot 3's latest message; both start as striker."""
    poses = {2: Pose2D(300.0, 0.0, 0.0), 3: Pose2D(350.0, 100.0, 0.0), 4: Pose2D(-2000.0, 0.0, 0.0)}
    team = LossyTeam(poses, loss=0.5, seed=4)
    ball = (1000.0, 0.0)
    team.inbox[2][3] = mate(3, -3000.0, 0.0, sent_ms=NOW - 900)  # old: 3 was far away
    team.inbox[3][2] = mate(2, -3000.0, 0.0, sent_ms=NOW - 900)
    team.inbox[4] = {p: mate(p, poses[p].x_mm, poses[p].y_mm, sent_ms=NOW - 900) for p in (2, 3)}
    team.inbox[2][4] = team.inbox[3][4] = mate(4, -2000.0, 0.0, sent_ms=NOW - 900)
    team.step(NOW, ball)
    assert sorted(team.strikers()) == [2, 3]
    resolved = None
    for now in range(NOW + 100, NOW + 20_000, 100):
        team.step(now, ball)
        if len(team.strikers()) == 1 and resolved is None:
            resolved = now
        elif len(team.strikers()) != 1:
            resolved = None
    assert resolved is not None and resolved - NOW <= 3 * team.interval_ms
    assert team.strikers() == [2]
    assert team.roles[2].striker_player == team.roles[3].striker_player == 2


def test_under_half_loss_two_strikers_rarely_last_two_seconds():
    """The ball jumps every 8 s between spots; 4 field players, 50 % loss, a message per 2 s:
    the share of time with more than one striker for longer than 2 s stays under 5 %."""
    rng = np.random.default_rng(11)
    poses = {p: Pose2D(float(rng.uniform(-3000, 3000)), float(rng.uniform(-2000, 2000)),
                       float(rng.uniform(-math.pi, math.pi))) for p in range(2, 6)}
    team = LossyTeam(poses, loss=0.5, seed=12)
    ball, double_since, long_double, steps = (0.0, 0.0), None, 0, 0
    for now in range(NOW, NOW + 240_000, 100):
        if (now - NOW) % 8000 == 0:
            ball = (float(rng.uniform(-3500, 3500)), float(rng.uniform(-2500, 2500)))
        team.step(now, ball)
        steps += 1
        if len(team.strikers()) > 1:
            double_since = now if double_since is None else double_since
            long_double += now - double_since > 2000
        else:
            double_since = None
    assert long_double / steps <= 0.05
