"""The ``spl`` command line: match, world, gc, robot, inject, view, dashboard, replay, log,
bench."""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
from pathlib import Path

import msgspec

from match_runtime.config import ConfigError, MatchConfig, load_config, parse_players, parse_teams

EXIT_CONFIG = 2


def _add_match_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("match")
    group.add_argument("--config", type=Path, help="match config JSON (written by spl match)")
    group.add_argument("--match", dest="match_id", help="match id, part of every zenoh key")
    group.add_argument("--players", help="players per team, NvM with 1..7 each (default 5v5)")
    group.add_argument("--duration", type=float, help="match length in sim seconds")
    group.add_argument("--seed", type=int)
    group.add_argument("--mode", choices=["lockstep", "realtime"])
    group.add_argument("--speed", type=float, help="realtime pacing factor (2 = twice real time)")
    group.add_argument("--deadline-ms", type=int, help="lockstep wall-clock wait per tick")
    group.add_argument("--loss", type=float, help="team-message loss probability 0..1")
    group.add_argument("--delay", type=int, dest="delay_ms", help="team-message delay in sim ms")
    group.add_argument("--physics", choices=["kinematic", "dynamic"],
                       help="robot bodies: kinematic (default, fast) or the articulated Nao (dynamic)")
    group.add_argument("--perception", choices=["oracle", "vision"],
                       help="robot percepts: the hardware layer's percept oracle (default), or "
                            "camera images rendered in each robot and its vision pipeline")
    group.add_argument("--rules", help="rule profile: champions_cup, challenge_shield, custom (default) or a JSON path")
    group.add_argument("--teams", help="GameController team numbers A,B (default 1,2)")
    group.add_argument("--gc-udp", action="store_true", default=None,
                       help="GameController3 UDP bridge on loopback: control data to 3838, return data on 3939")
    group.add_argument("--channel-config", type=Path,
                       help="team-message channel JSON: defaults, per-team and per-link overrides")
    group.add_argument("--log", dest="log_path", help="MCAP log path")
    group.add_argument("--summary-json", dest="summary_json")


