"""Team ball: balls of several robots fused into one (B-Human's TeamBallLocator), pure.

Each teammate's ball is rolled on from its sending time to now with the rolling
deceleration (sim timestamps, so the message delay is accounted for) and weighted by its
age, ``1 - tanh(2 * age / 15 s)``, times the sender's pose quality; fallen senders and
those with a pose quality below a threshold are ignored. The balls are clustered within
777 mm of each other and the heaviest cluster wins: its weighted mean, and a covariance
of the members' variances (grown with age for a teammate's ball, whose covariance is not
sent) plus the cluster's spread. TeammatesBallProvider and TeamBallModelProvider use it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from msgspec import Struct

from robot_agent.modules.cognition.ball_model_provider import ROLLING_DECEL_MMPS2, rolled
from robot_agent.representations import Cov2, Teammate, Vec2


class TeamBallParameters(Struct, frozen=True, forbid_unknown_fields=True):
    rolling_decel_mmps2: float = ROLLING_DECEL_MMPS2
    age_horizon_ms: int = 15000  # weight 1 - tanh(2 * age / this)
    max_age_ms: int = 10000  # older balls are left out (weight 0.13 at 10 s)
    cluster_radius_mm: float = 777.0
    min_pose_quality: float = 0.3  # senders below are ignored
    ball_std_mm: float = 150.0  # a teammate's ball when just seen
    std_growth_mmps: float = 250.0  # ... and how its standard deviation grows with age

    def __post_init__(self) -> None:
        for name in self.__struct_fields__:
            if name != "min_pose_quality" and getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0")
        if not 0.0 <= self.min_pose_quality <= 1.0:
            raise ValueError("min_pose_quality must be within 0..1")


class BallCandidate(NamedTuple):
    """One robot's ball at this robot's time, field frame."""

    player: int
    position_field_mm: Vec2
    velocity_field_mmps: Vec2
    covariance_field_mm2: Cov2
    age_ms: int
    weight: float


class FusedBall(NamedTuple):
    """The winning cluster; its fields are those of TeammatesBall."""

    position_field_mm: Vec2
    velocity_field_mmps: Vec2
    covariance_field_mm2: Cov2
    age_ms: int  # of the freshest member
    weight: float  # sum of the members' weights
    contributors: tuple[int, ...]  # player numbers, ascending


def age_weight(age_ms: int, horizon_ms: int) -> float:
    """B-Human's weight of a ball by its age: 1 when fresh, 0.04 at the horizon."""
    return 1.0 - math.tanh(2.0 * age_ms / horizon_ms)


def teammate_balls(teammates: tuple[Teammate, ...], now_ms: int,
                   params: TeamBallParameters) -> list[BallCandidate]:
    """The usable teammates' balls, rolled on to ``now_ms`` and weighted."""
    candidates = []
    for mate in teammates:
        if (mate.fallen or mate.pose_quality < params.min_pose_quality
                or mate.ball_field_mm is None or mate.ball_age_ms < 0):
            continue
        since_ms = max(now_ms - mate.sent_ms, 0)
        age = mate.ball_age_ms + since_ms
        weight = age_weight(age, params.age_horizon_ms) * mate.pose_quality
        if age > params.max_age_ms or weight <= 0.0:
            continue
        position, velocity = rolled(mate.ball_field_mm, mate.ball_velocity_field_mmps,
                                    since_ms / 1000.0, params.rolling_decel_mmps2)
        variance = params.ball_std_mm ** 2 + (params.std_growth_mmps * age / 1000.0) ** 2
        candidates.append(BallCandidate(mate.player, position, velocity,
                                        (variance, 0.0, variance), age, weight))
    return candidates


def fuse(candidates: list[BallCandidate], radius_mm: float) -> FusedBall | None:
    """The heaviest cluster (balls within ``radius_mm`` of one of them), fused; None
    without candidates. Ties go to the cluster seeded first."""
    if not candidates:
        return None
    radius2 = radius_mm * radius_mm
    best: list[BallCandidate] = []
    best_weight = -1.0
    for seed in candidates:
        sx, sy = seed.position_field_mm
        members = [c for c in candidates
                   if (c.position_field_mm[0] - sx) ** 2 + (c.position_field_mm[1] - sy) ** 2
                   <= radius2]
        weight = sum(c.weight for c in members)
        if weight > best_weight:
            best, best_weight = members, weight
    mx = sum(c.weight * c.position_field_mm[0] for c in best) / best_weight
    my = sum(c.weight * c.position_field_mm[1] for c in best) / best_weight
    vx = sum(c.weight * c.velocity_field_mmps[0] for c in best) / best_weight
    vy = sum(c.weight * c.velocity_field_mmps[1] for c in best) / best_weight
    xx = xy = yy = 0.0
    for c in best:
        dx, dy = c.position_field_mm[0] - mx, c.position_field_mm[1] - my
        cxx, cxy, cyy = c.covariance_field_mm2
        xx += c.weight * (cxx + dx * dx)
        xy += c.weight * (cxy + dx * dy)
        yy += c.weight * (cyy + dy * dy)
    return FusedBall((mx, my), (vx, vy), (xx / best_weight, xy / best_weight, yy / best_weight),
                     min(c.age_ms for c in best), best_weight,
                     tuple(sorted(c.player for c in best)))
