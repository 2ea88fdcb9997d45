"""Every message of an MCAP file, whatever its topic, read front to back and tolerant of damage.

:func:`scan_mcap` keeps going past a damaged chunk (counted) and stops at a
cut-off record, so a file a crash left behind still gives everything up to
its last whole chunk. :class:`McapScan` says what was found: the messages
with their channel and schema, whether the file ended with its summary
section and footer, and how much was lost.
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Schema, Statistics
from mcap.stream_reader import StreamReader, breakup_chunk

from gcs.log.errors import FlightLogError

log = logging.getLogger(__name__)

MCAP_MAGIC = b"\x89MCAP0\r\n"


@dataclass(frozen=True)
class RawMessage:
    """One message as stored: its topic, encodings, schema, log time and bytes."""

    topic: str
    message_encoding: str
    schema_name: str
    schema_encoding: str
    log_time_ns: int
    data: bytes
    schema_data: bytes = b""

    @property
    def log_time_s(self) -> float:
        return self.log_time_ns / 1e9


@dataclass
class McapScan:
    """What :func:`scan_mcap` read from one file."""

    path: Path
    messages: list[RawMessage] = field(default_factory=list)
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    has_summary_section: bool = False
    """The file reached its data end and carries a summary section (statistics, indexes)."""
    has_footer: bool = False
    damaged_chunks: int = 0
    orphan_messages: int = 0
    """Messages on a channel the file never declared (skipped)."""
    stop_reason: str = ""
    """Why reading stopped before the footer ("" when it reached it)."""

    @property
    def complete(self) -> bool:
        return self.has_footer and self.damaged_chunks == 0 and self.orphan_messages == 0

    @property
    def truncated(self) -> bool:
        return not self.has_footer

    def topic_counts(self) -> Counter[str]:
        return Counter(message.topic for message in self.messages)

    def last_time_s(self) -> float:
        """The latest log time read, seconds (0 for a file without messages)."""
        return max((message.log_time_ns for message in self.messages), default=0) / 1e9


class _Scanner:
    def __init__(self, scan: McapScan) -> None:
        self.scan = scan

    def take(self, record: object) -> None:
        scan = self.scan
        if isinstance(record, Chunk):
            try:
                inner = breakup_chunk(record, validate_crc=True)
            except Exception as error:  # noqa: BLE001 - a damaged chunk (CRC, zstd, struct...): count it, keep reading
                scan.damaged_chunks += 1
                log.warning("%s: a damaged chunk was skipped (%s: %s)", scan.path, type(error).__name__, error)
                return
            for item in inner:
                self.take(item)
        elif isinstance(record, Schema):
            scan.schemas[record.id] = record
        elif isinstance(record, Channel):
            scan.channels[record.id] = record
        elif isinstance(record, Message):
            self._message(record)
        elif isinstance(record, (DataEnd, Statistics)):
            scan.has_summary_section = scan.has_summary_section or isinstance(record, Statistics)
        elif isinstance(record, Footer):
            scan.has_footer = True

    def _message(self, message: Message) -> None:
        scan = self.scan
        channel = scan.channels.get(message.channel_id)
        if channel is None:
            scan.orphan_messages += 1
            return
        schema = scan.schemas.get(channel.schema_id)
        scan.messages.append(
            RawMessage(
                topic=channel.topic,
                message_encoding=channel.message_encoding,
                schema_name=schema.name if schema is not None else "",
                schema_encoding=schema.encoding if schema is not None else "",
                log_time_ns=message.log_time,
                data=bytes(message.data),
                schema_data=schema.data if schema is not None else b"",
            )
        )


def open_log_file(path: Path) -> IO[bytes]:
    """``path`` opened for reading, or :class:`FlightLogError` saying why not."""
    try:
        return open(path, "rb")
    except FileNotFoundError as error:
        raise FlightLogError(f"{path}: file not found") from error
    except IsADirectoryError as error:
        raise FlightLogError(f"{path}: is a directory, expected a log file") from error
    except OSError as error:
        raise FlightLogError(f"{path}: cannot read: {error.strerror or error}") from error


def scan_mcap(path: str | Path) -> McapScan:
    """Every message of the MCAP file at ``path``; :class:`FlightLogError` for a missing or non-MCAP file."""
    log_path = Path(path)
    scan = McapScan(log_path)
    scanner = _Scanner(scan)
    with open_log_file(log_path) as stream:
        if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise FlightLogError(f"{log_path}: not an MCAP file (it does not begin with the MCAP magic bytes)")
        stream.seek(0)
        try:
            for record in StreamReader(stream, emit_chunks=True).records:
                scanner.take(record)
        except Exception as error:  # noqa: BLE001 - a cut-off or damaged file fails in many ways: keep what was read
            scan.stop_reason = f"{type(error).__name__}: {error}"
            log.info("%s: stopped reading at a damaged or cut-off record (%s)", log_path, scan.stop_reason)
    if not scan.has_footer and not scan.stop_reason:
        scan.stop_reason = "the file ends without a footer"
    return scan
