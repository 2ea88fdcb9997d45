"""The UDP socket of one SITL Crazyflie, on 127.0.0.1, read from the asyncio loop.

As cflib's ``udp://`` driver and the firmware's SITL link do it: one CRTP
packet per datagram. Requests are answered to the address they came from;
what the vehicle sends by itself (log data, console text) goes to the client
that last sent it a packet other than the null probe of a scan. Datagrams
from anywhere but the loopback network are counted and dropped. The socket
never blocks (:class:`sim.sitl.udp_socket.LoopbackUdpSocket`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

from sim.sitl.crazyflie.crtp import MalformedPacket, Packet, decode
from sim.sitl.udp_socket import Address, LoopbackUdpSocket

log = logging.getLogger(__name__)

MAX_DATAGRAM_BYTES = 2048
PacketHandler = Callable[[Packet, Address], None]


@dataclass
class EndpointStats:
    """What one endpoint received, dropped and sent."""

    datagrams: int = 0
    packets: int = 0
    malformed: int = 0
    dropped_paused: int = 0
    foreign_sender: int = 0
    handler_errors: int = 0
    sent: int = 0
    send_errors: int = 0
    dropped_no_client: int = 0


class CrtpEndpoint(LoopbackUdpSocket):
    """One bound UDP port; good packets go to ``on_packet(packet, sender)``."""

    def __init__(self, port: int, on_packet: PacketHandler) -> None:
        super().__init__(port, MAX_DATAGRAM_BYTES)
        self._on_packet = on_packet
        self.client: Address | None = None
        self.uplink_paused = False
        self.downlink_paused = False
        self.stats = EndpointStats()

    def send(self, packet: Packet, to: Address | None = None) -> None:
        """Send ``packet`` to ``to`` (default: the client); dropped while the downlink is cut."""
        if self._socket is None or self.downlink_paused:
            return
        address = to or self.client
        if address is None:
            self.stats.dropped_no_client += 1
            return
        if self._sendto(packet.encode(), address):
            self.stats.sent += 1
        else:
            self.stats.send_errors += 1

    def _datagram(self, data: bytes, sender: Address) -> None:
        stats = self.stats
        stats.datagrams += 1
        if not sender[0].startswith("127."):
            stats.foreign_sender += 1
            return
        if self.uplink_paused:
            stats.dropped_paused += 1
            return
        try:
            packet = decode(data)
        except MalformedPacket:
            stats.malformed += 1
            return
        if not packet.is_null:
            self.client = sender
        stats.packets += 1
        try:
            self._on_packet(packet, sender)
        except MalformedPacket as error:
            stats.malformed += 1
            log.debug("SITL Crazyflie on %d: %s", self._requested_port, error)
        except Exception:  # hostile input must never stop the vehicle
            stats.handler_errors += 1
            log.exception("SITL Crazyflie on %d: handling %s failed", self._requested_port, packet)
