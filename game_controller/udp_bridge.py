"""Optional UDP bridge: the simulator's game controller on the GameController3 ports.

* Control data (``RoboCupGameControlData``, 118 bytes) goes to ``send_to`` (default
  127.0.0.1:3838; with ``broadcast=True`` e.g. ``("255.255.255.255", 3838)``) every
  ``period_s`` (0.5 s, 2 Hz) of wall time and at once when its content changes (anything but
  the packet number, the clocks, the budgets and the seconds of the penalties). The bridge
  numbers the packets it sends itself (byte 5, ``packetNumber``).
* Return data (``RoboCupGameControlReturnData``, 32 bytes) is accepted on ``listen``
  (default 127.0.0.1:3939), decoded strictly (``wire.decode_return_data``); bad datagrams
  are counted in ``rejected`` and never raise; good ones are kept for ``drain_returns()``.

This is the only module of the game controller that does I/O; the rules stay pure. The
threads are daemons; ``close()`` stops them and closes the sockets.
"""

from __future__ import annotations

import logging
import socket
import threading
import time

from game_controller.wire import (
    CONTROL_SIZE, DATA_PORT, MAX_NUM_PLAYERS, RETURN_PORT, ReturnData, WireError,
    decode_return_data,
)

log = logging.getLogger(__name__)

PACKET_NUMBER_OFFSET = 5
_TEAMS_OFFSET, _TEAM_SIZE, _PLAYERS_OFFSET = 18, 50, 10


def significant_bytes(packet: bytes) -> bytes:
    """The packet without what changes all the time (packet number, clocks, budgets,
    seconds till unpenalised): a change of the rest is sent at once."""
    raw = bytearray(packet)
    if len(raw) != CONTROL_SIZE:
        return bytes(raw)
    raw[PACKET_NUMBER_OFFSET] = 0
    raw[14:18] = bytes(4)  # secsRemaining, secondaryTime
    for team in range(2):
        base = _TEAMS_OFFSET + team * _TEAM_SIZE
        raw[base + 8:base + 10] = bytes(2)  # messageBudget
        for slot in range(MAX_NUM_PLAYERS):
            raw[base + _PLAYERS_OFFSET + 2 * slot + 1] = 0
    return bytes(raw)


class UdpBridge:
    def __init__(self, send_to: tuple[str, int] = ("127.0.0.1", DATA_PORT),
                 listen: tuple[str, int] | None = ("127.0.0.1", RETURN_PORT),
                 broadcast: bool = False, period_s: float = 0.5) -> None:
        self.send_to = send_to
        self.period_s = period_s
        self._send = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        if broadcast:
            self._send.setsockopt(socket.SOL_SOCKET, socket.SO_BROADCAST, 1)
        self._recv: socket.socket | None = None
        if listen is not None:
            self._recv = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self._recv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self._recv.bind(listen)
            self._recv.settimeout(0.2)
        self._lock = threading.Lock()
        self._latest: bytes | None = None
        self._last_significant: bytes | None = None
        self._last_sent_wall = 0.0
        self._number = 0
        self._returns: list[tuple[tuple[str, int], ReturnData]] = []
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.sent = 0
        self.received = 0
        self.rejected = 0
        self.send_errors = 0

    @property
    def listen_address(self) -> tuple[str, int] | None:
        return self._recv.getsockname() if self._recv is not None else None

    def start(self) -> UdpBridge:
        self._threads = [threading.Thread(target=self._send_loop, name="gc-udp-send", daemon=True)]
        if self._recv is not None:
            self._threads.append(threading.Thread(target=self._recv_loop, name="gc-udp-recv", daemon=True))
        for thread in self._threads:
            thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=2.0)
        self._send.close()
        if self._recv is not None:
            self._recv.close()

    def __enter__(self) -> UdpBridge:
        return self.start()

    def __exit__(self, *_exc) -> None:
        self.close()

    # ----------------------------------------------------------------------- control data
    def offer(self, packet: bytes) -> None:
        """The newest control packet of the rules; sent now if its content changed."""
        if len(packet) != CONTROL_SIZE:
            raise WireError(f"control data: {len(packet)} bytes, expected {CONTROL_SIZE}")
        significant = significant_bytes(packet)
        with self._lock:
            self._latest = bytes(packet)
            changed = significant != self._last_significant
            if changed:
                self._send_locked()

    def _send_locked(self) -> None:
        if self._latest is None:
            return
        raw = bytearray(self._latest)
        raw[PACKET_NUMBER_OFFSET] = self._number
        try:
            self._send.sendto(bytes(raw), self.send_to)
        except OSError as error:
            if self.send_errors == 0:
                log.warning("game-controller UDP bridge: cannot send to %s: %s", self.send_to, error)
            self.send_errors += 1
            return
        self._number = (self._number + 1) % 256
        self._last_significant = significant_bytes(self._latest)
        self._last_sent_wall = time.monotonic()
        self.sent += 1

    def _send_loop(self) -> None:
        while not self._stop.wait(0.05):
            with self._lock:
                if self._latest is not None and time.monotonic() - self._last_sent_wall >= self.period_s:
                    self._send_locked()

    # ----------------------------------------------------------------------- return data
    def _recv_loop(self) -> None:
        assert self._recv is not None
        while not self._stop.is_set():
            try:
                payload, address = self._recv.recvfrom(2048)
            except TimeoutError:
                continue
            except OSError:
                if self._stop.is_set():
                    return
                continue
            try:
                data = decode_return_data(payload)
            except WireError as error:
                with self._lock:
                    if self.rejected == 0:
                        log.warning("game-controller UDP bridge: bad return data from %s: %s", address, error)
                    self.rejected += 1
                continue
            with self._lock:
                self.received += 1
                self._returns.append((address, data))

    def drain_returns(self) -> list[tuple[tuple[str, int], ReturnData]]:
        with self._lock:
            out, self._returns = self._returns, []
        return out
