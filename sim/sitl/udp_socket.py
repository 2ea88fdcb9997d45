"""A UDP socket of a simulated vehicle: bound on 127.0.0.1 only, read from the asyncio loop.

The loop tells it when the socket is readable; it then reads what is there
(a bounded number of datagrams per wake-up, never blocking) and hands each
to :meth:`LoopbackUdpSocket._datagram`, which the protocol's endpoint
(MAVLink, CRTP) implements.
"""

from __future__ import annotations

import asyncio
import socket

from sim.ports import LOOPBACK

READS_PER_WAKEUP = 256

Address = tuple[str, int]


class LoopbackUdpSocket:
    """One bound UDP port on 127.0.0.1.

    ``port`` 0 asks the system for a free one when opened (no race: the socket
    that got it keeps it); :attr:`port` tells which. Reopened after a close,
    the endpoint binds the port it had, as a restarted vehicle would.
    """

    def __init__(self, port: int, max_datagram_bytes: int, *, reuse_address: bool = False) -> None:
        self._requested_port = int(port)
        self._max_datagram_bytes = max_datagram_bytes
        self._reuse_address = reuse_address
        self._socket: socket.socket | None = None
        self._loop: asyncio.AbstractEventLoop | None = None

    @property
    def port(self) -> int:
        if self._socket is None:
            raise RuntimeError("the endpoint is not open")
        return int(self._socket.getsockname()[1])

    @property
    def is_open(self) -> bool:
        return self._socket is not None

    def open(self) -> None:
        """Bind 127.0.0.1:port and start reading from the running loop."""
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            if self._reuse_address:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind((LOOPBACK, self._requested_port))
            sock.setblocking(False)
        except OSError:
            sock.close()
            raise
        self._socket = sock
        self._requested_port = int(sock.getsockname()[1])
        self._loop = asyncio.get_running_loop()
        self._loop.add_reader(sock.fileno(), self._readable)

    def close(self) -> None:
        if self._socket is None:
            return
        if self._loop is not None and not self._loop.is_closed():
            self._loop.remove_reader(self._socket.fileno())
        self._socket.close()
        self._socket = None

    def _sendto(self, data: bytes, address: Address) -> bool:
        """Send one datagram; False when the socket is closed or the send failed."""
        if self._socket is None:
            return False
        try:
            self._socket.sendto(data, address)
        except OSError:
            return False
        return True

    def _readable(self) -> None:
        for _ in range(READS_PER_WAKEUP):
            sock = self._socket
            if sock is None:
                return
            try:
                data, sender = sock.recvfrom(self._max_datagram_bytes)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            self._datagram(data, (sender[0], int(sender[1])))

    def _datagram(self, data: bytes, sender: Address) -> None:
        raise NotImplementedError
