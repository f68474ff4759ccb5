"""MCAP recorder and digest: content hashed, wall-clock channels and match id ignored."""

from mcap.reader import make_reader

from match_runtime import messages as m
from match_runtime.recorder import MatchRecorder, log_digest, read_messages


def write(path, match_id, wall_rtf, payload_x=1.0):
    recorder = MatchRecorder(path, match_id)
    recorder.record(f"spl/{match_id}/world/control", 0, m.PlaceBall(payload_x, 2.0))
    recorder.record(f"spl/{match_id}/world/status", 10,
                    m.MatchStatus(10, 0.5, wall_rtf, (0, 0), "playing", [], False, ""), wall_clock=True)
    recorder.flush()
    recorder.close()


def test_log_opens_with_the_mcap_reader_and_keeps_sim_stamps(tmp_path):
    path = tmp_path / "a.mcap"
    write(path, "m1", 3.0)
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary.statistics.message_count == 2
    messages = read_messages(path)
    assert messages[0][0] == "world/control" and messages[0][1] == 0 and messages[0][2]["x_mm"] == 1.0
    assert messages[1][1] == 10


def test_digest_ignores_wall_clock_and_match_id_but_not_content(tmp_path):
    write(tmp_path / "a.mcap", "m1", 3.0)
    write(tmp_path / "b.mcap", "m2", 7.5)
    write(tmp_path / "c.mcap", "m1", 3.0, payload_x=1.5)
    assert log_digest(tmp_path / "a.mcap") == log_digest(tmp_path / "b.mcap")
    assert log_digest(tmp_path / "a.mcap") != log_digest(tmp_path / "c.mcap")


def test_log_cut_short_by_a_crash_is_readable_up_to_the_last_flush(tmp_path):
    import shutil

    recorder = MatchRecorder(tmp_path / "live.mcap", "m1")
    for tick in range(10):
        recorder.record("spl/m1/world/control", tick * 10, m.PlaceBall(float(tick), 0.0))
    recorder.flush()
    recorder.record("spl/m1/world/control", 100, m.PlaceBall(10.0, 0.0))
    shutil.copy(tmp_path / "live.mcap", tmp_path / "crashed.mcap")  # no footer, last chunk unwritten
    assert [data["x_mm"] for _t, _s, data in read_messages(tmp_path / "crashed.mcap")] == list(range(10))
