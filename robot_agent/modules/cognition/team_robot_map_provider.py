"""TeamRobotMapProvider: the team's picture of the robots on the field (not this robot).

Three sources, all in the field frame: the own RobotMap; each teammate's own pose as it
sent it (a TrackedRobot of the own team with ``teammate_player`` set, its standard
deviation from the pose quality); the teammates' observations (their robot maps, with
the sender's pose uncertainty added). Every entry's covariance grows with its age
(robots walk; ages run to now through the sim timestamps). A teammate's observation
near this robot's own pose that is of the own team or unknown is this robot, and dropped
(the nearer the fresher it is: the robot has walked since an old one was made).

Merging is greedy, surest first (the teammates' self-reports, then by variance): an
entry joins the cluster nearest in Mahalanobis distance within the gate, unless the
cluster already holds an entry of the same source (a robot map never reports one robot
twice; two teammates are two robots) or the jerseys disagree (own team is never merged
with the opponent when a jersey says otherwise); a cluster's estimate is the
information-weighted fusion of its entries.
"""

from __future__ import annotations

from msgspec import Struct

from match_runtime.messages import Pose2D
from robot_agent.framework import Inputs, Module
from robot_agent.representations import (
    FrameInfo,
    RobotMap,
    RobotPose,
    TeammateData,
    TeamRobotMap,
    TrackedRobot,
)


class TeamRobotMapParameters(Struct, frozen=True, forbid_unknown_fields=True):
    teammate_std_mm: float = 100.0  # a teammate's own pose at pose quality 1 ...
    teammate_lost_std_mm: float = 1500.0  # ... at quality 0 (linear in between)
    std_growth_mmps: float = 300.0  # an entry's standard deviation grows with its age
    min_std_mm: float = 20.0  # added to every entry (the wire's step; no singular entry)
    max_age_ms: int = 6000  # older teammate reports and observations are left out
    merge_gate_chi2: float = 9.21  # 2 dof, 99 %
    max_merge_distance_mm: float = 1000.0  # never merged farther apart
    self_gate_mm: float = 400.0  # a teammate's observation this near the own pose is this robot,
    self_gate_growth_mmps: float = 250.0  # ... the gate growing with the observation's age (the
    self_gate_max_mm: float = 1000.0  # robot walked since), up to this

    def __post_init__(self) -> None:
        for name in self.__struct_fields__:
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be > 0")


class _Entry:
    """One report of a robot, its covariance already grown with age. ``velocity`` only
    from the own map's tracks; ``player`` a teammate's number for its self-report."""

    __slots__ = ("x", "y", "xx", "xy", "yy", "velocity", "team", "fallen", "age_ms", "source",
                 "player")

    def __init__(self, position: tuple[float, float], cov: tuple[float, float, float],
                 velocity: tuple[float, float] | None, team: int, fallen: bool, age_ms: int,
                 source: int, player: int = 0) -> None:
        self.x, self.y = position
        self.xx, self.xy, self.yy = cov
        self.velocity, self.team, self.fallen, self.age_ms = velocity, team, fallen, age_ms
        self.source, self.player = source, player


class _Cluster:
    """Entries fused in information form (information matrix and vector summed)."""

    __slots__ = ("entries", "sources", "team", "player", "ixx", "ixy", "iyy", "jx", "jy",
                 "x", "y", "xx", "xy", "yy")

    def __init__(self, entry: _Entry) -> None:
        self.entries: list[_Entry] = []
        self.sources: set[int] = set()
        self.team = self.player = 0
        self.ixx = self.ixy = self.iyy = self.jx = self.jy = 0.0
        self.join(entry)

    def join(self, e: _Entry) -> None:
        self.entries.append(e)
        self.sources.add(e.source)
        self.team = self.team or e.team
        self.player = self.player or e.player
        det = e.xx * e.yy - e.xy * e.xy
        ixx, ixy, iyy = e.yy / det, -e.xy / det, e.xx / det
        self.ixx += ixx
        self.ixy += ixy
        self.iyy += iyy
        self.jx += ixx * e.x + ixy * e.y
        self.jy += ixy * e.x + iyy * e.y
        det = self.ixx * self.iyy - self.ixy * self.ixy
        self.xx, self.xy, self.yy = self.iyy / det, -self.ixy / det, self.ixx / det
        self.x = self.xx * self.jx + self.xy * self.jy
        self.y = self.xy * self.jx + self.yy * self.jy

    def accepts(self, e: _Entry) -> bool:
        """Not a second entry of one source, no second teammate, no jersey conflict."""
        return (e.source not in self.sources and not (e.player and self.player)
                and not (e.team and self.team and e.team != self.team))

    def robot(self) -> TrackedRobot:
        freshest = min(self.entries, key=lambda e: e.age_ms)
        velocity = next((e.velocity for e in self.entries if e.velocity is not None), (0.0, 0.0))
        return TrackedRobot(position_field_mm=(self.x, self.y), velocity_field_mmps=velocity,
                            covariance_field_mm2=(self.xx, self.xy, self.yy), team=self.team,
                            fallen=freshest.fallen, age_ms=freshest.age_ms,
                            teammate_player=self.player)


