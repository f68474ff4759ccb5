"""Key space and match configuration."""

import pytest

from match_runtime.config import ConfigError, MatchConfig, load_config, parse_players, save_config
from match_runtime.keys import KeySpace, parse_robot_key


def test_every_key_carries_the_match_id():
    keys = KeySpace("m42")
    names = [keys.robot_sensors(1, 2), keys.robot_answer(1, 2), keys.robot_hello(1, 2), keys.gc_input,
             keys.gc_answer, keys.gc_hello, keys.ground_truth, keys.match_status, keys.world_control,
             keys.robot_answer_any, keys.robot_hello_any]
    assert all(name.startswith("spl/m42/") for name in names)
    assert keys.relative(keys.robot_answer(1, 2)) == "robot/1/2/answer"
    assert parse_robot_key("robot/1/2/answer") == (1, 2, "answer")
    assert parse_robot_key("gc/answer") is None


@pytest.mark.parametrize("bad", ["", "a/b", "x*", "$id", "a b"])
def test_match_ids_that_break_keys_are_rejected(bad):
    with pytest.raises(ValueError):
        KeySpace(bad)


def test_players_parse_and_limits():
    assert parse_players("5v5") == (5, 5)
    assert parse_players("1V7") == (1, 7)
    with pytest.raises(ConfigError):
        parse_players("5-5")
    with pytest.raises(ConfigError, match="players"):
        MatchConfig(players=(8, 1))
    assert MatchConfig(players=(2, 1)).robots() == [(1, 1), (1, 2), (2, 1)]


def test_config_file_round_trip_and_unknown_key_named(tmp_path):
    path = tmp_path / "match.json"
    config = MatchConfig(match_id="x", players=(2, 2), seed=9)
    save_config(config, path)
    assert load_config(path) == config
    path.write_text('{"match_id": "x", "plaers": [2, 2]}')
    with pytest.raises(ConfigError) as error:
        load_config(path)
    assert "plaers" in str(error.value) and str(path) in str(error.value)
    path.write_text('{"mode": "fast"}')
    with pytest.raises(ConfigError, match="mode"):
        load_config(path)


def test_tick_count_from_duration():
    assert MatchConfig(duration_s=20).total_ticks == 2000
