"""``spl bench world``: world step cost, measured on the pure physics (no processes).

Each figure is a real-time factor (sim seconds per wall second) or a render time,
best of ``repeats`` runs so a busy machine disturbs it less.
"""

from __future__ import annotations

import math
import time

from match_runtime.config import MOTION_TICK_MS
from match_runtime.field import sideline_pose
from match_runtime.messages import MotionOutput, Pose2D
from world_sim.physics import PhysicsWorld

WALK_FORWARD_MMPS = 250.0
WALK_TURN_RADPS = 0.3


def bench_kinematic(n_robots: int = 10, sim_seconds: float = 5.0, repeats: int = 3) -> float:
    """10 robots walking and turning over the field, ball rolling among them."""
    robots = [(1 + i % 2, 1 + i // 2) for i in range(n_robots)]
    tick_s = MOTION_TICK_MS / 1000
    ticks = round(sim_seconds / tick_s)
    best = math.inf
    for _ in range(repeats):
        world = PhysicsWorld(robots)
        for team, player in robots:
            start = sideline_pose(team, player)
            world.set_robot_pose(team, player, Pose2D(start.x_mm, start.y_mm + 1500, start.theta_rad))
        world.set_ball(0.0, 0.0, 800.0, 300.0)
        step = MotionOutput(Pose2D(WALK_FORWARD_MMPS * tick_s, 0.0, WALK_TURN_RADPS * tick_s), None, 0.0)
        started = time.perf_counter()
        for _ in range(ticks):
            for team, player in robots:
                world.command_motion(team, player, step)
            world.step(tick_s)
        best = min(best, time.perf_counter() - started)
    return sim_seconds / best


def bench_world() -> dict:
    from robot_agent.hardware.camera import bench_render  # the camera renders in the robot's hardware layer

    from world_sim.dynamic_bench import bench_dynamic_all

    return {
        "kinematic_10_rtf": round(bench_kinematic(), 2),
        **bench_dynamic_all(),
        "render_ms_320x240": round(bench_render((320, 240), 200), 2),
        "render_ms_640x480": round(bench_render((640, 480), 100), 2),
    }
