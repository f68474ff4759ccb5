"""The channel benchmark (teamcomm.bench): the numbers `spl bench teamcomm` reports."""

from __future__ import annotations

import json

from teamcomm.bench import loss_runs, run_teamcomm_benchmark


def test_loss_runs():
    assert loss_runs([]) == [] and loss_runs([False, False]) == []
    assert loss_runs([True, True, False, True, False, False, True, True, True]) == [2, 1, 3]


def test_benchmark_meets_the_acceptance_bounds():
    result = run_teamcomm_benchmark()
    json.dumps(result)  # written as JSON by the CLI
    assert result["messages_per_link"] == 10_000
    assert 0 <= result["bernoulli_loss_error_pp"] < 2.0
    assert 0 <= result["burst_mean_length_error_pct"] < 10.0
    assert 0 <= result["delay_mean_error_pct"] < 10.0
    assert result["delay_std_error_pct"] < 10.0 and result["burst_loss_rate_error_pp"] < 2.0
    links = result["links"]
    assert links["1.1->1.3"]["bursts"] > 500
    stats = result["stats"]["1"]["links"]
    assert all(stats[name]["sent"] == 10_000 for name in ("1.1->1.2", "1.1->1.3", "1.1->1.4"))


def test_benchmark_is_deterministic_and_scales():
    small = run_teamcomm_benchmark(messages_per_link=500, seed=3)
    assert small == run_teamcomm_benchmark(messages_per_link=500, seed=3)
    assert small["messages_per_link"] == 500
    assert small != run_teamcomm_benchmark(messages_per_link=500, seed=4)
