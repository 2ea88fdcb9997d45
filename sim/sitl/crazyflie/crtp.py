"""CRTP as the Crazyflie firmware and cflib speak it: ports, the header byte, packets.

A CRTP packet is one header byte (port in the high nibble, channel in the low
two bits; bits 2-3 are link bits cflib sets and the firmware ignores) and at
most 30 data bytes. Over UDP (cflib's ``udp://`` driver, the firmware's SITL)
each datagram carries exactly one packet. The null packet (header ``0xFF``,
or any header with port 15 and channel 3) carries nothing: cflib's UDP scan
sends one to every port of 19850..19859 and takes any answer as a Crazyflie.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

MAX_DATA_BYTES = 30
NULL_HEADER = 0xFF
_NULL_MASK = 0xF3


class Port(enum.IntEnum):
    """The CRTP ports (firmware ``crtp.h``)."""

    CONSOLE = 0x0
    PARAM = 0x2
    COMMANDER = 0x3
    MEM = 0x4
    LOG = 0x5
    LOCALIZATION = 0x6
    COMMANDER_GENERIC = 0x7
    SETPOINT_HL = 0x8
    SUPERVISOR = 0x9
    PLATFORM = 0xD
    LINK = 0xF


class MalformedPacket(ValueError):
    """A datagram that is no CRTP packet, or a packet too short for its command."""


@dataclass(frozen=True, slots=True)
class Packet:
    """One CRTP packet: ``port`` 0..15, ``channel`` 0..3, up to 30 data bytes."""

    port: int
    channel: int
    data: bytes = b""

    def encode(self) -> bytes:
        """The datagram: the firmware's header byte (``CRTP_HEADER``) and the data."""
        if len(self.data) > MAX_DATA_BYTES:
            raise MalformedPacket(f"CRTP data is at most {MAX_DATA_BYTES} bytes, got {len(self.data)}")
        return bytes(((self.port & 0x0F) << 4 | (self.channel & 0x03),)) + self.data

    @property
    def is_null(self) -> bool:
        return self.port == Port.LINK and self.channel == 3


def is_null_header(header: int) -> bool:
    """True for the null packet's header (``CRTP_IS_NULL_PACKET``)."""
    return (header & _NULL_MASK) == _NULL_MASK


def decode(datagram: bytes) -> Packet:
    """The packet in one datagram; :class:`MalformedPacket` if there is none."""
    if not datagram:
        raise MalformedPacket("empty datagram")
    if len(datagram) > MAX_DATA_BYTES + 1:
        raise MalformedPacket(f"{len(datagram)} bytes: a CRTP packet is at most {MAX_DATA_BYTES + 1}")
    header = datagram[0]
    return Packet((header >> 4) & 0x0F, header & 0x03, bytes(datagram[1:]))


def need(data: bytes, size: int, what: str) -> None:
    """Raise :class:`MalformedPacket` unless ``data`` has at least ``size`` bytes."""
    if len(data) < size:
        raise MalformedPacket(f"{what}: needs {size} bytes, got {len(data)}")


def console_packets(text: str) -> list[Packet]:
    """``text`` as console packets (port 0), cut in pieces of at most 30 bytes."""
    raw = text.encode("utf-8", "replace")
    pieces: list[Packet] = []
    start = 0
    while start < len(raw):
        end = min(start + MAX_DATA_BYTES, len(raw))
        while end > start + 1 and end < len(raw) and (raw[end] & 0xC0) == 0x80:
            end -= 1  # never split a UTF-8 sequence (cflib decodes each packet alone)
        pieces.append(Packet(Port.CONSOLE, 0, raw[start:end]))
        start = end
    return pieces
