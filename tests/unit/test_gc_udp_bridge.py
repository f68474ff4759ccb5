"""UDP bridge (game_controller.udp_bridge): control data on 127.0.0.1:3838, return data on
3939. The packets are decoded here with a decoder written from the field table of
RoboCupGameControlData.h (struct version 18), not with game_controller.wire."""

from __future__ import annotations

import socket
import struct
import time

import pytest
from test_gc_support import CONFIG, gc_input, run_until

from game_controller.rules import GameControllerRules
from game_controller.udp_bridge import UdpBridge
from game_controller.wire import ReturnData, encode_return_data
from match_runtime.messages import SetGameState


def decode_from_table(raw: bytes) -> dict:
    """RoboCupGameControlData v18, little-endian, packed, 118 bytes."""
    assert len(raw) == 118
    head = {"header": raw[0:4], "version": raw[4], "packetNumber": raw[5], "playersPerTeam": raw[6],
            "competitionPhase": raw[7], "competitionType": raw[8], "gamePhase": raw[9], "state": raw[10],
            "setPlay": raw[11], "firstHalf": raw[12], "kickingTeam": raw[13],
            "secsRemaining": struct.unpack_from("<h", raw, 14)[0],
            "secondaryTime": struct.unpack_from("<h", raw, 16)[0], "teams": []}
    for index in range(2):
        base = 18 + 50 * index
        team = {"teamNumber": raw[base], "fieldPlayerColour": raw[base + 1], "goalkeeperColour": raw[base + 2],
                "goalkeeper": raw[base + 3], "score": raw[base + 4], "penaltyShot": raw[base + 5],
                "singleShots": struct.unpack_from("<H", raw, base + 6)[0],
                "messageBudget": struct.unpack_from("<H", raw, base + 8)[0],
                "players": [(raw[base + 10 + 2 * i], raw[base + 11 + 2 * i]) for i in range(20)]}
        head["teams"].append(team)
    return head


def receiver(port: int) -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind(("127.0.0.1", port))
    except OSError as error:
        sock.close()
        pytest.skip(f"127.0.0.1:{port} is in use: {error}")
    sock.settimeout(3.0)
    return sock


def test_control_data_on_loopback_3838_decodes_from_the_field_table():
    rules = GameControllerRules(CONFIG)
    answers = run_until(rules, 0, 350)  # playing, kick-off for team 1 (17)
    packet = [a.control_packet for a in answers if a.control_packet][-1]
    sock = receiver(3838)
    try:
        with UdpBridge(listen=("127.0.0.1", 0)) as bridge:
            bridge.offer(packet)
            raw, _ = sock.recvfrom(2048)
    finally:
        sock.close()
    data = decode_from_table(raw)
    assert data["header"] == b"RGme" and data["version"] == 18
    assert data["state"] == 3 and data["kickingTeam"] == 17 and data["firstHalf"] == 1
    assert data["playersPerTeam"] == 4 and data["secsRemaining"] == 27
    assert [t["teamNumber"] for t in data["teams"]] == [17, 42]
    assert data["teams"][0]["messageBudget"] == 1200
    assert data["teams"][0]["players"][3] == (14, 0)  # team 17 has 3 players: 4th substitute
    assert data["teams"][1]["players"][3] == (0, 0)


def test_sent_at_2_hz_and_at_once_on_change():
    rules = GameControllerRules(CONFIG)
    first = rules.step(gc_input(0)).control_packet
    rules.apply(SetGameState("playing"))
    second = rules.step(gc_input(1)).control_packet
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(3.0)
    try:
        with UdpBridge(send_to=sock.getsockname(), listen=None, period_s=0.5) as bridge:
            start = time.monotonic()
            bridge.offer(first)
            received = [sock.recvfrom(2048)[0]]
            bridge.offer(first)  # same content: no extra packet now
            received.append(sock.recvfrom(2048)[0])  # the 2 Hz resend
            resend_after = time.monotonic() - start
            bridge.offer(second)  # changed: sent at once
            received.append(sock.recvfrom(2048)[0])
            changed_after = time.monotonic() - start - resend_after
    finally:
        sock.close()
    states = [decode_from_table(raw)["state"] for raw in received]
    numbers = [decode_from_table(raw)["packetNumber"] for raw in received]
    assert states == [1, 1, 3] and numbers == [0, 1, 2]
    assert 0.4 <= resend_after < 1.5
    assert changed_after < 0.3


def test_return_data_listener_counts_good_and_bad():
    with UdpBridge(send_to=("127.0.0.1", 9), listen=("127.0.0.1", 0)) as bridge:
        address = bridge.listen_address
        sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        good = encode_return_data(ReturnData(3, 17, False, (100.0, -200.0, 0.5), 1.5, (300.0, 0.0)))
        bad = [b"", b"RGrt", good[:31], good + b"\x00", good[:7] + b"\x02" + good[8:],
               b"RGme" + good[4:], bytes(32)]
        for payload in [good, *bad, good]:
            sender.sendto(payload, address)
        sender.close()
        deadline = time.monotonic() + 3.0
        while bridge.received + bridge.rejected < 2 + len(bad) and time.monotonic() < deadline:
            time.sleep(0.01)
        returns = bridge.drain_returns()
    assert bridge.received == 2 and bridge.rejected == len(bad)
    assert [data.player_num for _, data in returns] == [3, 3]
    assert returns[0][1].pose == (100.0, -200.0, 0.5)
