"""The world's relay refuses team messages that are malformed, oversize or impersonate."""

import numpy as np

from match_runtime.config import MatchConfig
from match_runtime.transport import open_session
from teamcomm.team_message import TeamMessage, encode
from world_sim.server import WorldServer


def test_random_truncated_and_oversize_team_payloads_are_refused_and_counted():
    config = MatchConfig(match_id="relay1", players=(2, 1))
    with open_session() as session:
        world = WorldServer(config, session)
        good = encode(TeamMessage(team=config.team_numbers[0], player=2, timestamp_ms=100, x_mm=0, y_mm=0,
                                  theta_rad=0.0, pose_quality=0.5))
        assert world._team_message_is_legal((1, 2), good)
        assert not world._team_message_is_legal((1, 1), good), "player 1 sending as player 2"
        rng = np.random.default_rng(3)
        for i in range(10_000):
            kind = i % 3
            if kind == 0:
                payload = rng.bytes(int(rng.integers(0, 128)))
            elif kind == 1:
                payload = good[: int(rng.integers(0, len(good)))]
            else:
                payload = good + rng.bytes(int(rng.integers(96, 400)))
            assert not world._team_message_is_legal((1, 2), payload)
        counts = world.drops.counts()
        assert sum(counts.values()) == 10_001
