"""Team-message channel model (world_sim.channel): delivery time, loss, bursts, delay and
jitter, duplication, reordering, links down, overrides, live changes, statistics,
determinism. The statistical tests are seeded (so they are exact) and use 10,000
messages per link, with tolerances of several standard errors."""

from __future__ import annotations

import json
import math

import msgspec
import pytest

from world_sim.channel import (
    DELAY_BIN_EDGES_MS,
    ChannelChange,
    ChannelConfig,
    ChannelConfigError,
    ChannelModel,
    LinkOverride,
    LinkParams,
    load_channel_config,
    parse_burst_option,
    parse_channel_config,
    parse_link,
)

N = 10_000
TICK = 10
A, B, C, D = (1, 1), (1, 2), (1, 3), (1, 4)


def deliveries(model: ChannelModel, until_ms: int, start_ms: int = 0):
    out = []
    for now in range(start_ms, until_ms + 1, TICK):
        for receiver, items in model.due(now).items():
            out += [(now, receiver, d.sent_ms, d.arrival_ms, d.payload) for d in items]
    return out


def broadcast(model: ChannelModel, messages: int, sender=A, receivers=(B,), interval_ms=100,
              start_ms=0):
    """Send ``messages`` broadcasts (payload: sequence number) and tick the channel along;
    returns {receiver: [(seq, delay_ms, arrival tick)]} in arrival order."""
    got: dict = {r: [] for r in receivers}
    now = start_ms

    def collect(at: int) -> None:
        for receiver, items in model.due(at).items():
            got[receiver] += [(int.from_bytes(d.payload, "little"), d.arrival_ms - d.sent_ms, at)
                              for d in items]
    for seq in range(messages):
        sent = start_ms + seq * interval_ms
        while now < sent:
            now += TICK
            collect(now)
        model.send(sender, list(receivers), sent, TICK, seq.to_bytes(4, "little"))
    for _ in range(1000):
        now += TICK
        collect(now)
    return got


def lost_flags(got, messages: int) -> list[bool]:
    arrived = {seq for seq, _delay, _at in got}
    return [seq not in arrived for seq in range(messages)]


def runs(flags: list[bool], value: bool = True) -> list[int]:
    out, current = [], 0
    for flag in flags + [not value]:
        if flag == value:
            current += 1
        elif current:
            out.append(current)
            current = 0
    return out


def mean_std(values):
    n = len(values)
    mean = sum(values) / n
    return mean, math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))


# --------------------------------------------------------------------------- delivery time
def test_message_arrives_after_delay_never_in_the_sender_tick():
    model = ChannelModel(1, LinkParams(delay_ms=0))
    model.send((1, 1), [(1, 2)], 100, 10, b"a")
    assert model.due(100) == {}
    got = model.due(110)[(1, 2)][0]
    assert (got.arrival_ms, got.payload, got.sender_team, got.sender_player) == (110, b"a", 1, 1)
    model = ChannelModel(1, LinkParams(delay_ms=45))
    model.send((1, 1), [(1, 2)], 100, 10, b"b")
    assert model.due(140) == {} and model.due(150)[(1, 2)][0].arrival_ms == 145


def test_jitter_never_delivers_in_the_sender_tick():
    model = ChannelModel(2, LinkParams(delay_ms=5, jitter_ms=20))
    got = broadcast(model, 2000)[B]
    assert min(delay for _s, delay, _at in got) == TICK
    assert all(at >= seq * 100 + TICK for seq, _d, at in got)


# --------------------------------------------------------------------------- loss
@pytest.mark.parametrize("loss", [0.05, 0.3, 0.5, 0.9])
def test_bernoulli_loss_within_2_pp(loss):
    model = ChannelModel(3, LinkParams(loss=loss))
    got = broadcast(model, N)
    measured = sum(lost_flags(got[B], N)) / N
    assert abs(measured - loss) < 0.02
    stats = model.link_stats[(A, B)]
    assert stats.sent == N and stats.lost + stats.delivered == N and stats.in_flight == 0
    assert model.stats[1].lost == stats.lost == round(measured * N)


