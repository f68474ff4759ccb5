"""The replay's index of a log: frames synchronized by sim time, behaviour keys, HTTP API."""

import json
import sys
import urllib.request
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from replay_logs import behaviour_at, write_behaviour_log  # noqa: E402

from dashboards.replay import ReplayLog, ReplayServer  # noqa: E402
from match_runtime.recorder import read_messages  # noqa: E402


@pytest.fixture
def behaviour_log(tmp_path):
    return write_behaviour_log(tmp_path / "behaviour.mcap")


def test_frames_hold_the_newest_message_of_each_key(behaviour_log):
    log = ReplayLog(behaviour_log).load()
    assert log.error is None and len(log) == 60
    assert log.behaviour_topics() == ["behaviour"]
    truths = [d for topic, _t, d in read_messages(behaviour_log, "world/ground_truth")]
    for index in (0, 10, 11, 37, 55):
        frame = log.frame(index)
        assert frame["t"] == index * 10 and frame["tick"] == index
        for team, player, pose, *_ in truths[index]["robots"]:
            assert frame["robots"][f"{team}.{player}"]["truth"]["pose"] == pose
        belief_tick = index - index % 3
        robot = frame["robots"]["1.1"]
        assert robot["belief_t"] == belief_tick * 10
        assert robot["behaviour_t"] == belief_tick * 10
        logged = behaviour_at(belief_tick)
        assert robot["behaviour"]["option_path"] == [o.name for o in logged.options]
        assert robot["behaviour"]["inputs"] == logged.inputs
        assert frame["robots"]["2.1"]["behaviour"] is None  # robot 2.1 logs none: absent
        timings = frame["robots"]["2.1"]["extra"].get("timings")  # shown as it is, not as behaviour
        assert (timings["message"]["end_ms"] if timings else None) == (490 if index >= 50 else None)
    with pytest.raises(IndexError):
        log.frame(60)


def test_replay_api_serves_meta_frames_and_cursor(behaviour_log):
    server = ReplayServer(behaviour_log, meshcat=True)
    server.start()
    try:
        assert server.log.ready.wait(10)
        meta = json.load(urllib.request.urlopen(server.url + "api/meta"))
        assert meta["frames"] == 60 and meta["robots"] == ["1.1", "2.1"] and not meta["loading"]
        assert meta["times"][:3] == [0, 10, 20] and meta["behaviour_topics"] == ["behaviour"]
        chunk = json.load(urllib.request.urlopen(server.url + "api/frames?start=50&count=100"))
        assert chunk["start"] == 50 and [f["frame"] for f in chunk["frames"]] == list(range(50, 60))
        request = urllib.request.Request(server.url + "api/cursor", data=b'{"frame": 12}',
                                         headers={"Content-Type": "application/json"})
        assert json.load(urllib.request.urlopen(request)) == {"ok": True, "frame": 12}
        page = urllib.request.urlopen(server.url).read().decode()
        assert "spl replay" in page
        with pytest.raises(urllib.error.HTTPError) as error:
            urllib.request.urlopen(server.url + "api/frame?i=999")
        assert error.value.code == 404
    finally:
        server.stop()
        server.close()


def test_a_log_cut_short_still_replays(behaviour_log, tmp_path):
    data = behaviour_log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    log = ReplayLog(cut).load()
    assert log.error is None or "ground_truth" in log.error
