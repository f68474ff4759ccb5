"""Channel-model benchmark: how closely the simulated network meets its parameters.

Pure (no processes, no wall clock in the result): one sender broadcasts
``messages_per_link`` messages, one every 100 ms of sim time, to three teammates over
links configured for one effect each, and the deliveries are measured at the receivers
exactly as the world would hand them over (``ChannelModel.send`` / ``due`` per 10 ms tick):

* ``1.1->1.2``: Bernoulli loss 0.3 -> ``bernoulli_loss_error_pp`` = |measured - 0.3| x 100;
* ``1.1->1.3``: Gilbert-Elliott p_gb 0.1, p_bg 0.3, loss 0 (good) / 1 (bad) -> mean length
  of runs of consecutive lost messages against the analytic 1 / p_bg,
  ``burst_mean_length_error_pct``;
* ``1.1->1.4``: delay 200 ms, normal jitter 50 ms -> ``delay_mean_error_pct`` (and the
  spread, ``delay_std_error_pct``).

``spl bench teamcomm --json PATH`` writes the returned dict.
"""

from __future__ import annotations

import math
from typing import Any

from world_sim.channel import ChannelConfig, ChannelModel, LinkOverride, LinkParams, link_name

SEND_INTERVAL_MS = 100
TICK_MS = 10
SENDER = (1, 1)
BERNOULLI = ((1, 2), LinkOverride(loss=0.3))
BURST = ((1, 3), LinkOverride(burst_p_gb=0.1, burst_p_bg=0.3, burst_loss_good=0.0, burst_loss_bad=1.0))
DELAY = ((1, 4), LinkOverride(delay_ms=200.0, jitter_ms=50.0, jitter_distribution="normal"))


def loss_runs(lost: list[bool]) -> list[int]:
    """Lengths of the runs of consecutive lost messages."""
    runs, current = [], 0
    for flag in lost:
        if flag:
            current += 1
        elif current:
            runs.append(current)
            current = 0
    if current:
        runs.append(current)
    return runs


def measure(model: ChannelModel, sender: tuple[int, int], receivers: list[tuple[int, int]],
            messages: int) -> dict[tuple[int, int], dict[str, Any]]:
    """Send ``messages`` broadcasts and collect, per receiver, which arrived and their delays."""
    arrived: dict[tuple[int, int], dict[int, int]] = {r: {} for r in receivers}  # seq -> delay

    def collect(now_ms: int) -> None:
        for receiver, deliveries in model.due(now_ms).items():
            for delivery in deliveries:
                seq = int.from_bytes(delivery.payload, "little")
                arrived[receiver].setdefault(seq, delivery.arrival_ms - delivery.sent_ms)

    now = 0
    for seq in range(messages):
        sent_ms = seq * SEND_INTERVAL_MS
        while now < sent_ms:
            now += TICK_MS
            collect(now)
        model.send(sender, receivers, sent_ms, TICK_MS, seq.to_bytes(4, "little"))
    collect(messages * SEND_INTERVAL_MS + 3_600_000)
    out = {}
    for receiver in receivers:
        delays = list(arrived[receiver].values())
        lost = [seq not in arrived[receiver] for seq in range(messages)]
        out[receiver] = {"lost": lost, "delays": delays}
    return out


def _mean_std(values: list[float]) -> tuple[float, float]:
    n = len(values)
    mean = sum(values) / n
    return mean, math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))


def run_teamcomm_benchmark(messages_per_link: int = 10_000, seed: int = 1) -> dict[str, Any]:
    config = ChannelConfig(defaults=LinkParams(), links={
        link_name((SENDER, receiver)): override for receiver, override in (BERNOULLI, BURST, DELAY)})
    model = ChannelModel(seed, config=config)
    receivers = [BERNOULLI[0], BURST[0], DELAY[0]]
    result = measure(model, SENDER, receivers, messages_per_link)

    loss_configured = BERNOULLI[1].loss
    loss_measured = sum(result[BERNOULLI[0]]["lost"]) / messages_per_link
    runs = loss_runs(result[BURST[0]]["lost"])
    burst_analytic = 1.0 / BURST[1].burst_p_bg
    burst_measured = sum(runs) / len(runs) if runs else 0.0
    burst_params = config.params_for((SENDER, BURST[0]))
    burst_loss_measured = sum(result[BURST[0]]["lost"]) / messages_per_link
    delay_mean, delay_std = _mean_std(result[DELAY[0]]["delays"])
    delay_configured, jitter_configured = DELAY[1].delay_ms, DELAY[1].jitter_ms
    return {
        "messages_per_link": messages_per_link,
        "seed": seed,
        "bernoulli_loss_error_pp": abs(loss_measured - loss_configured) * 100.0,
        "burst_mean_length_error_pct": abs(burst_measured - burst_analytic) / burst_analytic * 100.0,
        "delay_mean_error_pct": abs(delay_mean - delay_configured) / delay_configured * 100.0,
        "delay_std_error_pct": abs(delay_std - jitter_configured) / jitter_configured * 100.0,
        "burst_loss_rate_error_pp": abs(burst_loss_measured - burst_params.stationary_loss) * 100.0,
        "links": {
            link_name((SENDER, BERNOULLI[0])): {
                "configured_loss": loss_configured, "measured_loss": loss_measured},
            link_name((SENDER, BURST[0])): {
                "p_gb": BURST[1].burst_p_gb, "p_bg": BURST[1].burst_p_bg,
                "analytic_mean_burst_length": burst_analytic, "measured_mean_burst_length": burst_measured,
                "bursts": len(runs), "analytic_loss": burst_params.stationary_loss,
                "measured_loss": burst_loss_measured},
            link_name((SENDER, DELAY[0])): {
                "configured_delay_ms": delay_configured, "configured_jitter_ms": jitter_configured,
                "measured_delay_mean_ms": delay_mean, "measured_delay_std_ms": delay_std},
        },
        "stats": model.summary(),
    }
