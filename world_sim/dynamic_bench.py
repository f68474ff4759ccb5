"""Cost of the dynamic fidelity: real-time factor of articulated Naos on DART.

``bench_dynamic(n_robots, substep_ms, sim_seconds)`` builds a ``DynamicWorld`` with
``n_robots`` Naos standing on a grid 0.5 m apart (not touching), then runs ``sim_seconds``
of 10 ms ticks doing what the world server does per tick for every robot: new servo
targets (the stand pose with the head turning slowly), ``step``, noisy ``sensors`` and the
ground-truth list. It returns sim seconds per wall second (construction not timed).

``bench_physics_dynamic(n_robots, substep_ms, sim_seconds)`` measures the same through the
world server's physics: a ``PhysicsWorld(fidelity="dynamic")`` with the field's ground,
goals, nets and the ball, the Naos at kick-off positions (teams of up to 5, player 4 of
team 1 next to the ball, which rolls slowly), per tick ``command_motion`` with full joint
targets (the stand, head turning), ``step``, ``sensors`` of every robot, ``robot_truths`` and
the ball state. ``bench_dynamic_all`` uses it by default (``through_physics=False``: the
bare ``DynamicWorld`` as above).

``python -m world_sim.dynamic_bench [--json PATH] [--seconds S] [--bare]`` prints the four
figures the issue asks for (1 and 10 Naos at 1 ms and 2 ms) and optionally writes them as
JSON with the keys ``dynamic_{n}_rtf_{substep}ms``.

Measured (dartpy 6.20, FCL, 2 shared vCPUs; best of 2-3 runs of 3-5 s), as CPU time of
the process (what an otherwise idle core gives) / wall time with other matches running:
    1 Nao:   1 ms 3.3x / 1.3-3.4x,   2 ms 6.0x / 3.2-6.2x real time
    10 Naos: 1 ms 0.37x / 0.28-0.37x, 2 ms 0.6-0.73x / 0.48-0.73x real time
Through ``PhysicsWorld`` (``bench_physics_dynamic``: field, goals, ball, sensors, truths),
CPU time / best wall time on the same loaded machine (load 2.5-6 on 2 vCPUs):
    1 Nao:   1 ms 2.7-3.0x / 3.0x,  2 ms 4.7-5.2x / 4.1x real time
    10 Naos: 1 ms 0.32-0.35x / 0.31x, 2 ms 0.63x / 0.64x real time
i.e. 88-98 % of the bare DynamicWorld's rate; the difference is the ball and goal
geometry in DART's broadphase, the two contact queries per substep while the ball or
two robots are within reach, and the command and sensor conversions.
About 70-80 % of the time is DART's world.step: per robot and substep about 0.23 ms
while standing (the boxed LCP of the 24 servo rows plus 8 foot contacts, solved
together), so the cost is linear in the robots and in 1 / substep. The rest is the
servo loop before each substep and the sensor/contact pass once per tick (Python).
"""

from __future__ import annotations

import argparse
import json
import math
import time

from match_runtime.field import kickoff_pose
from match_runtime.messages import MotionOutput, Pose2D
from world_sim.dynamic_robot import DynamicParams, DynamicWorld
from world_sim.nao_model import JOINT_INDEX, JOINT_NAMES, STAND_POSE

TICK_S = 0.01


