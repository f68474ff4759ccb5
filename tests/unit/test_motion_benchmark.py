"""Motion cycle benchmark: runs and reports its figures (no timing asserts)."""

from __future__ import annotations

import json

from robot_agent.motion_engine import benchmark


def test_benchmark_reports_the_motion_cycle_cost(capsys):
    result = benchmark.measure_motion_cycle(repeats=1)
    assert set(result) == {"motion_cycle_ms", "median_ms", "p99_ms", "max_ms", "ticks"}
    assert result["ticks"] == sum(round(s / 0.01) for s, *_ in benchmark.PATTERN)
    assert 0.0 < result["median_ms"] <= result["max_ms"]
    assert benchmark.main(["1"]) == 0
    assert "motion_cycle_ms" in json.loads(capsys.readouterr().out)
