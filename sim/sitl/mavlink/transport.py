"""UDP endpoints of the SITL vehicles, on 127.0.0.1 only, run from the asyncio loop.

An endpoint binds one socket (a fixed port, or 0 for one the system picks),
reads datagrams when the loop says the socket is readable (never blocking),
parses them as MAVLink 2 and hands every good message on. Bad input is
counted and dropped: bytes that are not MAVLink, frames with a bad CRC or
length, unsigned or badly signed frames when signing is on, and the broken
tail of a datagram (a datagram carries whole frames, so the parser starts
afresh with each one). The parsing and counting live in :class:`MessageInput`,
which the byte-stream endpoints (:mod:`sim.sitl.mavlink.stream_transport`)
share.

Replies go to the peer: the configured remote port until some client sends
a datagram, then to the client that spoke last (as PX4 answers the GCS that
talks to it).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.ports import LOOPBACK
from sim.sitl.udp_socket import LoopbackUdpSocket

log = logging.getLogger(__name__)

MAX_DATAGRAM_BYTES = 65535
_SIGNING_EPOCH_S = 1_420_070_400  # 2015-01-01, the MAVLink signing time origin

MessageHandler = Callable[[object], None]


def signing_timestamp_now() -> int:
    """MAVLink signing time: 10 microsecond units since 2015-01-01."""
    return int(max(time.time() - _SIGNING_EPOCH_S, 0.0) * 100_000)


def configure_signing(mav: mavlink.MAVLink, secret_key: bytes | None, link_id: int = 0) -> None:
    """Sign everything ``mav`` sends and reject unsigned input (``None``: signing off)."""
    if secret_key is None:
        return
    mav.signing.secret_key = secret_key
    mav.signing.sign_outgoing = True
    mav.signing.allow_unsigned_callback = None
    mav.signing.link_id = link_id
    mav.signing.timestamp = signing_timestamp_now()


@dataclass
class EndpointStats:
    """What one endpoint received and dropped."""

    datagrams: int = 0
    bytes_received: int = 0
    messages: int = 0
    malformed: int = 0
    bad_signature: int = 0
    truncated: int = 0
    dropped_paused: int = 0
    foreign_sender: int = 0
    send_errors: int = 0
    connections: int = 0
    dropped_no_peer: int = 0
    dropped_full: int = 0

    @property
    def rejected(self) -> int:
        return self.malformed + self.bad_signature + self.truncated


class MessageInput:
    """MAVLink 2 bytes in, good messages out to ``on_message``; the bad counted in ``stats``.

    One persistent parser: a frame split across two :meth:`feed` calls is
    put together (a byte stream); a datagram endpoint calls
    :meth:`drop_partial` after each datagram instead.
    """

    def __init__(self, on_message: MessageHandler, stats: EndpointStats, secret_key: bytes | None) -> None:
        self._on_message = on_message
        self._stats = stats
        self._parser = mavlink.MAVLink(None)
        self._parser.robust_parsing = True
        configure_signing(self._parser, secret_key)

    def feed(self, data: bytes) -> None:
        stats = self._stats
        stats.bytes_received += len(data)
        try:
            messages = self._parser.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - a parser fault on hostile input must not stop the vehicle
            stats.malformed += 1
            reset_parser(self._parser)
            messages = []
        for message in messages:
            if message.get_type() == "BAD_DATA":
                if "signature" in str(getattr(message, "reason", "")).lower():
                    stats.bad_signature += 1
                else:
                    stats.malformed += 1
                continue
            stats.messages += 1
            try:
                self._on_message(message)
            except Exception:
                stats.malformed += 1
                log.exception("SITL: handling %s failed", message.get_type())

    def drop_partial(self) -> bool:
        """Forget a partial frame (the end of a datagram, a new connection); True if there was one."""
        if self._parser.buf_len() == 0:
            return False
        reset_parser(self._parser)
        return True


class UdpEndpoint(LoopbackUdpSocket):
    """One SITL socket on 127.0.0.1."""

    def __init__(self, local_port: int, remote_port: int | None, on_message: MessageHandler, secret_key: bytes | None = None) -> None:
        super().__init__(local_port, MAX_DATAGRAM_BYTES, reuse_address=True)
        self._peer: tuple[str, int] | None = (LOOPBACK, int(remote_port)) if remote_port else None
        self.stats = EndpointStats()
        self._input = MessageInput(on_message, self.stats, secret_key)
        self.paused = False

    @property
    def gcs_address(self) -> str:
        """The connection string of a GCS that talks first: ``udpout:127.0.0.1:<port>``."""
        return f"udpout:{LOOPBACK}:{self.port}"

    @property
    def peer(self) -> tuple[str, int] | None:
        return self._peer

    def send(self, frame: bytes) -> None:
        """Send one frame to the peer (dropped while paused or without a peer)."""
        if self._socket is None or self.paused:
            return
        if self._peer is None:
            self.stats.dropped_no_peer += 1
            return
        if not self._sendto(frame, self._peer):
            self.stats.send_errors += 1

    def _datagram(self, data: bytes, sender: tuple[str, int]) -> None:
        stats = self.stats
        stats.datagrams += 1
        if not sender[0].startswith("127."):
            stats.bytes_received += len(data)
            stats.foreign_sender += 1
            return
        if self.paused:
            stats.bytes_received += len(data)
            stats.dropped_paused += 1
            return
        self._peer = (sender[0], int(sender[1]))
        self._input.feed(data)
        if self._input.drop_partial():
            stats.truncated += 1


def reset_parser(parser: mavlink.MAVLink) -> None:
    """Forget a partial frame so the next bytes parse from their first byte."""
    parser.buf = bytearray()
    parser.buf_index = 0
    parser.expected_length = mavlink.HEADER_LEN_V1 + 2
