"""Team-message channel model: delivery time, loss rate, reproducibility."""

from world_sim.channel import ChannelModel, LinkParams


def deliveries(model: ChannelModel, until_ms: int):
    out = []
    for now in range(0, until_ms + 1, 10):
        for receiver, items in model.due(now).items():
            out += [(now, receiver, d.sent_ms, d.payload) for d in items]
    return out


def test_message_arrives_after_delay_never_in_the_sender_tick():
    model = ChannelModel(1, LinkParams(delay_ms=0))
    model.send((1, 1), [(1, 2)], 100, 10, b"a")
    assert model.due(100) == {}
    got = model.due(110)[(1, 2)][0]
    assert (got.arrival_ms, got.payload) == (110, b"a")
    model = ChannelModel(1, LinkParams(delay_ms=45))
    model.send((1, 1), [(1, 2)], 100, 10, b"b")
    assert model.due(140) == {} and model.due(150)[(1, 2)][0].arrival_ms == 145


def test_loss_rate_matches_and_stats_add_up():
    model = ChannelModel(3, LinkParams(loss=0.3))
    for i in range(5000):
        model.send((1, 1), [(1, 2)], i * 10, 10, b"x")
    delivered = len(deliveries(model, 50010))
    stats = model.stats[1]
    assert stats.sent == 5000 and stats.delivered == delivered and stats.lost + delivered == 5000
    assert abs(stats.lost / 5000 - 0.3) < 0.03


def test_same_seed_same_deliveries():
    def run(seed):
        model = ChannelModel(seed, LinkParams(loss=0.5, delay_ms=20))
        for i in range(200):
            model.send((2, 1), [(2, 2), (2, 3)], i * 10, 10, bytes([i % 256]))
        return deliveries(model, 3000)
    assert run(4) == run(4)
    assert run(4) != run(5)
