"""TeamChannel implementations: the world relay buffer and the direct zenoh channel."""

from __future__ import annotations

import time

import numpy as np
import pytest

from match_runtime.messages import TeamMessageDelivery
from match_runtime.transport import free_loopback_port, open_session
from teamcomm import team_message
from teamcomm.team_channel import (
    DirectZenohChannel,
    Received,
    TeamChannel,
    WorldRelayChannel,
    team_messages_key,
)
from teamcomm.team_message import TeamMessageError

PAYLOAD = team_message.encode(team_message.TeamMessage(
    team=7, player=2, timestamp_ms=1234, x_mm=100.0, y_mm=-200.0, theta_rad=0.5, pose_quality=0.9))


def test_key_of_a_team():
    assert team_messages_key("m1", 2) == "spl/m1/team/2/messages"
    with pytest.raises(ValueError):
        team_messages_key("bad/id", 1)


# --------------------------------------------------------------------------- world relay
def test_world_relay_buffers_what_the_frame_brings_and_what_the_answer_takes():
    channel = WorldRelayChannel(1, 3)
    assert isinstance(channel, TeamChannel)
    assert channel.receive() == [] and channel.take_outgoing() is None
    channel.feed([TeamMessageDelivery(1, 1, 90, 110, b"a"), TeamMessageDelivery(1, 2, 95, 110, b"b")])
    channel.feed([TeamMessageDelivery(1, 4, 100, 120, PAYLOAD)])
    got = channel.receive()
    assert got == [Received(110, (1, 1), b"a"), Received(110, (1, 2), b"b"), Received(120, (1, 4), PAYLOAD)]
    assert got[0].arrival_ms == 110 and got[2].sender == (1, 4)
    assert channel.receive() == []
    channel.send(PAYLOAD)
    assert channel.take_outgoing() == PAYLOAD and channel.take_outgoing() is None
    channel.send(b"old")
    channel.send(b"new")  # one message per answer: the newest wins
    assert channel.take_outgoing() == b"new" and channel.replaced == 1 and channel.sent == 2


def test_world_relay_refuses_bad_payloads_and_drops_bad_deliveries():
    channel = WorldRelayChannel(2, 1)
    for bad in (b"", bytes(129), "text", None, 5):
        with pytest.raises(TeamMessageError):
            channel.send(bad)  # type: ignore[arg-type]
    channel.send(bytearray(b"\x02" * 128))  # exactly 128 bytes is fine
    assert channel.take_outgoing() == b"\x02" * 128
    channel.feed([TeamMessageDelivery(2, 2, 0, 10, bytes(200)), TeamMessageDelivery(2, 2, 0, 10, b""),
                  TeamMessageDelivery(2, 1, 0, 10, b"mine")])
    assert channel.receive() == [] and channel.dropped == 2


# --------------------------------------------------------------------------- direct zenoh
class FakeClock:
    def __init__(self, start: int) -> None:
        self.now = start

    def __call__(self) -> int:
        return self.now


def wait_for(channel: DirectZenohChannel, count: int, timeout_s: float = 10.0) -> list[Received]:
    got: list[Received] = []
    deadline = time.monotonic() + timeout_s
    while len(got) < count and time.monotonic() < deadline:
        got += channel.receive()
        time.sleep(0.01)
    return got