def test_loss_extremes():
    for loss, arrived in ((0.0, 500), (1.0, 0)):
        model = ChannelModel(3, LinkParams(loss=loss))
        assert len(broadcast(model, 500)[B]) == arrived


@pytest.mark.parametrize("p_gb,p_bg", [(0.1, 0.3), (0.02, 0.5), (0.05, 0.1)])
def test_gilbert_elliott_burst_lengths_match(p_gb, p_bg):
    model = ChannelModel(5, LinkParams(burst_p_gb=p_gb, burst_p_bg=p_bg))
    flags = lost_flags(broadcast(model, N)[B], N)
    bursts, gaps = runs(flags, True), runs(flags, False)
    assert abs(sum(bursts) / len(bursts) - 1 / p_bg) / (1 / p_bg) < 0.10  # mean burst length
    assert abs(sum(gaps) / len(gaps) - 1 / p_gb) / (1 / p_gb) < 0.15  # mean gap length
    # geometric: the share of bursts of length 1 is p_bg
    assert abs(sum(1 for b in bursts if b == 1) / len(bursts) - p_bg) < 0.06
    expected = LinkParams(burst_p_gb=p_gb, burst_p_bg=p_bg).stationary_loss
    assert expected == pytest.approx(p_gb / (p_gb + p_bg))
    assert abs(sum(flags) / N - expected) < 0.02


def test_gilbert_elliott_partial_loss_in_each_state_and_with_bernoulli():
    params = LinkParams(burst_p_gb=0.1, burst_p_bg=0.3, burst_loss_good=0.05, burst_loss_bad=0.6,
                        loss=0.1)
    assert params.stationary_loss == pytest.approx(1 - (1 - (0.75 * 0.05 + 0.25 * 0.6)) * 0.9)
    model = ChannelModel(6, params)
    assert abs(sum(lost_flags(broadcast(model, N)[B], N)) / N - params.stationary_loss) < 0.02


# --------------------------------------------------------------------------- delay
@pytest.mark.parametrize("distribution", ["normal", "uniform"])
def test_delay_mean_and_spread_within_10_percent(distribution):
    model = ChannelModel(7, LinkParams(delay_ms=200, jitter_ms=50, jitter_distribution=distribution))
    delays = [delay for _s, delay, _at in broadcast(model, N)[B]]
    mean, std = mean_std(delays)
    assert abs(mean - 200) / 200 < 0.10 and abs(std - 50) / 50 < 0.10
    assert abs(mean - 200) < 2.0 and abs(std - 50) < 2.5  # in fact much closer
    stats = model.link_stats[(A, B)]
    assert stats.delay_mean_ms == pytest.approx(mean) and stats.delay_std_ms == pytest.approx(std)
    if distribution == "uniform":
        half = 50 * math.sqrt(3)
        assert 200 - half - 1 <= min(delays) and max(delays) <= 200 + half + 1


def test_fixed_delay_without_jitter_is_exact():
    model = ChannelModel(7, LinkParams(delay_ms=120))
    assert {delay for _s, delay, _at in broadcast(model, 300)[B]} == {120}


def test_delay_histogram_has_fixed_bins():
    model = ChannelModel(8, LinkParams(delay_ms=200, jitter_ms=50))
    broadcast(model, 2000)
    summary = model.summary()["1"]["links"]["1.1->1.2"]
    histogram = summary["delay_histogram"]
    assert histogram["edges_ms"] == list(DELAY_BIN_EDGES_MS)
    assert len(histogram["counts"]) == len(DELAY_BIN_EDGES_MS) + 1
    assert sum(histogram["counts"]) == summary["delivered"] == 2000
    edges = [0] + list(DELAY_BIN_EDGES_MS)
    peak = edges[histogram["counts"].index(max(histogram["counts"]))]
    assert 150 <= peak <= 200  # the bin holding the mode [150, 200) or [200, 250)


