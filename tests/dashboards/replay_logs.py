"""Match logs for the replay tests: a synthetic one with behaviour-log keys and the full
beliefs (pose hypotheses, covariance, team ball, tracked robots), which the robot stack
does not publish yet, written with the real recorder and message types."""

from __future__ import annotations

import math
from pathlib import Path

from msgspec import Struct

from match_runtime import messages as m
from match_runtime.recorder import MatchRecorder

OPTION_NAMES = ("play_soccer", "striker", "go_to_ball", "walk_to_pose")


class BehaviourOption(Struct, frozen=True):
    name: str
    depth: int
    state: str
    option_ms: int
    state_ms: int


class BehaviourLog(Struct, frozen=True):
    """The proposed behaviour-log message (docs/dashboards.md): activation tree and symbols."""

    tick: int
    options: list[BehaviourOption]
    inputs: dict[str, float]
    outputs: dict[str, float]


def behaviour_at(tick: int) -> BehaviourLog:
    """Changes every cognition cycle, so a wrong frame shows a different option path."""
    cycle = tick // 3
    depth_two = OPTION_NAMES[2 + cycle % 2]
    options = [BehaviourOption("play_soccer", 0, "playing", tick * 10, tick * 10),
               BehaviourOption("striker", 1, "attack" if cycle % 3 else "wait", tick * 10, cycle * 7),
               BehaviourOption(depth_two, 2, f"state{cycle % 5}", cycle * 30, 0)]
    return BehaviourLog(tick, options, {"ball.distance": 1000.0 - cycle, "ball.angle": round(0.01 * cycle, 3)},
                        {"walk.forward": float(cycle % 4) * 50.0})


def beliefs_at(tick: int, truth: m.RobotTruth, other: m.RobotTruth) -> m.RobotBeliefs:
    """Changes every cognition cycle: a mirrored second hypothesis whose weight grows, a
    covariance that grows and turns, a team ball only in team 1, the other robot tracked."""
    p = truth.pose_field
    cycle = tick // 3
    weight = min(0.45, 0.02 * cycle)
    turn = 0.05 * cycle
    major, minor = 100.0 + 10 * cycle, 50.0
    c, s = math.cos(turn), math.sin(turn)
    covariance = (major**2 * c * c + minor**2 * s * s, (major**2 - minor**2) * c * s, 0.0,
                  major**2 * s * s + minor**2 * c * c, 0.0, (0.05 + 0.01 * cycle) ** 2)
    team_ball = (tick * 5.0 + 40, -5.0) if truth.team == 1 else None
    return m.RobotBeliefs(
        m.Pose2D(p.x_mm + 20, p.y_mm - 10, p.theta_rad + 0.01), 0.8, (tick * 5.0 + 30, 5.0), 0, None, "playing",
        pose_covariance=covariance,
        hypotheses=[(p.x_mm + 20, p.y_mm - 10, p.theta_rad + 0.01, 1.0 - weight),
                    (-p.x_mm, -p.y_mm, p.theta_rad + math.pi, weight)],
        team_ball_field_mm=team_ball, team_ball_age_ms=30 * (cycle % 4) if team_ball else -1,
        robots=[(other.pose_field.x_mm, other.pose_field.y_mm, other.team)])


def write_behaviour_log(path: Path, ticks: int = 60, match_id: str = "synthetic") -> Path:
    """Two robots walking in circles, with full beliefs every cognition tick; robot 1.1
    logs its behaviour every cognition tick."""
    recorder = MatchRecorder(path, match_id)
    prefix = f"spl/{match_id}"
    robots = ((1, 1), (2, 1))
    for tick in range(ticks):
        time_ms = tick * 10
        truths = []
        for team, player in robots:
            angle = tick * 0.02 * (1 if team == 1 else -1)
            pose = m.Pose2D(1000 * math.cos(angle) * (1 if team == 1 else -1), 1000 * math.sin(angle), angle)
            truths.append(m.RobotTruth(team, player, pose, 0.32, False, True))
        truth = m.GroundTruth(tick, time_ms, m.Vec3(tick * 5.0, 0.0, 50.0), m.Vec3(500.0, 0.0, 0.0), truths)
        recorder.record(f"{prefix}/world/ground_truth", time_ms, truth)
        for (team, player), robot in zip(robots, truths):
            beliefs = None
            if tick % 3 == 0:
                beliefs = beliefs_at(tick, robot, next(r for r in truths if r is not robot))
            answer = m.RobotAnswer(tick, team, player, 0, m.MotionOutput(m.Pose2D(1, 0, 0), None, 0.1 * team),
                                   None, None, beliefs, {})
            recorder.record(f"{prefix}/robot/{team}/{player}/answer", time_ms, answer)
            if (team, player) == (1, 1) and tick % 3 == 0:
                recorder.record(f"{prefix}/robot/1/1/behaviour", time_ms, behaviour_at(tick))
        if tick == 50:  # the module timings robots publish once a sim second: not a behaviour log
            timings = m.RobotTimings(0, 490, {"cognition": {"self_locator": m.WindowTiming(0.4, 0.9, 17)}})
            recorder.record(f"{prefix}/robot/2/1/timings", time_ms, timings, wall_clock=True)
    recorder.close()
    return path
