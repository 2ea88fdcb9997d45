"""Log blocks of the SITL Crazyflie, as the firmware answers the log port's settings channel."""

from __future__ import annotations

import errno
import struct

import numpy as np
import pytest

from sim.sitl.crazyflie.crtp import MalformedPacket
from sim.sitl.crazyflie.log_blocks import (
    CMD_APPEND_BLOCK_V2,
    CMD_CREATE_BLOCK_V2,
    CMD_DELETE_BLOCK,
    CMD_RESET_LOGGING,
    CMD_START_LOGGING,
    CMD_STOP_LOGGING,
    LogBlocks,
)
from sim.sitl.crazyflie.log_toc import LOG_SPECS, LOG_TOC
from sim.sitl.crazyflie.toc import LogType

FLOAT = int(LogType.FLOAT)
X, Z, INFO = LOG_TOC.index_of["stateEstimate.x"], LOG_TOC.index_of["stateEstimate.z"], LOG_TOC.index_of["supervisor.info"]


def create(block_id: int, *variables: tuple[int, int], command: int = CMD_CREATE_BLOCK_V2) -> bytes:
    return bytes((command, block_id)) + b"".join(struct.pack("<BH", fetch, ident) for fetch, ident in variables)


def test_create_start_stream_stop_delete() -> None:
    blocks = LogBlocks()
    assert blocks.command(create(1, (FLOAT, X), (FLOAT, Z)), 0.0) == bytes((CMD_CREATE_BLOCK_V2, 1, 0))
    assert blocks.command(create(1, (int(LogType.UINT16), INFO), command=CMD_APPEND_BLOCK_V2), 0.0) == bytes((CMD_APPEND_BLOCK_V2, 1, 0))
    assert blocks.command(bytes((CMD_START_LOGGING, 1, 5)), 0.0) == bytes((CMD_START_LOGGING, 1, 0))
    values = np.arange(len(LOG_SPECS), dtype=float)
    assert list(blocks.due(0.04, values, 0.0)) == []
    (packet,) = blocks.due(0.05, values, 0.0)
    assert packet[0] == 1 and packet[1:4] == (50).to_bytes(3, "little")
    assert struct.unpack("<ffH", packet[4:]) == (float(X), float(Z), INFO)
    assert len(list(blocks.due(0.10, values, 0.0))) == 1, "every 50 ms"
    assert len(list(blocks.due(0.50, values, 0.0))) == 1, "late: one packet, no burst"
    assert blocks.command(bytes((CMD_STOP_LOGGING, 1)), 0.5) == bytes((CMD_STOP_LOGGING, 1, 0))
    assert list(blocks.due(1.0, values, 0.0)) == []
    assert blocks.command(bytes((CMD_DELETE_BLOCK, 1)), 1.0) == bytes((CMD_DELETE_BLOCK, 1, 0))
    assert blocks.command(bytes((CMD_START_LOGGING, 1, 5)), 1.0) == bytes((CMD_START_LOGGING, 1, errno.ENOENT))


def test_refusals_carry_the_firmwares_errno() -> None:
    blocks = LogBlocks()
    assert blocks.command(create(2, (FLOAT, X)), 0.0)[2] == 0
    assert blocks.command(create(2, (FLOAT, X)), 0.0)[2] == errno.EEXIST
    assert blocks.command(create(3, (FLOAT, len(LOG_SPECS))), 0.0)[2] == errno.ENOENT, "no such variable"
    assert blocks.command(create(4, *[(FLOAT, X)] * 7), 0.0)[2] == errno.E2BIG, "28 bytes do not fit in a packet"
    assert blocks.command(create(5, (0x0F, X)), 0.0)[2] == errno.ENOEXEC, "no such type"
    assert blocks.command(create(9, (FLOAT, X), command=CMD_APPEND_BLOCK_V2), 0.0)[2] == errno.ENOENT
    for block_id in range(6, 6 + 15):
        blocks.command(create(block_id, (FLOAT, X)), 0.0)
    assert blocks.command(create(30, (FLOAT, X)), 0.0)[2] == errno.ENOMEM, "16 blocks at most"
    assert blocks.command(bytes((CMD_RESET_LOGGING,)), 0.0) == bytes((CMD_RESET_LOGGING, 0, 0)) and not blocks.blocks
    assert blocks.command(b"\x63", 0.0) is None, "unknown command"
    with pytest.raises(MalformedPacket):
        blocks.command(bytes((CMD_CREATE_BLOCK_V2, 1, FLOAT, X)), 0.0)  # half a variable