# --------------------------------------------------------------------------- reordering, duplication
def test_jitter_reorders_messages():
    model = ChannelModel(9, LinkParams(delay_ms=300, jitter_ms=100))
    got = broadcast(model, 2000, interval_ms=50)[B]
    order = [seq for seq, _d, _at in got]
    assert order != sorted(order)
    assert model.link_stats[(A, B)].reordered > 100


def test_explicit_reordering():
    model = ChannelModel(9, LinkParams(delay_ms=50, reorder=0.2, reorder_delay_ms=300))
    got = broadcast(model, N)[B]
    held = [seq for seq, delay, _at in got if delay == 350]
    assert abs(len(held) / N - 0.2) < 0.02
    assert {delay for _s, delay, _at in got} == {50, 350}
    # a held message is overtaken unless the next two are held too
    assert 0.9 * len(held) <= model.link_stats[(A, B)].reordered <= len(held)
    plain = ChannelModel(9, LinkParams(delay_ms=50))
    broadcast(plain, 500)
    assert plain.link_stats[(A, B)].reordered == 0


def test_duplication():
    model = ChannelModel(10, LinkParams(duplicate=0.25, delay_ms=40, jitter_ms=10, loss=0.2))
    got = broadcast(model, N)[B]
    stats = model.link_stats[(A, B)]
    counts: dict[int, int] = {}
    for seq, _d, _at in got:
        counts[seq] = counts.get(seq, 0) + 1
    assert set(counts.values()) <= {1, 2}
    twice = sum(1 for c in counts.values() if c == 2)
    assert stats.duplicated == twice and stats.delivered == len(counts)
    assert abs(twice / len(counts) - 0.25) < 0.02
    assert stats.sent == stats.delivered + stats.lost == N
    assert stats.arrivals == len(got)


# --------------------------------------------------------------------------- links down, overrides
def test_link_down_loses_everything_on_that_link_only():
    config = ChannelConfig(links={"1.1->1.3": LinkOverride(down=True)})
    model = ChannelModel(11, config=config)
    got = broadcast(model, 300, receivers=(B, C, D))
    assert len(got[B]) == len(got[D]) == 300 and got[C] == []
    assert model.link_stats[(A, C)].lost == 300
    assert model.params_for(A, C).stationary_loss == 1.0


def test_defaults_team_and_link_overrides():
    config = parse_channel_config(json.dumps({
        "defaults": {"loss": 0.1, "delay_ms": 30},
        "teams": {"2": {"loss": 0.4, "jitter_ms": 5}},
        "links": {"2.1->2.3": {"down": True}, "1.2->1.1": {"delay_ms": 80}},
    }))
    model = ChannelModel(12, config=config)
    assert model.params_for((1, 1), (1, 2)) == LinkParams(loss=0.1, delay_ms=30)
    assert model.params_for((1, 2), (1, 1)) == LinkParams(loss=0.1, delay_ms=80)
    assert model.params_for((2, 1), (2, 2)) == LinkParams(loss=0.4, delay_ms=30, jitter_ms=5)
    assert model.params_for((2, 1), (2, 3)) == LinkParams(loss=0.4, delay_ms=30, jitter_ms=5, down=True)
    assert model.params_for((2, 3), (2, 1)).down is False  # a link has a direction