def test_direct_zenoh_channel_between_two_sessions():
    endpoint = f"tcp/127.0.0.1:{free_loopback_port()}"
    clock_a, clock_b = FakeClock(1_000), FakeClock(50_000)
    with open_session(listen=endpoint) as session_a, open_session(connect=endpoint) as session_b:
        a = DirectZenohChannel(session_a, "zt1", team=1, player=1, clock_ms=clock_a)
        b = DirectZenohChannel(session_b, "zt1", team=1, player=2, clock_ms=clock_b)
        other_team = DirectZenohChannel(session_b, "zt1", team=2, player=2)
        other_match = DirectZenohChannel(session_b, "zt2", team=1, player=3)
        assert isinstance(a, TeamChannel) and a.key == "spl/zt1/team/1/messages"
        # the subscription has to reach the other session first: say hello until heard
        deadline = time.monotonic() + 10
        while not b.receive() and time.monotonic() < deadline:
            a.send(b"hello")
            time.sleep(0.05)
        time.sleep(0.2)
        b.receive()
        a.receive()
        for i in range(5):
            a.send(PAYLOAD + bytes([i]))
        got = wait_for(b, 5)
        assert [r.payload for r in got] == [PAYLOAD + bytes([i]) for i in range(5)]
        assert all(r.sender == (1, 1) and r.arrival_ms == 50_000 for r in got)  # b's own clock
        clock_a.now = 2_000
        b.send(b"back")
        back = wait_for(a, 1)
        assert back == [Received(2_000, (1, 2), b"back")]
        assert a.receive() == []  # a does not hear itself
        time.sleep(0.1)
        assert other_team.receive() == [] and other_match.receive() == []
        assert a.sent >= 6 and b.sent == 1
        for channel in (a, b, other_team, other_match):
            channel.close()


def test_direct_zenoh_channel_drops_garbage_without_raising():
    endpoint = f"tcp/127.0.0.1:{free_loopback_port()}"
    with open_session(listen=endpoint) as session_a, open_session(connect=endpoint) as rogue:
        with DirectZenohChannel(session_a, "zt3", team=1, player=1) as receiver:
            key = team_messages_key("zt3", 1)
            publisher = rogue.declare_publisher(key)
            marker = DirectZenohChannel(rogue, "zt3", team=1, player=5)
            deadline = time.monotonic() + 10
            while not receiver.receive() and time.monotonic() < deadline:
                marker.send(b"ping")
                time.sleep(0.05)
            time.sleep(0.2)
            receiver.receive()
            rng = np.random.default_rng(3)
            bad = 0
            for i in range(300):
                kind = i % 6
                payload = rng.bytes(int(rng.integers(1, 300)))
                if kind == 0:
                    publisher.put(payload)  # no attachment
                elif kind == 1:
                    publisher.put(payload, attachment=rng.bytes(int(rng.integers(0, 5))))
                elif kind == 2:
                    publisher.put(payload, attachment=bytes((2, 3)))  # another team on our key
                elif kind == 3:
                    publisher.put(b"", attachment=bytes((1, 4)))
                elif kind == 4:
                    publisher.put(bytes(129), attachment=bytes((1, 4)))
                else:
                    publisher.put(b"\x02" * 20, attachment=bytes((1, 4)))  # well-formed
                    continue
                bad += 1
            good = wait_for(receiver, 50)
            assert len(good) == 50 and all(r.sender == (1, 4) for r in good)
            deadline = time.monotonic() + 5
            while receiver.dropped < bad - 5 and time.monotonic() < deadline:  # random attachments
                time.sleep(0.02)  # may by chance look well-formed (1 of 2 bytes, team 1)
            assert bad - 10 <= receiver.dropped <= bad
            marker.close()


def test_direct_channel_bounds_its_buffer():
    class Sample:
        def __init__(self, payload: bytes, attachment: bytes) -> None:
            self.payload = type("P", (), {"to_bytes": lambda _s: payload})()
            self.attachment = type("A", (), {"to_bytes": lambda _s: attachment})()

    class Session:
        def declare_publisher(self, _key):
            return None

        def declare_subscriber(self, _key, _handler):
            return None

    channel = DirectZenohChannel(Session(), "zt4", 1, 1, clock_ms=lambda: 7, max_pending=3)
    for i in range(5):
        channel._on_sample(Sample(bytes([i + 1]), bytes((1, 2))))
    assert [r.payload for r in channel.receive()] == [b"\x03", b"\x04", b"\x05"]
    assert channel.overflowed == 2
    broken = type("S", (), {"payload": None, "attachment": None})()
    channel._on_sample(broken)  # nothing raises into zenoh's thread
    assert channel.dropped == 1
