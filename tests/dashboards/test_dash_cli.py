"""The commands print the URL they serve on their first line and take --port (no browser)."""

import argparse
import json
import sys
import time
import urllib.request
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

from replay_logs import write_behaviour_log  # noqa: E402

from dashboards.cli import add_commands  # noqa: E402
from match_runtime.transport import free_loopback_port  # noqa: E402


def get_json(url, attempts=50):
    for _ in range(attempts):
        try:
            return json.load(urllib.request.urlopen(url, timeout=5))
        except urllib.error.HTTPError as error:
            if error.code != 503:  # 503: the replay is still loading
                raise
        time.sleep(0.1)
    raise TimeoutError(url)


def test_replay_prints_its_url_first_and_serves_the_log(serve, tmp_path):
    log = write_behaviour_log(tmp_path / "b.mcap")
    url = serve("replay", str(log))
    meta = get_json(url + "api/meta")
    assert meta["frames"] == 60 or meta["loading"]
    frame = get_json(url + "api/frame?i=3")
    assert frame["frame"] == 3 and frame["robots"]["1.1"]["behaviour"]["option_path"]


def test_view_and_dashboard_print_their_url_first_without_a_match(serve):
    view = serve("view", "--match", "nomatch", "--players", "1v1")
    assert view.endswith("/view")
    assert b"meshcat" in urllib.request.urlopen(view).read().lower()
    dashboard = serve("dashboard", "--match", "nomatch", "--players", "1v1")
    state = get_json(dashboard + "api/state")
    assert state["t"] is None and state["score"] is None  # nothing published: absent
    meta = get_json(dashboard + "api/meta")
    assert meta["robots"] == ["1.1", "2.1"] and "SetChannel" in meta["controls"]


def test_port_option_is_used(serve, tmp_path):
    port = free_loopback_port()
    log = write_behaviour_log(tmp_path / "b.mcap")
    url = serve("replay", str(log), "--port", str(port), "--url-file", str(tmp_path / "url.txt"))
    assert url == f"http://127.0.0.1:{port}/"
    assert (tmp_path / "url.txt").read_text().strip() == url


def test_add_commands_keeps_an_existing_view_command():
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest="command")
    sub.add_parser("view")

    def options(p):
        p.add_argument("--match", dest="match_id")

    def connection(p):
        p.add_argument("--connect")
        p.add_argument("--listen")

    add_commands(sub, options, connection)
    args = parser.parse_args(["replay", "x.mcap", "--port", "8123", "--meshcat"])
    assert args.port == 8123 and args.meshcat and args.log == Path("x.mcap")
    assert parser.parse_args(["dashboard", "--port", "9000"]).port == 9000