def test_config_file_is_strict(tmp_path):
    path = tmp_path / "channel.json"
    path.write_text(json.dumps({"defaults": {"loss": 0.2}, "teams": {"1": {"delay_ms": 10}}}))
    assert load_channel_config(path).teams[1].delay_ms == 10
    cases = [
        ({"defaults": {"los": 0.2}}, "unknown field `los`"),
        ({"teams": {"1": {"jitter": 5}}}, "teams.1: Object contains unknown field `jitter`"),
        ({"links": {"1.2->1.3": {"dup": 0.1}}}, "links.1.2->1.3: Object contains unknown field `dup`"),
        ({"channel": {}}, "unknown field `channel`"),
        ({"teams": {"3": {}}}, "teams: key '3'"),
        ({"links": {"1.2->2.3": {}}}, "one team"),
        ({"links": {"1.2-1.3": {}}}, "expected SENDER->RECEIVER"),
        ({"links": {"1.8->1.3": {}}}, "does not exist"),
        ({"defaults": {"loss": 1.5}}, "loss: 1.5 is not a probability"),
        ({"defaults": {"delay_ms": -1}}, "delay_ms"),
        ({"defaults": {"jitter_distribution": "pareto"}}, "jitter_distribution"),
        ({"defaults": {"down": "yes"}}, "down"),
        ({"teams": {"1": {"burst_p_bg": 2}}}, "burst_p_bg"),
    ]
    for content, message in cases:
        path.write_text(json.dumps(content))
        with pytest.raises(ChannelConfigError) as error:
            load_channel_config(path)
        assert str(path) in str(error.value) and message in str(error.value), str(error.value)
    path.write_text("{not json")
    with pytest.raises(ChannelConfigError, match="not valid JSON"):
        load_channel_config(path)
    with pytest.raises(ChannelConfigError, match="No such file"):
        load_channel_config(tmp_path / "missing.json")


def test_values_are_checked_when_built_in_code():
    for bad in ({"loss": -0.1}, {"duplicate": 2}, {"jitter_ms": math.inf}, {"delay_ms": math.nan},
                {"jitter_distribution": "pareto"}, {"loss": True}):
        with pytest.raises(ChannelConfigError):
            LinkParams(**bad)
        with pytest.raises(ChannelConfigError):
            ChannelChange(**bad)
    for bad in ({"team": 3}, {"team": True}, {"link": "1.1->2.2"}, {"team": 1, "link": "1.1->1.2"},
                {"link": "1.1->1.1"}):
        with pytest.raises(ChannelConfigError):
            ChannelChange(**bad)
    with pytest.raises(ChannelConfigError):
        ChannelConfig(teams={3: LinkOverride()})
    assert parse_link("2.3->2.7") == ((2, 3), (2, 7))


# --------------------------------------------------------------------------- live changes
def test_live_change_takes_effect_at_once():
    model = ChannelModel(13, LinkParams())
    for i in range(100):
        model.send(A, [B], i * 10, TICK, b"x")
    model.apply(ChannelChange(loss=1.0), now_ms=1000)
    for i in range(100, 200):
        model.send(A, [B], i * 10, TICK, b"y")
    got = deliveries(model, 3000)
    assert [p for *_rest, p in got] == [b"x"] * 100  # everything sent after the change is lost
    assert model.link_stats[(A, B)].lost == 100
    assert model.changes == [(1000, ChannelChange(loss=1.0))]


def test_live_loss_change_measured_within_one_second():
    """One message per tick to three mates; the loss measured over the first sim second
    after the change (100 ticks, 300 transmissions) is the new one."""
    model = ChannelModel(14, LinkParams(loss=0.0))

    def lost() -> int:
        return sum(model.link_stats[(A, r)].lost for r in (B, C, D))
    for tick in range(300):
        if tick == 100:
            assert lost() == 0
            model.apply(ChannelChange(loss=0.5), now_ms=tick * TICK)
        model.send(A, [B, C, D], tick * TICK, TICK, tick.to_bytes(2, "little"))
        if tick == 199:
            assert lost() / 300 == pytest.approx(0.5, abs=0.1)
    assert lost() / 600 == pytest.approx(0.5, abs=0.07)