def _add_connection(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--connect", help="zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447")
    parser.add_argument("--listen", help="zenoh endpoint to listen on (default: a free loopback port)")
    parser.add_argument("--credentials", type=Path,
                        help="this process's zenoh credentials in a secured match (written by spl match into "
                             "<run dir>/security/; default $SPL_CREDENTIALS): a client of the match's hub, "
                             "which the world's credentials make it host")


def config_from_args(args: argparse.Namespace, **overrides) -> MatchConfig:
    """The config file (if any), then the command-line options over it."""
    base = load_config(args.config) if getattr(args, "config", None) else MatchConfig()
    values = msgspec.structs.asdict(base)
    fields = ("match_id", "duration", "seed", "mode", "speed", "deadline_ms", "loss", "delay_ms",
              "physics", "perception", "rules", "gc_udp", "log_path", "summary_json")
    for name in fields:
        value = getattr(args, name, None)
        if value is not None:
            values["duration_s" if name == "duration" else name] = value
    if getattr(args, "players", None):
        values["players"] = parse_players(args.players)
    if getattr(args, "teams", None):
        values["team_numbers"] = parse_teams(args.teams)
    if values.get("rules") and values["rules"].endswith(".json"):
        values["rules"] = str(Path(values["rules"]).resolve())  # children run elsewhere
    if getattr(args, "channel_config", None):
        from world_sim.channel import ChannelConfigError, load_channel_config

        try:
            values["channel"] = load_channel_config(args.channel_config)
        except ChannelConfigError as error:
            raise ConfigError(str(error)) from None
    values.update(overrides)
    if values.get("rules"):
        from game_controller.profile import ProfileError, load_profile

        try:
            load_profile(values["rules"])  # fail here, not in the GC process
        except ProfileError as error:
            raise ConfigError(str(error)) from None
    try:
        return msgspec.convert(values, MatchConfig)
    except msgspec.ValidationError as error:
        raise ConfigError(str(error)) from None


def _setup_logging(verbose: bool = True) -> None:
    logging.basicConfig(level=logging.INFO if verbose else logging.WARNING,
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")


def cmd_world(args: argparse.Namespace) -> int:
    from match_runtime.transport import open_session
    from world_sim.server import WorldServer

    config = config_from_args(args)
    with open_session(connect=args.connect, listen=args.listen, credentials=args.credentials) as session:
        server = WorldServer(config, session)
        signal.signal(signal.SIGTERM, lambda *_: server.request_stop("terminated"))
        signal.signal(signal.SIGINT, lambda *_: server.request_stop("interrupted"))
        return server.run()


def cmd_gc(args: argparse.Namespace) -> int:
    from game_controller.process import run_gc
    from match_runtime.transport import open_session

    config = config_from_args(args)
    with open_session(connect=args.connect, listen=args.listen, credentials=args.credentials) as session:
        return run_gc(session, config, args.incarnation, udp=config.gc_udp)


def cmd_robot(args: argparse.Namespace) -> int:
    from match_runtime.transport import open_session
    from robot_agent.process import run_robot

    config = config_from_args(args)
    if (args.team, args.player) not in config.robots():
        raise ConfigError(f"robot {args.team}.{args.player} is not in a {config.players[0]}v{config.players[1]} match")
    with open_session(connect=args.connect, listen=args.listen, credentials=args.credentials) as session:
        return run_robot(session, config, args.team, args.player, args.incarnation)


def cmd_match(args: argparse.Namespace) -> int:
    from match_runtime.progress import run_match

    defaults = {}
    if not args.match_id and not args.config:
        defaults["match_id"] = f"m{os.getpid()}"
    config = config_from_args(args, **defaults)
    run_dir = Path(args.run_dir or Path("runs") / config.match_id)
    if config.log_path is None:
        config = msgspec.structs.replace(config, log_path=str(run_dir / "match.mcap"))
    return run_match(config, run_dir, router=args.router, restart_crashed=args.restart_crashed,
                     headless=args.headless, secure=not args.insecure)


def cmd_log_digest(args: argparse.Namespace) -> int:
    from match_runtime.recorder import log_digest

    print(log_digest(args.path))
    return 0


def cmd_bench_match(args: argparse.Namespace) -> int:
    from match_runtime.bench import bench_match, write_result

    write_result(bench_match(args.players, args.duration, args.seed), args.json)
    return 0


def cmd_bench_world(args: argparse.Namespace) -> int:
    from match_runtime.bench import write_result
    from world_sim.bench import bench_world

    write_result(bench_world(), args.json)
    return 0


def cmd_bench_motion(args: argparse.Namespace) -> int:
    from match_runtime.bench import write_result
    from robot_agent.motion_engine.motion_bench import bench_motion

    write_result(bench_motion(args.seed, args.quick, args.kicks, args.standups), args.json)
    return 0


def cmd_bench_vision(args: argparse.Namespace) -> int:
    from match_runtime.bench import write_result
    from robot_agent.vision.bench import bench_vision_all

    write_result(bench_vision_all(args.frames, args.seed, args.classifier), args.json)
    return 0


def cmd_bench_localization(args: argparse.Namespace) -> int:
    from match_runtime.bench import write_result
    from match_runtime.localization_bench import BenchParameters, bench_localization

    params = BenchParameters.for_trials(args.trials, perception=args.perception)
    write_result(bench_localization(params, args.seed), args.json)
    return 0


def cmd_bench_behaviour(args: argparse.Namespace) -> int:
    from match_runtime.bench import write_result
    from match_runtime.behaviour_bench import BehaviourBenchParameters, bench_behaviour, parse_losses

    try:
        params = BehaviourBenchParameters(players=args.players, duration_s=args.duration, seeds=args.seeds,
                                          losses=parse_losses(args.loss))
    except ValueError as error:
        raise ConfigError(str(error)) from None
    write_result(bench_behaviour(params, args.run_dir), args.json)
    return 0


def cmd_inject(args: argparse.Namespace) -> int:
    """A live channel change for a running match, applied at its next tick and logged."""
    from match_runtime import codec
    from match_runtime.keys import KeySpace
    from match_runtime.registry import find_match
    from match_runtime.transport import open_session, query
    from world_sim.channel import ChannelChange, ChannelConfigError, parse_burst_option

    try:
        match = find_match(args.match_id)
    except LookupError as error:
        print(f"spl inject: {error}", file=sys.stderr)
        return EXIT_CONFIG
    fields = {name: value for name, value in (
        ("loss", args.loss), ("delay_ms", args.delay_ms), ("jitter_ms", args.jitter_ms),
        ("jitter_distribution", args.jitter_distribution), ("duplicate", args.duplicate),
        ("reorder", args.reorder), ("reorder_delay_ms", args.reorder_delay_ms),
        ("team", args.team), ("link", args.link)) if value is not None}
    if args.down or args.up:
        fields["down"] = bool(args.down)
    try:
        if args.burst:
            fields.update(parse_burst_option(args.burst))
        change = ChannelChange(reset=args.reset, **fields)
    except ChannelConfigError as error:
        raise ConfigError(str(error)) from None
    with open_session(connect=args.connect or match.endpoint,
                      credentials=args.credentials or match.credentials) as session:
        reply = codec.CONTROL_REPLY.decode(query(session, KeySpace(match.match_id).world_control,
                                                 codec.CONTROL_REQUEST.encode(change)))
    print(f"match {match.match_id} tick {reply.tick}: {change.describe()} -> {reply.message}")
    return 0 if reply.ok else 1


def cmd_bench_teamcomm(args: argparse.Namespace) -> int:
    from match_runtime.bench import write_result
    from teamcomm.bench import run_teamcomm_benchmark

    write_result(run_teamcomm_benchmark(messages_per_link=args.messages, seed=args.seed), args.json)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="spl", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    match = sub.add_parser("match", help="start and supervise a whole match")
    _add_match_options(match)
    match.add_argument("--headless", action="store_true", help="no viewer; a progress line every few sim seconds")
    match.add_argument("--router", help="use this zenoh router instead of loopback peers")
    match.add_argument("--restart-crashed", action="store_true", help="restart robot processes that die")
    match.add_argument("--insecure", action="store_true",
                       help="no credentials and no access control: a zenoh peer mesh, only the world's relay checks")
    match.add_argument("--run-dir", help="folder for process logs (default runs/<match id>)")
    match.set_defaults(func=cmd_match)

    world = sub.add_parser("world", help="the world server (sim clock, physics, network, log)")
    _add_match_options(world)
    _add_connection(world)
    world.set_defaults(func=cmd_world)

    gc = sub.add_parser("gc", help="the game controller")
    gc.add_argument("--incarnation", type=int, default=0, help="restart count (set by spl match)")
    gc.add_argument("--udp", dest="gc_udp", action="store_true", default=None,
                    help="the GameController3 UDP bridge (same as --gc-udp)")
    _add_match_options(gc)
    _add_connection(gc)
    gc.set_defaults(func=cmd_gc)

    robot = sub.add_parser("robot", help="one robot process")
    robot.add_argument("--team", type=int, required=True)
    robot.add_argument("--player", type=int, required=True)
    robot.add_argument("--incarnation", type=int, default=0, help="restart count (set by spl match)")
    _add_match_options(robot)
    _add_connection(robot)
    robot.set_defaults(func=cmd_robot)

    from dashboards.cli import add_commands  # spl view, spl dashboard, spl replay

    add_commands(sub, _add_match_options, _add_connection)

    inject = sub.add_parser("inject", help="change a running match's team-message channel live")
    inject.add_argument("--match", dest="match_id", help="match id (default: the only running match)")
    inject.add_argument("--connect", help="zenoh endpoint (default: the match's own)")
    inject.add_argument("--credentials", type=Path, help="control credentials (default: the match's own)")
    inject.add_argument("--loss", type=float, help="Bernoulli loss probability 0..1")
    inject.add_argument("--delay", dest="delay_ms", type=float, help="mean delay, sim ms")
    inject.add_argument("--jitter", dest="jitter_ms", type=float, help="delay standard deviation, sim ms")
    inject.add_argument("--jitter-distribution", choices=["normal", "uniform"])
    inject.add_argument("--burst", help="Gilbert-Elliott P_GB,P_BG[,LOSS_GOOD[,LOSS_BAD]] (P_GB 0: off)")
    inject.add_argument("--duplicate", type=float, help="duplication probability 0..1")
    inject.add_argument("--reorder", type=float, help="probability that a message is held back")
    inject.add_argument("--reorder-delay", dest="reorder_delay_ms", type=float)
    inject.add_argument("--down", action="store_true", help="the scope loses everything")
    inject.add_argument("--up", action="store_true", help="undo --down")
    inject.add_argument("--team", type=int, choices=[1, 2], help="only links of this sending team")
    inject.add_argument("--link", help="only this link, SENDER->RECEIVER, e.g. 1.2->1.4")
    inject.add_argument("--reset", action="store_true", help="first return the scope to the match config")
    inject.set_defaults(func=cmd_inject)

    log_cmd = sub.add_parser("log", help="match log tools")
    log_sub = log_cmd.add_subparsers(dest="log_command", required=True)
    digest = log_sub.add_parser("digest", help="hash of the log content, without wall-clock data")
    digest.add_argument("path", type=Path)
    digest.set_defaults(func=cmd_log_digest)

    bench = sub.add_parser("bench", help="benchmarks")
    bench_sub = bench.add_subparsers(dest="bench_command", required=True)
    bench_match = bench_sub.add_parser("match", help="lockstep match as fast as possible")
    bench_match.add_argument("--players", default="1v1")
    bench_match.add_argument("--duration", type=float, default=20.0)
    bench_match.add_argument("--seed", type=int, default=1)
    bench_match.add_argument("--json", type=Path)
    bench_match.set_defaults(func=cmd_bench_match)
    bench_teamcomm = bench_sub.add_parser("teamcomm", help="channel-model statistics against their parameters")
    bench_teamcomm.add_argument("--messages", type=int, default=10_000, help="messages per link")
    bench_teamcomm.add_argument("--seed", type=int, default=1)
    bench_teamcomm.add_argument("--json", type=Path)
    bench_teamcomm.set_defaults(func=cmd_bench_teamcomm)
    bench_world = bench_sub.add_parser("world", help="world step cost and camera render time")
    bench_world.add_argument("--json", type=Path)
    bench_world.set_defaults(func=cmd_bench_world)
    bench_motion = bench_sub.add_parser(
        "motion", help="walk, ZMP tracking, push, kick and stand-up on the DART Nao; cycle cost")
    bench_motion.add_argument("--seed", type=int, default=0)
    bench_motion.add_argument("--kicks", type=int, default=20, help="front kicks (side kicks: half)")
    bench_motion.add_argument("--standups", type=int, default=10, help="stand-ups per side")
    bench_motion.add_argument("--quick", action="store_true", help="short trials (a smoke run)")
    bench_motion.add_argument("--json", type=Path)
    bench_motion.set_defaults(func=cmd_bench_motion)
    bench_vision = bench_sub.add_parser(
        "vision", help="vision pipeline on rendered frames: recall, precision, error, cost")
    bench_vision.add_argument("--frames", type=int, default=1000, help="frames per variant")
    bench_vision.add_argument("--seed", type=int, default=0)
    bench_vision.add_argument("--classifier", choices=["table", "tableless"], default="table",
                              help="colour classifier of the clean and noisy runs (dark: tableless)")
    bench_vision.add_argument("--json", type=Path)
    bench_vision.set_defaults(func=cmd_bench_vision)
    bench_localization = bench_sub.add_parser(
        "localization", help="pose error, recovery from teleports, penalties and mirroring, team ball, "
                             "modeling cost in lockstep 5v5 matches")
    bench_localization.add_argument("--seed", type=int, default=1)
    bench_localization.add_argument("--trials", type=int, default=40,
                                    help="teleport trials (return, cooperative and symmetry: half as many each)")
    bench_localization.add_argument("--perception", choices=["oracle", "vision"], default="oracle")
    bench_localization.add_argument("--json", type=Path)
    bench_localization.set_defaults(func=cmd_bench_localization)
    bench_behaviour = bench_sub.add_parser(
        "behaviour", help="goals, penalties, ball players, message budget, kick-off contact and behaviour "
                          "cost in lockstep matches, a match per seed and loss level")
    bench_behaviour.add_argument("--players", default="5v5")
    bench_behaviour.add_argument("--duration", type=float, default=600.0, help="sim s per match")
    bench_behaviour.add_argument("--seeds", type=int, default=5, help="seeds 1..N per loss level")
    bench_behaviour.add_argument("--loss", default="0",
                                 help="team-message loss levels P,... on both teams' links (default 0)")
    bench_behaviour.add_argument("--run-dir", type=Path, help="keep each run's log and summary here")
    bench_behaviour.add_argument("--json", type=Path)
    bench_behaviour.set_defaults(func=cmd_bench_behaviour)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    _setup_logging()
    try:
        return args.func(args)
    except ConfigError as error:
        print(f"spl {args.command}: configuration error: {error}", file=sys.stderr)
        return EXIT_CONFIG


if __name__ == "__main__":
    sys.exit(main())
