"""The parameters of the SITL Crazyflie: the TOC, every vehicle's values, reads and writes.

Parameter port (2), protocol v2 (16-bit ids): channel 1 reads
(``<H id`` -> ``<H id, status 0, value``), channel 2 writes
(``<H id, value`` -> ``<H id, value`` as stored), channel 3 ``set by name``
(no answer). Values are kept as float64 in an ``(N, P)`` array and packed in
each parameter's C type on the wire. Persistent storage (EEPROM) is not
simulated.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from sim.errors import SimConfigError
from sim.sitl.crazyflie.crtp import MalformedPacket, Port
from sim.sitl.crazyflie.toc import (
    PARAM_FORMATS,
    ParamType,
    Toc,
    TocItem,
    pack_value,
    unpack_value,
)

READ_CHANNEL = 1
WRITE_CHANNEL = 2
MISC_CHANNEL = 3
MISC_SET_BY_NAME = 0


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, C type, boot value, access."""

    group: str
    name: str
    type_code: ParamType
    default: float
    read_only: bool = False

    @property
    def full_name(self) -> str:
        return f"{self.group}.{self.name}"


FIRMWARE_REVISION = 0x2024_0200
"""``firmware.revision0`` of the imitated build (release 2024.2)."""

PARAM_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("stabilizer", "estimator", ParamType.UINT8, 0),  # 0 auto, 1 complementary, 2 kalman, 3 UKF
    ParamSpec("stabilizer", "controller", ParamType.UINT8, 0),  # 0 auto, 1 PID, 2 Mellinger, 3 INDI, 4 Brescianini, 5 Lee
    ParamSpec("stabilizer", "stop", ParamType.UINT8, 0),  # nonzero: emergency stop
    ParamSpec("commander", "enHighLevel", ParamType.UINT8, 0),  # deprecated, kept for old clients
    ParamSpec("kalman", "resetEstimation", ParamType.UINT8, 0),
    ParamSpec("kalman", "initialX", ParamType.FLOAT, 0.0),
    ParamSpec("kalman", "initialY", ParamType.FLOAT, 0.0),
    ParamSpec("kalman", "initialZ", ParamType.FLOAT, 0.0),
    ParamSpec("locSrv", "extPosStdDev", ParamType.FLOAT, 0.01),
    ParamSpec("locSrv", "extQuatStdDev", ParamType.FLOAT, 4.5e-3),
    ParamSpec("supervisor", "tmblChckEn", ParamType.UINT8, 1),
    ParamSpec("supervisor", "infdmp", ParamType.UINT8, 0),  # nonzero: print the supervisor's state on the console
    ParamSpec("hlCommander", "vtoff", ParamType.FLOAT, 0.5),
    ParamSpec("hlCommander", "vland", ParamType.FLOAT, 0.2),
    ParamSpec("pm", "lowVoltage", ParamType.FLOAT, 3.2),
    ParamSpec("pm", "criticalLowVoltage", ParamType.FLOAT, 3.0),
    ParamSpec("firmware", "revision0", ParamType.UINT32, FIRMWARE_REVISION, read_only=True),
    ParamSpec("firmware", "modified", ParamType.UINT8, 0, read_only=True),
)

PARAM_TOC = Toc(Port.PARAM, [TocItem(spec.group, spec.name, spec.type_code, spec.read_only) for spec in PARAM_SPECS])
PARAM_INDEX = PARAM_TOC.index_of
_FORMATS = tuple(PARAM_FORMATS[spec.type_code] for spec in PARAM_SPECS)


def initial_values(count: int, overrides: dict[str, float] | None = None) -> np.ndarray:
    """The ``(count, P)`` boot values, with ``overrides`` by full name."""
    values = np.tile(np.array([spec.default for spec in PARAM_SPECS], dtype=float), (count, 1))
    for name, value in (overrides or {}).items():
        values[:, column_of(name)] = float(value)
    return values


def column_of(name: str) -> int:
    try:
        return PARAM_INDEX[name]
    except KeyError:
        raise SimConfigError(f"the Crazyflie SITL has no parameter {name!r}; it has {', '.join(PARAM_INDEX)}") from None


def packed(values: np.ndarray, column: int) -> bytes:
    """One vehicle's parameter as its C type."""
    return pack_value(float(values[column]), _FORMATS[column])


def read_reply(values: np.ndarray, data: bytes) -> bytes | None:
    """The channel-1 reply to a read of one vehicle's ``values``; ``None`` for an unknown id."""
    if len(data) < 2:
        raise MalformedPacket("param read: needs a 16-bit id")
    ident = struct.unpack_from("<H", data)[0]
    if ident >= len(PARAM_SPECS):
        return None
    return struct.pack("<HB", ident, 0) + packed(values, ident)


def decode_write(data: bytes) -> tuple[int, float] | None:
    """(id, value) of a channel-2 write; ``None`` for an unknown or read-only id."""
    if len(data) < 3:
        raise MalformedPacket("param write: needs an id and a value")
    ident = struct.unpack_from("<H", data)[0]
    if ident >= len(PARAM_SPECS) or PARAM_SPECS[ident].read_only:
        return None
    return ident, unpack_value(data[2:], _FORMATS[ident])


def decode_set_by_name(data: bytes) -> tuple[int, float] | None:
    """(id, value) of a channel-3 ``set by name`` (``0, group\\0name\\0, type, value``)."""
    if len(data) < 2 or data[0] != MISC_SET_BY_NAME:
        return None
    parts = data[1:].split(b"\0", 2)
    if len(parts) != 3 or not parts[2]:
        raise MalformedPacket("param set by name: expected group\\0name\\0type value")
    name = f"{parts[0].decode('ascii', 'replace')}.{parts[1].decode('ascii', 'replace')}"
    ident = PARAM_INDEX.get(name)
    if ident is None or PARAM_SPECS[ident].read_only:
        return None
    type_code, raw = parts[2][0], parts[2][1:]
    if type_code not in PARAM_FORMATS:
        raise MalformedPacket(f"param set by name: unknown type {type_code}")
    return ident, unpack_value(raw, PARAM_FORMATS[type_code])


def write_reply(values: np.ndarray, ident: int) -> bytes:
    """The channel-2 echo: the id and the value as stored."""
    return struct.pack("<H", ident) + packed(values, ident)