def test_live_change_scopes_and_reset():
    config = ChannelConfig(defaults=LinkParams(delay_ms=20), teams={2: LinkOverride(loss=0.3)})
    model = ChannelModel(15, config=config)
    model.apply(ChannelChange(loss=0.5, team=1))
    assert model.params_for(A, B).loss == 0.5 and model.params_for((2, 1), (2, 2)).loss == 0.3
    model.apply(ChannelChange(delay_ms=200, jitter_ms=50, link="1.1->1.2"))
    assert model.params_for(A, B) == LinkParams(loss=0.5, delay_ms=200, jitter_ms=50)
    assert model.params_for(B, A) == LinkParams(loss=0.5, delay_ms=20)
    model.apply(ChannelChange(**parse_burst_option("0.1,0.3")))
    assert (model.params_for((2, 1), (2, 2)).burst_p_gb, model.params_for(A, B).burst_p_bg) == (0.1, 0.3)
    model.apply(ChannelChange(down=True, link="2.2->2.1"))
    assert model.params_for((2, 2), (2, 1)).down and not model.params_for((2, 1), (2, 2)).down
    model.apply(ChannelChange(loss=0.0))  # every link: later changes win over the config too
    assert model.params_for((2, 1), (2, 2)).loss == 0.0 and model.params_for(A, B).loss == 0.0
    model.apply(ChannelChange(reset=True, team=1))  # team 1 back to the match config
    assert model.params_for(A, B) == LinkParams(delay_ms=20)
    assert model.params_for((2, 1), (2, 2)).loss == 0.0
    model.apply(ChannelChange(reset=True))
    assert model.params_for((2, 1), (2, 2)) == LinkParams(loss=0.3, delay_ms=20)
    assert not model.params_for((2, 2), (2, 1)).down
    assert ChannelChange(loss=0.5, team=1).describe() == "team 1: loss=0.5"
    assert ChannelChange(reset=True).describe() == "all links: reset"
    with pytest.raises(ChannelConfigError):
        model.apply({"loss": 0.5})  # type: ignore[arg-type]
    with pytest.raises(ChannelConfigError):
        parse_burst_option("0.1")


def test_change_is_a_tagged_msgspec_struct():
    change = ChannelChange(loss=0.5, delay_ms=200, jitter_ms=50, link="1.2->1.4")
    for module in (msgspec.json, msgspec.msgpack):
        assert module.decode(module.encode(change), type=ChannelChange) == change
    decoded = msgspec.json.decode(b'{"loss": 0.2, "team": 2}', type=ChannelChange)
    assert decoded == ChannelChange(loss=0.2, team=2)
    assert b'"type":"ChannelChange"' in msgspec.json.encode(change)
    with pytest.raises(msgspec.ValidationError, match="unknown field `los`"):
        msgspec.json.decode(b'{"los": 0.2}', type=ChannelChange)
    with pytest.raises(msgspec.ValidationError, match="loss"):
        msgspec.json.decode(b'{"loss": 7}', type=ChannelChange)


def test_server_compatibility_params_property():
    """world_sim/server.py builds ChannelModel(seed, LinkParams(loss, delay)) and replaces
    ``channel.params`` for SetChannel; both keep working."""
    model = ChannelModel(16, LinkParams(0.25, 40))
    assert model.params == LinkParams(loss=0.25, delay_ms=40)
    params = model.params
    model.params = LinkParams(params.loss, 100)
    assert model.params_for(A, B) == LinkParams(loss=0.25, delay_ms=100)
    model.send(A, [B], 0, TICK, b"z")
    assert model.stats[1].sent == 1 and model.stats[1].budget_used == 1


# --------------------------------------------------------------------------- determinism
def run_match_like(seed: int, extra_link_traffic: bool = False):
    config = ChannelConfig(defaults=LinkParams(loss=0.3, delay_ms=60, jitter_ms=30, duplicate=0.1,
                                               burst_p_gb=0.05, burst_p_bg=0.4, reorder=0.05))
    model = ChannelModel(seed, config=config)
    out = []
    robots = [(t, p) for t in (1, 2) for p in range(1, 6)]
    for tick in range(3000):
        now = tick * TICK
        out += [(now, receiver, d.sender_team, d.sender_player, d.sent_ms, d.arrival_ms, d.payload)
                for receiver, items in sorted(model.due(now).items()) for d in items]
        if tick == 1500:
            model.apply(ChannelChange(loss=0.6, team=2))
        for robot in robots:
            if (tick + robot[1] * 7) % 40 == 0:
                mates = [r for r in robots if r[0] == robot[0] and r != robot]
                model.send(robot, mates, now, TICK, bytes([tick % 256, robot[1]]))
            elif extra_link_traffic and robot == (2, 5) and tick % 3 == 0:
                model.send(robot, [(2, 4)], now, TICK, b"extra")
    return out, model.summary()