def _grid(n_robots: int, spacing_mm: float = 500.0) -> list[Pose2D]:
    columns = max(1, math.ceil(math.sqrt(n_robots)))
    return [Pose2D((i % columns) * spacing_mm, (i // columns) * spacing_mm, 0.0) for i in range(n_robots)]


def bench_dynamic(n_robots: int, substep_ms: float, sim_seconds: float, seed: int = 0) -> float:
    """Real-time factor (sim seconds per wall second) of ``n_robots`` standing Naos."""
    if n_robots < 1 or sim_seconds <= 0:
        raise ValueError("n_robots must be >= 1 and sim_seconds > 0")
    world = DynamicWorld([(1 + i // 10, 1 + i % 10) for i in range(n_robots)],
                         DynamicParams(substep_s=substep_ms / 1000.0), seed=seed)
    keys = world.robot_keys()
    for key, pose in zip(keys, _grid(n_robots)):
        world.reset_standing(key, pose)
    ticks = max(1, round(sim_seconds / TICK_S))
    start = time.perf_counter()
    for tick in range(ticks):
        head = {"HeadYaw": 0.5 * math.sin(tick * TICK_S)}
        for key in keys:
            world.set_targets(key, head)
        world.step(TICK_S)
        for key in keys:
            world.sensors(key)
        world.robot_truths()
    wall = time.perf_counter() - start
    return ticks * TICK_S / wall


def bench_physics_dynamic(n_robots: int, substep_ms: float, sim_seconds: float, seed: int = 0) -> float:
    """Real-time factor of ``n_robots`` standing Naos in a ``PhysicsWorld`` (field, goals, ball)."""
    from world_sim.physics import PhysicsParams, PhysicsWorld  # physics imports this package's robots

    if not 1 <= n_robots <= 14 or sim_seconds <= 0:
        raise ValueError("n_robots must be in 1..14 and sim_seconds > 0")
    per_team = min(7, max(5, math.ceil(n_robots / 2)))
    keys = [(1 + i // per_team, 1 + i % per_team) for i in range(n_robots)]
    if n_robots == 1:
        keys = [(1, 4)]  # the kick-off player next to the ball
    world = PhysicsWorld(keys, PhysicsParams(fidelity="dynamic", substep_s=substep_ms / 1000.0), seed=seed)
    for team, player in keys:
        world.set_robot_pose(team, player, kickoff_pose(team, player, kicking_team=1))
    world.set_ball(0.0, 0.0, -150.0, 50.0)
    stand = [STAND_POSE[name] for name in JOINT_NAMES]
    head = JOINT_INDEX["HeadYaw"]
    ticks = max(1, round(sim_seconds / TICK_S))
    start = time.perf_counter()
    for tick in range(ticks):
        stand[head] = 0.5 * math.sin(tick * TICK_S)
        motion = MotionOutput(Pose2D(0.0, 0.0, 0.0), None, stand[head], list(stand))
        for key in keys:
            world.command_motion(*key, motion)
        world.step(TICK_S)
        for key in keys:
            world.sensors(*key)
        world.robot_truths()
        world.ball_position_mm()
        world.ball_velocity_mmps()
    wall = time.perf_counter() - start
    return ticks * TICK_S / wall


def bench_dynamic_all(sim_seconds: float = 5.0, repeats: int = 1, through_physics: bool = True) -> dict[str, float]:
    """The issue's figures: best of ``repeats`` runs each (``through_physics``: measured with
    ``bench_physics_dynamic``, else ``bench_dynamic``)."""
    bench = bench_physics_dynamic if through_physics else bench_dynamic
    results: dict[str, float] = {}
    for n_robots in (1, 10):
        for substep_ms in (1, 2):
            results[f"dynamic_{n_robots}_rtf_{substep_ms}ms"] = max(
                bench(n_robots, substep_ms, sim_seconds) for _ in range(repeats))
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="sim seconds per run")
    parser.add_argument("--repeats", type=int, default=1, help="runs per figure (best is kept)")
    parser.add_argument("--json", dest="json_path", help="write the figures to this file")
    parser.add_argument("--bare", action="store_true", help="bare DynamicWorld (no field, goals, ball)")
    args = parser.parse_args(argv)
    results = bench_dynamic_all(args.seconds, args.repeats, through_physics=not args.bare)
    for name, value in results.items():
        print(f"{name}: {value:.3f}")
    if args.json_path:
        with open(args.json_path, "w", encoding="utf-8") as handle:
            json.dump(results, handle, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