class TeamRobotMapProvider(Module):
    REQUIRES = (RobotMap, TeammateData, RobotPose, FrameInfo)
    PROVIDES = (TeamRobotMap,)
    Parameters = TeamRobotMapParameters

    def provide(self, inputs: Inputs) -> TeamRobotMap:
        entries = self._entries(inputs[RobotMap], inputs[TeammateData],
                                inputs[RobotPose].pose_field, inputs[FrameInfo].time_ms)
        entries.sort(key=lambda e: (e.player == 0, e.xx + e.yy))
        clusters: list[_Cluster] = []
        for entry in entries:
            best = self._nearest(clusters, entry)
            if best is None:
                clusters.append(_Cluster(entry))
            else:
                best.join(entry)
        return TeamRobotMap(robots=tuple(c.robot() for c in clusters))

    def _entries(self, own_map: RobotMap, team: TeammateData, pose: Pose2D,
                 now: int) -> list[_Entry]:
        p = self.params
        me, own_team = self.context.player, self.context.team
        growth = p.std_growth_mmps / 1000.0  # mm per ms

        def grown(variance: float, age_ms: int) -> float:
            return variance + p.min_std_mm ** 2 + (growth * age_ms) ** 2

        entries = []
        for r in own_map.robots:
            xx, xy, yy = r.covariance_field_mm2
            extra = grown(0.0, r.age_ms)
            entries.append(_Entry(r.position_field_mm, (xx + extra, xy, yy + extra),
                                  r.velocity_field_mmps, r.team, r.fallen, r.age_ms, me))
        for mate in team.teammates:
            since = now - mate.sent_ms
            if since > p.max_age_ms:
                continue
            quality = min(max(mate.pose_quality, 0.0), 1.0)
            pose_std = (p.teammate_lost_std_mm
                        + quality * (p.teammate_std_mm - p.teammate_lost_std_mm))
            variance = grown(pose_std ** 2, since)
            entries.append(_Entry((mate.pose_field.x_mm, mate.pose_field.y_mm),
                                  (variance, 0.0, variance), None, own_team, mate.fallen,
                                  since, mate.player, mate.player))
            for o in mate.observations:
                age = o.age_ms + since
                x, y = o.position_field_mm
                gate = min(p.self_gate_mm + p.self_gate_growth_mmps * age / 1000.0,
                           p.self_gate_max_mm)
                if age > p.max_age_ms or (o.team in (0, own_team) and (
                        (x - pose.x_mm) ** 2 + (y - pose.y_mm) ** 2 <= gate * gate)):
                    continue
                variance = grown(o.std_mm ** 2 + pose_std ** 2, age)
                entries.append(_Entry(o.position_field_mm, (variance, 0.0, variance), None,
                                      o.team, o.fallen, age, mate.player))
        return entries

    def _nearest(self, clusters: list[_Cluster], e: _Entry) -> _Cluster | None:
        """The accepting cluster nearest in Mahalanobis distance within the gates."""
        p = self.params
        reach = p.max_merge_distance_mm
        best, best_d2 = None, p.merge_gate_chi2
        for c in clusters:
            dx, dy = e.x - c.x, e.y - c.y
            if abs(dx) > reach or abs(dy) > reach or dx * dx + dy * dy > reach * reach \
                    or not c.accepts(e):
                continue
            sxx, sxy, syy = c.xx + e.xx, c.xy + e.xy, c.yy + e.yy
            d2 = (syy * dx * dx - 2.0 * sxy * dx * dy + sxx * dy * dy) / (sxx * syy - sxy * sxy)
            if d2 <= best_d2:
                best, best_d2 = c, d2
        return best
