"""Fixture for multi-process scenario tests: ``match = start_match("2v2", ...)``."""

import pytest

from match_runtime.scenario import ScenarioMatch


@pytest.fixture
def start_match(tmp_path):
    started: list[ScenarioMatch] = []

    def start(players: str = "1v1", **options) -> ScenarioMatch:
        match = ScenarioMatch(tmp_path / f"match{len(started)}", players, **options)
        started.append(match)
        return match

    yield start
    for match in started:
        match.close()
