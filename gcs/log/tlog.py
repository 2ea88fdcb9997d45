"""Read a MAVLink telemetry log (``.tlog``, as :class:`drivers.mavlink.tlog.TlogWriter` writes it) into a summary.

A record is an 8-byte big-endian timestamp (microseconds since the Unix
epoch) and one MAVLink 1 or 2 frame. Each frame is decoded with pymavlink's
ArduPilot dialect (a superset of common); a frame that fails its checksum or
length is counted as malformed and reading resynchronises on the next
frame start, a frame of a message this dialect does not know is counted as
unknown, and a record cut off at the end marks the log as truncated.
"""

from __future__ import annotations

import struct
from collections import Counter
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.log.errors import FlightLogError
from gcs.log.raw import open_log_file

_TIMESTAMP = struct.Struct(">Q")
_V1_MARKER = 0xFE
_V2_MARKER = 0xFD
_V2_SIGNED = 0x01
_SIGNATURE_BYTES = 13
_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
_GCS_TYPE = mavlink.MAV_TYPE_GCS
_PLAUSIBLE_UNIX_US = (946_684_800_000_000, 4_102_444_800_000_000)  # 2000 .. 2100


@dataclass
class SystemInfo:
    """One MAVLink system/component seen in the log."""

    system_id: int
    component_id: int
    messages: int = 0
    autopilot: str = ""
    vehicle_type: str = ""

    @property
    def is_gcs(self) -> bool:
        return self.vehicle_type == "GCS"


@dataclass
class TlogSummary:
    """What one ``.tlog`` holds: systems, message counts by type, time span, modes and arming seen."""

    path: Path
    messages: int = 0
    by_type: Counter[str] = field(default_factory=Counter)
    systems: dict[tuple[int, int], SystemInfo] = field(default_factory=dict)
    first_time_us: int | None = None
    last_time_us: int | None = None
    modes: dict[int, list[str]] = field(default_factory=dict)
    """Per system, each mode in the order it began (a repeat of the current mode is not listed)."""
    arming: dict[int, list[tuple[float, bool]]] = field(default_factory=dict)
    """Per system, (seconds since the log began, armed) at the start and at every change."""
    malformed: int = 0
    unknown: int = 0
    truncated: bool = False
    records: dict[str, list[tuple[float, dict[str, Any]]]] = field(default_factory=dict)
    """With ``keep_messages``: per message type, (Unix time in seconds, fields) of every message."""

    @property
    def span_s(self) -> float:
        if self.first_time_us is None or self.last_time_us is None:
            return 0.0
        return (self.last_time_us - self.first_time_us) / 1e6

    @property
    def whole(self) -> bool:
        return not self.truncated and self.malformed == 0


def _enum_name(enum: str, value: int, prefix: str) -> str:
    entry = mavlink.enums.get(enum, {}).get(value)
    return entry.name.removeprefix(prefix) if entry is not None else str(value)


class _Reader:
    def __init__(self, summary: TlogSummary, keep_messages: bool) -> None:
        self.summary = summary
        self.keep_messages = keep_messages
        self.mav = mavlink.MAVLink(None)
        self.armed: dict[int, bool] = {}

    def frame_length(self, data: bytes, start: int) -> int | None:
        """The length of the frame starting at ``start``, None when ``data`` ends before its header does."""
        marker = data[start]
        if marker == _V2_MARKER:
            if len(data) < start + 3:
                return None
            signed = data[start + 2] & _V2_SIGNED
            return 12 + data[start + 1] + (_SIGNATURE_BYTES if signed else 0)
        if len(data) < start + 2:
            return None
        return 8 + data[start + 1]

    def resync(self, data: bytes, after: int) -> int:
        """The next record start: 8 bytes before the next frame marker past ``after`` (or the end)."""
        for index in range(after + 1, len(data)):
            if data[index] in (_V1_MARKER, _V2_MARKER) and index >= 8:
                return index - 8
        return len(data)

    def read(self, data: bytes) -> None:
        summary = self.summary
        position = 0
        while position < len(data):
            start = position + _TIMESTAMP.size
            if start >= len(data):
                summary.truncated = True
                return
            (time_us,) = _TIMESTAMP.unpack_from(data, position)
            if data[start] not in (_V1_MARKER, _V2_MARKER) or not _PLAUSIBLE_UNIX_US[0] <= time_us <= _PLAUSIBLE_UNIX_US[1]:
                summary.malformed += 1
                position = self.resync(data, start)
                continue
            length = self.frame_length(data, start)
            if length is None or start + length > len(data):
                summary.truncated = True
                return
            self.frame(bytes(data[start : start + length]), time_us)
            position = start + length

    def frame(self, frame: bytes, time_us: int) -> None:
        summary = self.summary
        try:
            message = self.mav.decode(bytearray(frame))
        except Exception as error:  # noqa: BLE001 - pymavlink raises MAVError, struct.error and more on a bad frame
            if "unknown MAVLink message ID" in str(error):
                summary.unknown += 1
            else:
                summary.malformed += 1
            return
        summary.messages += 1
        summary.first_time_us = time_us if summary.first_time_us is None else min(summary.first_time_us, time_us)
        summary.last_time_us = time_us if summary.last_time_us is None else max(summary.last_time_us, time_us)
        summary.by_type[message.get_type()] += 1
        if self.keep_messages:
            fields = {
                "system_id": message.get_srcSystem(),
                "component_id": message.get_srcComponent(),
                **{name: _json_field(value) for name, value in message.to_dict().items() if name != "mavpackettype"},
            }
            summary.records.setdefault(message.get_type(), []).append((time_us / 1e6, fields))
        key = (message.get_srcSystem(), message.get_srcComponent())
        system = summary.systems.setdefault(key, SystemInfo(*key))
        system.messages += 1
        if message.get_type() == "HEARTBEAT":
            self.heartbeat(message, system, time_us)

    def heartbeat(self, message: mavlink.MAVLink_heartbeat_message, system: SystemInfo, time_us: int) -> None:
        summary = self.summary
        system.autopilot = _enum_name("MAV_AUTOPILOT", message.autopilot, "MAV_AUTOPILOT_")
        system.vehicle_type = _enum_name("MAV_TYPE", message.type, "MAV_TYPE_")
        if message.type == _GCS_TYPE:
            return
        system_id = system.system_id
        mode = mavutil.mode_string_v10(message)
        modes = summary.modes.setdefault(system_id, [])
        if not modes or modes[-1] != mode:
            modes.append(mode)
        armed = bool(message.base_mode & _ARMED)
        if self.armed.get(system_id) != armed:
            self.armed[system_id] = armed
            start_us = summary.first_time_us if summary.first_time_us is not None else time_us
            summary.arming.setdefault(system_id, []).append(((time_us - start_us) / 1e6, armed))