def test_same_seed_same_deliveries_at_the_same_ticks():
    first, second = run_match_like(4), run_match_like(4)
    assert first == second and len(first[0]) > 1000
    assert run_match_like(4)[0] != run_match_like(5)[0]


def test_links_are_independent():
    """Extra traffic on one link does not change what happens on any other link."""
    plain, _ = run_match_like(4)
    busy, _ = run_match_like(4, extra_link_traffic=True)
    assert [d for d in plain if not (d[2:4] == (2, 5) and d[1] == (2, 4))] == \
        [d for d in busy if not (d[2:4] == (2, 5) and d[1] == (2, 4))]


def test_old_usage_same_seed():
    def run(seed):
        model = ChannelModel(seed, LinkParams(loss=0.5, delay_ms=20))
        for i in range(200):
            model.send((2, 1), [(2, 2), (2, 3)], i * 10, 10, bytes([i % 256]))
        return deliveries(model, 3000)
    assert run(4) == run(4)
    assert run(4) != run(5)


# --------------------------------------------------------------------------- statistics
def test_statistics_add_up_and_summary():
    _out, summary = run_match_like(21)
    json.dumps(summary)  # JSON-ready
    assert set(summary) == {"1", "2"}
    for team in ("1", "2"):
        entry = summary[team]
        assert set(entry) >= {"sent", "delivered", "lost", "budget_used", "rejected", "links"}
        links = entry["links"]
        assert len(links) == 20  # 5 robots x 4 mates
        for key in ("sent", "delivered", "lost", "duplicated"):
            assert entry[key] == sum(link[key] for link in links.values())
        for link in links.values():
            assert link["sent"] == link["delivered"] + link["lost"] + link["in_flight"]
            assert sum(link["delay_histogram"]["counts"]) == link["delivered"] + link["duplicated"]
        assert entry["sent"] == 4 * entry["budget_used"]
        assert entry["rejected"] == 0
    assert summary["2"]["lost"] / summary["2"]["sent"] > summary["1"]["lost"] / summary["1"]["sent"]


def test_rejected_counter_and_empty_summary():
    model = ChannelModel(22)
    model.record_rejected(2)
    model.record_rejected(2, 3)
    summary = model.summary()
    assert summary["1"] == {"sent": 0, "delivered": 0, "lost": 0, "duplicated": 0,
                            "budget_used": 0, "rejected": 0, "links": {}}
    assert summary["2"]["rejected"] == 4 and summary["2"]["budget_used"] == 0


def test_broadcast_without_receivers_uses_budget_only():
    model = ChannelModel(23)
    model.send((1, 3), [], 0, TICK, b"alone")
    assert model.stats[1].budget_used == 1 and model.stats[1].sent == 0 and model.in_flight == 0


def test_channel_module_imports_nothing_of_match_runtime_at_import_time():
    """So match_runtime.messages can import ChannelChange for its control requests and
    match_runtime.config can embed ChannelConfig."""
    import subprocess
    import sys

    from match_runtime import config
    from world_sim import channel
    assert channel.MAX_PLAYERS_PER_TEAM == config.MAX_PLAYERS_PER_TEAM
    code = ("import sys, world_sim.channel; "
            "assert not [m for m in sys.modules if m.startswith('match_runtime')], 'imported'")
    subprocess.run([sys.executable, "-c", code], check=True)
