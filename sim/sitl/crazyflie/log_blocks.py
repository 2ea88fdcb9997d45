"""Log blocks of one SITL Crazyflie: created, started at a period, stopped, deleted.

Log port (5), channel 1 (settings), as the firmware answers it: every
command is answered with ``cmd, block id, errno`` (0 = ok). Create and
append v2 (6, 7) list variables as ``fetch type byte, <H variable id``
(v1: 0, 1 with 8-bit ids); start (3) takes the period in units of 10 ms;
stop (4), delete (2), reset (5: delete all). Raw memory variables are not
supported (ENOEXEC). A running block sends ``block id, 24-bit timestamp in
ms, values`` on channel 2 at its period, on the simulated clock.
"""

from __future__ import annotations

import errno
import math
import struct
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from sim.sitl.crazyflie.crtp import MAX_DATA_BYTES, MalformedPacket
from sim.sitl.crazyflie.log_toc import LOG_MAX_BLOCKS, LOG_MAX_OPS, LOG_TOC
from sim.sitl.crazyflie.toc import LOG_FORMATS, pack_value

SETTINGS_CHANNEL = 1
DATA_CHANNEL = 2

CMD_CREATE_BLOCK = 0
CMD_APPEND_BLOCK = 1
CMD_DELETE_BLOCK = 2
CMD_START_LOGGING = 3
CMD_STOP_LOGGING = 4
CMD_RESET_LOGGING = 5
CMD_CREATE_BLOCK_V2 = 6
CMD_APPEND_BLOCK_V2 = 7

PERIOD_UNIT_S = 0.01
MAX_BLOCK_BYTES = MAX_DATA_BYTES - 4  # block id and a 3-byte timestamp come first
_TIMESTAMP_WRAP = 1 << 24
_COMMANDS = frozenset(range(CMD_CREATE_BLOCK, CMD_APPEND_BLOCK_V2 + 1))


@dataclass
class LogBlock:
    block_id: int
    columns: list[int]
    formats: list[str]
    period_s: float = 0.0
    next_s: float = math.inf
    running: bool = False

    @property
    def size(self) -> int:
        return sum(struct.calcsize(fmt) for fmt in self.formats)


class LogBlocks:
    """The blocks of one vehicle."""

    def __init__(self) -> None:
        self.blocks: dict[int, LogBlock] = {}
        self.sent = 0

    @property
    def op_count(self) -> int:
        return sum(len(block.columns) for block in self.blocks.values())

    def command(self, data: bytes, now_s: float) -> bytes | None:
        """Handle one settings packet; the reply data, or ``None`` for an unknown command."""
        if not data:
            raise MalformedPacket("log settings: empty")
        command = data[0]
        if command not in _COMMANDS:
            return None
        if command == CMD_RESET_LOGGING:
            self.blocks.clear()
            return bytes((command, 0, 0))
        if len(data) < 2:
            raise MalformedPacket(f"log settings command {command}: needs a block id")
        block_id = data[1]
        if command in (CMD_CREATE_BLOCK, CMD_CREATE_BLOCK_V2, CMD_APPEND_BLOCK, CMD_APPEND_BLOCK_V2):
            wide = command in (CMD_CREATE_BLOCK_V2, CMD_APPEND_BLOCK_V2)
            create = command in (CMD_CREATE_BLOCK, CMD_CREATE_BLOCK_V2)
            return bytes((command, block_id, self._add_variables(block_id, data[2:], wide, create)))
        if command == CMD_START_LOGGING:
            if len(data) < 3:
                raise MalformedPacket("log start: needs a period")
            return bytes((command, block_id, self._start(block_id, data[2], now_s)))
        if command == CMD_STOP_LOGGING:
            block = self.blocks.get(block_id)
            if block is None:
                return bytes((command, block_id, errno.ENOENT))
            block.running = False
            return bytes((command, block_id, 0))
        if command == CMD_DELETE_BLOCK:
            found = self.blocks.pop(block_id, None)
            return bytes((command, block_id, 0 if found is not None else errno.ENOENT))
        return None

    def _add_variables(self, block_id: int, operations: bytes, wide: bool, create: bool) -> int:
        step = 3 if wide else 2
        if len(operations) % step:
            raise MalformedPacket("log block: variable list cut short")
        block = self.blocks.get(block_id)
        if create and block is not None:
            return errno.EEXIST
        if not create and block is None:
            return errno.ENOENT
        if create and len(self.blocks) >= LOG_MAX_BLOCKS:
            return errno.ENOMEM
        columns: list[int] = []
        formats: list[str] = []
        for start in range(0, len(operations), step):
            fetch = operations[start] & 0x0F
            ident = struct.unpack_from("<H", operations, start + 1)[0] if wide else operations[start + 1]
            if ident >= len(LOG_TOC) or fetch not in LOG_FORMATS:
                return errno.ENOEXEC if ident < len(LOG_TOC) else errno.ENOENT
            columns.append(ident)
            formats.append(LOG_FORMATS[fetch])
        if self.op_count + len(columns) > LOG_MAX_OPS:
            return errno.ENOMEM
        candidate = LogBlock(block_id, (block.columns if block else []) + columns, (block.formats if block else []) + formats)
        if candidate.size > MAX_BLOCK_BYTES:
            return errno.E2BIG
        if block is None:
            self.blocks[block_id] = candidate
        else:
            block.columns, block.formats = candidate.columns, candidate.formats
        return 0

    def _start(self, block_id: int, period_units: int, now_s: float) -> int:
        block = self.blocks.get(block_id)
        if block is None:
            return errno.ENOENT
        block.period_s = max(1, period_units) * PERIOD_UNIT_S
        block.next_s = now_s + block.period_s
        block.running = True
        return 0

    @property
    def has_running(self) -> bool:
        return any(block.running for block in self.blocks.values())

    def due(self, now_s: float, values: np.ndarray, boot_s: float) -> Iterator[bytes]:
        """The data packets of the blocks due at ``now_s``, from this vehicle's ``values`` row."""
        timestamp_ms = round((now_s - boot_s) * 1000.0) % _TIMESTAMP_WRAP
        stamp = struct.pack("<I", timestamp_ms)[:3]
        for block in self.blocks.values():
            if not block.running or now_s + 1e-9 < block.next_s:
                continue
            block.next_s += block.period_s
            if block.next_s <= now_s:
                block.next_s = now_s + block.period_s  # fell behind: do not burst
            payload = b"".join(pack_value(float(values[column]), fmt) for column, fmt in zip(block.columns, block.formats, strict=False))
            self.sent += 1
            yield bytes((block.block_id,)) + stamp + payload