def _json_field(value: Any) -> Any:
    """A MAVLink field as a CSV-ready value: text fields stay text, byte arrays become hex."""
    if isinstance(value, (bytes, bytearray)):
        return value.hex()
    return value


def read_tlog(path: str | Path, *, keep_messages: bool = False) -> TlogSummary:
    """The summary of the ``.tlog`` at ``path`` (with every message's fields if ``keep_messages``);
    :class:`FlightLogError` for a missing file or one with no MAVLink in it."""
    log_path = Path(path)
    with open_log_file(log_path) as stream:
        data = stream.read()
    summary = TlogSummary(log_path)
    _Reader(summary, keep_messages).read(data)
    if summary.messages == 0 and data:
        raise FlightLogError(f"{log_path}: not a MAVLink telemetry log (no MAVLink frame could be read)")
    return summary


def _utc(time_us: int) -> str:
    return datetime.fromtimestamp(time_us / 1e6, UTC).strftime("%Y-%m-%d %H:%M:%S UTC")


def tlog_condition(summary: TlogSummary) -> str:
    """One sentence: read whole, or truncated / damaged with what could be read."""
    read = f"read {summary.messages:,} messages over {summary.span_s:.1f} s"
    problems = [word for word, present in (("truncated", summary.truncated), ("damaged", summary.malformed > 0)) if present]
    if not problems:
        return f"{summary.path}: read whole, {summary.messages:,} messages over {summary.span_s:.1f} s"
    details = [read]
    if summary.malformed:
        details.append(f"{summary.malformed} malformed frame{'s' if summary.malformed != 1 else ''} skipped")
    if summary.truncated:
        details.append("the last record is cut off")
    return f"{summary.path} is {' and '.join(problems)}: " + "; ".join(details)


def format_tlog_summary(summary: TlogSummary) -> str:
    """The summary as the lines ``flysafe log FILE.tlog`` prints."""
    lines = [f"{summary.path}: MAVLink telemetry log, {summary.messages:,} messages over {summary.span_s:.1f} s"]
    if summary.first_time_us is not None and summary.last_time_us is not None:
        lines.append(f"time         {_utc(summary.first_time_us)} to {_utc(summary.last_time_us)}")
    for (system_id, component_id), system in sorted(summary.systems.items()):
        what = f"{system.autopilot} {system.vehicle_type}".strip() if system.vehicle_type else "no heartbeat"
        if system.is_gcs:
            what = "ground station"
        lines.append(f"system       {system_id} component {component_id}: {what}, {system.messages:,} messages")
    counts = ", ".join(f"{name} {count:,}" for name, count in summary.by_type.most_common())
    lines.append(f"messages     {counts or 'none'}")
    for system_id, modes in sorted(summary.modes.items()):
        lines.append(f"modes        system {system_id}: {' -> '.join(modes)}")
    for system_id, changes in sorted(summary.arming.items()):
        seen = ", ".join(f"{'armed' if armed else 'disarmed'} at +{time_s:.1f} s" for time_s, armed in changes)
        lines.append(f"arming       system {system_id}: {seen}")
    lines.append(f"link errors  {summary.malformed} malformed, {summary.unknown} unknown message ids")
    return "\n".join(lines)
