"""Rule profiles (game_controller.profile): built-in files, strict loading, match-config values."""

from __future__ import annotations

import json

import pytest

from game_controller.profile import (
    BUILTIN_PROFILES, PENALTY_NAMES, ProfileError, load_profile, resolve,
)
from game_controller.rules import GameControllerRules
from match_runtime.config import MatchConfig


def test_builtin_profiles_load():
    for name in BUILTIN_PROFILES:
        profile = load_profile(name)
        assert profile.name
    cup, shield = load_profile("champions_cup"), load_profile("challenge_shield")
    assert cup.players_per_team == 7 and shield.players_per_team == 5
    assert cup.half_s == 600 and cup.half_time_break_s == 600 and cup.timeout_s == 300
    assert cup.referee_timeout_s == 600 and cup.timeouts_per_team == 1
    assert cup.messages_per_team == 1200 and cup.messages_per_team_per_extra_minute == 60
    assert cup.max_message_bytes == 128 and cup.mercy_rule_score_difference == 10
    assert cup.delay_after_goal_s == 15 and cup.delay_after_playing_s == 15
    assert cup.delay_after_ready_s == 45 and shield.delay_after_ready_s == 35
    assert cup.penalty_duration_increment_s == 10
    assert cup.set_plays.kick_off.duration_s == 10 and cup.set_plays.kick_off.ready_s == 45
    for kind in ("kick_in", "goal_kick", "corner_kick", "pushing_free_kick"):
        assert cup.set_play(kind).duration_s == 30 and cup.set_play(kind).ready_s == 0
    assert cup.set_plays.penalty_kick.duration_s == 30 and cup.set_plays.penalty_kick.ready_s == 30
    assert cup.penalty("illegal_motion_in_set").duration_s == 15
    assert cup.penalty("illegal_position_in_set").duration_s == 15
    assert not cup.penalty("illegal_position_in_set").incremental
    assert shield.penalty("illegal_motion_in_standby").duration_s == 35
    incremental = {name for name in PENALTY_NAMES if cup.penalty(name).incremental}
    assert incremental == {"illegal_ball_contact", "player_pushing", "illegal_position",
                           "leaving_the_field", "player_stance"}


def test_unknown_key_names_key_and_file(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"extends": "custom", "name": "x", "half_secs": 5}))
    with pytest.raises(ProfileError) as error:
        load_profile(path)
    assert "half_secs" in str(error.value) and str(path) in str(error.value)
    path.write_text(json.dumps({"extends": "custom", "name": "x", "referee": {"whistle": 1}}))
    with pytest.raises(ProfileError) as error:
        load_profile(path)
    assert "whistle" in str(error.value) and "referee" in str(error.value) and str(path) in str(error.value)


def test_missing_key_wrong_type_bad_json_missing_file(tmp_path):
    path = tmp_path / "p.json"
    path.write_text(json.dumps({"name": "x"}))  # no extends: every key is needed
    with pytest.raises(ProfileError, match="players_per_team|missing"):
        load_profile(path)
    path.write_text(json.dumps({"extends": "custom", "name": "x", "half_s": "long"}))
    with pytest.raises(ProfileError, match="half_s"):
        load_profile(path)
    path.write_text("{not json")
    with pytest.raises(ProfileError, match="JSON"):
        load_profile(path)
    with pytest.raises(ProfileError, match="nothing.json"):
        load_profile(tmp_path / "nothing.json")
    path.write_text(json.dumps({"extends": "custom", "name": "x", "referee": {"kick_off_team": 3}}))
    with pytest.raises(ProfileError, match="kick_off_team"):
        load_profile(path)
    path.write_text(json.dumps({"extends": "custom", "name": "x", "timeout_s": -1}))
    with pytest.raises(ProfileError, match="timeout_s"):
        load_profile(path)


def test_extends_merges_nested_objects(tmp_path):
    base = tmp_path / "base.json"
    base.write_text(json.dumps({"extends": "champions_cup", "name": "base",
                                "penalties": {"player_pushing": {"duration_s": 30, "incremental": False}}}))
    child = tmp_path / "child.json"
    child.write_text(json.dumps({"extends": "base.json", "name": "child", "referee": {"fallen_s": 7}}))
    profile = load_profile(child)
    assert profile.penalty("player_pushing").duration_s == 30
    assert profile.penalty("leaving_the_field").duration_s == 45
    assert profile.referee.fallen_s == 7 and profile.referee.game_stuck_s == 30
    loop = tmp_path / "loop.json"
    loop.write_text(json.dumps({"extends": "loop.json", "name": "loop"}))
    with pytest.raises(ProfileError, match="loops"):
        load_profile(loop)


def test_custom_profile_takes_null_values_from_the_match_config():
    config = MatchConfig(duration_s=42.0, ready_s=3.0, set_s=1.5, players=(2, 4))
    times = resolve(load_profile("custom"), config)
    assert (times.players_per_team, times.half_ms, times.kick_off_ready_ms, times.set_ms) == \
        (4, 42_000, 3_000, 1_500)
    cup = resolve(load_profile("champions_cup"), config)
    assert (cup.players_per_team, cup.half_ms, cup.kick_off_ready_ms, cup.set_ms) == (7, 600_000, 45_000, 5_000)


def test_team_larger_than_the_profile_allows():
    with pytest.raises(ProfileError, match="allows 5"):
        GameControllerRules(MatchConfig(players=(7, 5)), profile="challenge_shield")


def test_rules_default_to_the_custom_profile_or_the_config_rules_name():
    assert GameControllerRules(MatchConfig()).profile.name.startswith("Custom")
    assert GameControllerRules(MatchConfig(), profile="champions_cup").profile.name == "Champions Cup"
