"""Command-line wiring of the dashboards: ``spl dashboard``, ``spl replay`` (and ``spl view``).

``add_commands(subparsers, add_match_options, add_connection)`` registers the commands
on the ``spl`` parser (match_runtime/cli.py calls it). ``spl view`` is registered here
only when the parser does not have it yet. Every command prints the URL it serves as
its first line of output (``http://127.0.0.1:PORT/...``) and accepts ``--port``.
Standalone: ``python -m dashboards.cli dashboard|view|replay ...``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Callable

AddOptions = Callable[[argparse.ArgumentParser], None]


def _config(args: argparse.Namespace):
    from match_runtime.cli import config_from_args

    return config_from_args(args)


def _session(args: argparse.Namespace):
    """The zenoh session: ``--connect`` (and ``--credentials``), else the running match of
    this machine (``--match`` or the only one, from the registry ``spl match`` keeps)."""
    from match_runtime.transport import open_session

    connect, credentials = args.connect, getattr(args, "credentials", None)
    if connect is None and not getattr(args, "config", None):
        try:
            from match_runtime.registry import find_match

            found = find_match(args.match_id)
        except (ImportError, LookupError):
            found = None
        if found is not None:
            connect = found.endpoint
            args.match_id = found.match_id
            credentials = credentials or getattr(found, "credentials", None)
    kwargs = {"credentials": credentials} if credentials is not None else {}
    return open_session(connect=connect, listen=args.listen, **kwargs)


def cmd_dashboard(args: argparse.Namespace) -> int:
    from dashboards.dashboard import serve_live

    session = _session(args)
    config = _config(args)
    with session:
        return serve_live(session, config, port=args.port, start_page="dashboard", url_file=args.url_file)


def cmd_view(args: argparse.Namespace) -> int:
    from dashboards.meshcat_view import run_view

    session = _session(args)
    config = _config(args)
    with session:
        return run_view(session, config, args.url_file, port=args.port, detail=args.detail)


def cmd_replay(args: argparse.Namespace) -> int:
    from dashboards.replay import serve_replay

    if not args.log.is_file():
        print(f"spl replay: no such log file: {args.log}", file=sys.stderr)
        return 2
    return serve_replay(args.log, port=args.port, meshcat=args.meshcat, url_file=args.url_file)


def _web_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--port", type=int, default=0, help="HTTP port on 127.0.0.1 (default: a free one)")
    parser.add_argument("--url-file", type=Path, help="also write the URL into this file")


def add_commands(subparsers: argparse._SubParsersAction, add_match_options: AddOptions,
                 add_connection: AddOptions) -> None:
    dashboard = subparsers.add_parser(
        "dashboard", help="live web dashboard of a running match (prints its URL first)")
    add_match_options(dashboard)
    add_connection(dashboard)
    _web_options(dashboard)
    dashboard.set_defaults(func=cmd_dashboard)

    replay = subparsers.add_parser("replay", help="replay a match log in the browser (prints its URL first)")
    replay.add_argument("log", type=Path, help="MCAP match log")
    replay.add_argument("--meshcat", action="store_true", help="the meshcat 3D view follows the replay")
    _web_options(replay)
    replay.set_defaults(func=cmd_replay)

    if "view" not in subparsers.choices:
        view = subparsers.add_parser("view", help="meshcat live 3D view (prints its URL first)")
        add_match_options(view)
        add_connection(view)
        _web_options(view)
        view.add_argument("--detail", choices=["light", "full"], default="light",
                          help="light: no per-tick key (default); full: also head yaw / camera frustums, "
                               "observed team-message links and jersey colours (receives every answer)")
        view.set_defaults(func=cmd_view)


def main(argv: list[str] | None = None) -> int:
    from match_runtime.cli import _add_connection, _add_match_options, _setup_logging
    from match_runtime.config import ConfigError

    parser = argparse.ArgumentParser(prog="python -m dashboards.cli", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    add_commands(sub, _add_match_options, _add_connection)
    args = parser.parse_args(argv)
    _setup_logging(verbose=False)
    try:
        return args.func(args)
    except ConfigError as error:
        print(f"{args.command}: configuration error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
