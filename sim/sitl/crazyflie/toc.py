"""Tables of contents (TOCs) of the log and parameter ports, as the firmware serves them.

Both ports answer TOC v2 (CRTP protocol 4 and later) on channel 0:
``CMD_TOC_INFO_V2`` (3) gives the item count and the TOC's CRC32, which
cflib uses as the key of its TOC cache; ``CMD_TOC_ITEM_V2`` (2) with a 16-bit
index gives one item: its type byte, then ``group\\0name\\0``. The v1
commands (0: item, 1: info, 8-bit indices) are answered too.

Type codes follow the firmware (``log.h``, ``param.h``); every value is
packed little-endian.
"""

from __future__ import annotations

import enum
import math
import struct
import zlib
from collections.abc import Sequence
from dataclasses import dataclass

from sim.sitl.crazyflie.crtp import MAX_DATA_BYTES, MalformedPacket

CMD_TOC_ITEM_V1 = 0
CMD_TOC_INFO_V1 = 1
CMD_TOC_ITEM_V2 = 2
CMD_TOC_INFO_V2 = 3


class LogType(enum.IntEnum):
    """Log variable types (the low nibble of a log item's type byte, and of a block's fetch byte)."""

    UINT8 = 1
    UINT16 = 2
    UINT32 = 3
    INT8 = 4
    INT16 = 5
    INT32 = 6
    FLOAT = 7
    FP16 = 8


LOG_FORMATS: dict[int, str] = {
    LogType.UINT8: "<B",
    LogType.UINT16: "<H",
    LogType.UINT32: "<I",
    LogType.INT8: "<b",
    LogType.INT16: "<h",
    LogType.INT32: "<i",
    LogType.FLOAT: "<f",
    LogType.FP16: "<e",
}


class ParamType(enum.IntEnum):
    """Parameter types (the low nibble of a parameter item's type byte)."""

    INT8 = 0x00
    INT16 = 0x01
    INT32 = 0x02
    FP16 = 0x05
    FLOAT = 0x06
    UINT8 = 0x08
    UINT16 = 0x09
    UINT32 = 0x0A


PARAM_FORMATS: dict[int, str] = {
    ParamType.INT8: "<b",
    ParamType.INT16: "<h",
    ParamType.INT32: "<i",
    ParamType.FP16: "<e",
    ParamType.FLOAT: "<f",
    ParamType.UINT8: "<B",
    ParamType.UINT16: "<H",
    ParamType.UINT32: "<I",
}
PARAM_READ_ONLY = 0x40

_INTEGER_RANGES: dict[str, tuple[int, int]] = {
    "<B": (0, 0xFF),
    "<H": (0, 0xFFFF),
    "<I": (0, 0xFFFF_FFFF),
    "<b": (-0x80, 0x7F),
    "<h": (-0x8000, 0x7FFF),
    "<i": (-0x8000_0000, 0x7FFF_FFFF),
}
_FP16_MAX = 65504.0


@dataclass(frozen=True)
class TocItem:
    """One entry of a TOC: ``group.name``, its type code and (parameters) access."""

    group: str
    name: str
    type_code: int
    read_only: bool = False

    @property
    def full_name(self) -> str:
        return f"{self.group}.{self.name}"

    def describe(self) -> bytes:
        """The item's description: type byte (``0x40`` read-only), then ``group\\0name\\0``."""
        type_byte = self.type_code | (PARAM_READ_ONLY if self.read_only else 0)
        return bytes((type_byte,)) + self.group.encode("ascii") + b"\0" + self.name.encode("ascii") + b"\0"


class Toc:
    """A TOC of one port: items by index, by name, its CRC32, and the TOC commands."""

    def __init__(self, port: int, items: Sequence[TocItem]) -> None:
        self.port = port
        self.items = tuple(items)
        self.index_of = {item.full_name: index for index, item in enumerate(self.items)}
        if len(self.index_of) != len(self.items):
            raise ValueError("TOC names must be unique")
        for item in self.items:
            if len(item.describe()) + 3 > MAX_DATA_BYTES:
                raise ValueError(f"{item.full_name}: too long for one TOC item packet")
        self.crc32 = zlib.crc32(bytes((port,)) + b"".join(item.describe() for item in self.items))

    def __len__(self) -> int:
        return len(self.items)

    def answer(self, data: bytes) -> bytes | None:
        """The reply to a channel-0 TOC command, or ``None`` for an unknown one."""
        if not data:
            raise MalformedPacket("TOC command: empty")
        command = data[0]
        if command == CMD_TOC_INFO_V2:
            return struct.pack("<BHI", command, len(self.items), self.crc32) + self.info_tail()
        if command == CMD_TOC_ITEM_V2:
            if len(data) < 3:
                raise MalformedPacket("TOC item v2: needs a 16-bit index")
            index = data[1] | data[2] << 8
            if index >= len(self.items):
                return None  # the firmware does not answer an index past the end
            return struct.pack("<BH", command, index) + self.items[index].describe()
        if command == CMD_TOC_INFO_V1:
            return struct.pack("<BBI", command, min(len(self.items), 255), self.crc32) + self.info_tail()
        if command == CMD_TOC_ITEM_V1:
            if len(data) < 2:
                raise MalformedPacket("TOC item v1: needs an index")
            if data[1] >= len(self.items):
                return None
            return bytes((command, data[1])) + self.items[data[1]].describe()
        return None

    def info_tail(self) -> bytes:
        """What follows count and CRC in the info reply (the log port adds its limits)."""
        return b""


def pack_value(value: float, fmt: str) -> bytes:
    """``value`` in ``fmt``, saturated to the type's range (integers rounded, NaN as 0)."""
    if fmt in _INTEGER_RANGES:
        low, high = _INTEGER_RANGES[fmt]
        number = 0 if not math.isfinite(value) else round(min(max(value, low), high))
        return struct.pack(fmt, number)
    if fmt == "<e":
        value = min(max(value, -_FP16_MAX), _FP16_MAX) if math.isfinite(value) else value
    return struct.pack(fmt, value)


def unpack_value(data: bytes, fmt: str) -> float:
    """One value of ``fmt`` from exactly its bytes; :class:`MalformedPacket` otherwise."""
    if len(data) != struct.calcsize(fmt):
        raise MalformedPacket(f"a {fmt} value is {struct.calcsize(fmt)} bytes, got {len(data)}")
    return float(struct.unpack(fmt, data)[0])
