"""Telemetry logs (``.tlog``): every MAVLink frame, in and out, as MAVProxy and QGC write them.

Each record is an 8-byte big-endian timestamp, microseconds since the Unix
epoch (the two low bits cleared, as pymavlink writes them), followed by the
raw frame. ``pymavlink.mavutil.mavlink_connection(path)``, MAVProxy,
MAVExplorer and QGroundControl read the file as it is.
"""

from __future__ import annotations

import logging
import re
import struct
import time
from pathlib import Path

log = logging.getLogger(__name__)

_TIMESTAMP = struct.Struct(">Q")


class TlogWriter:
    """Appends frames to one ``.tlog`` file."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "ab")  # noqa: SIM115 - kept open for the link's life, closed by close()
        self.frames = 0

    def write(self, frame: bytes, time_unix_s: float | None = None) -> None:
        if self._file.closed:
            return
        usec = int((time.time() if time_unix_s is None else time_unix_s) * 1e6) & ~3
        self._file.write(_TIMESTAMP.pack(usec))
        self._file.write(frame)
        self.frames += 1

    def flush(self) -> None:
        if not self._file.closed:
            self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()


def tlog_path_next_to(flight_log_path: str | Path, address: str) -> Path:
    """``<flight log stem>-<address>.tlog`` beside the flight log (one file per link)."""
    flight_log = Path(flight_log_path)
    label = re.sub(r"[^A-Za-z0-9.]+", "_", address).strip("_")
    return flight_log.with_name(f"{flight_log.stem}-{label}.tlog")
