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

from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema, Statistics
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


class McapWalker:
    """Walks the records of one MCAP file front to back, tolerant of damage; subclasses take the messages.

    A damaged chunk (CRC, compression, structure) is counted and skipped, and
    reading stops at a cut-off or damaged record outside a chunk, keeping what
    was read: :attr:`stop_reason` says why it stopped before the footer. Each
    message on a declared channel goes to :meth:`on_message`, one on a channel
    the file never declared to :meth:`on_orphan`.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.has_summary_section = False
        """The file reached its data end and carries a summary section (statistics, indexes)."""
        self.has_footer = False
        self.damaged_chunks = 0
        self.stop_reason = ""
        """Why reading stopped before the footer ("" when it reached it)."""

    def walk(self) -> None:
        """Read the whole file; :class:`FlightLogError` for a missing or non-MCAP file."""
        with open_log_file(self.path) as stream:
            if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                raise FlightLogError(f"{self.path}: not an MCAP file (it does not begin with the MCAP magic bytes)")
            stream.seek(0)
            try:
                for record in StreamReader(stream, emit_chunks=True).records:
                    self._take(record)
            except Exception as error:  # noqa: BLE001 - a cut-off or damaged file fails in many ways: keep what was read
                self.stop_reason = f"{type(error).__name__}: {error}"
                log.info("%s: stopped reading at a damaged or cut-off record (%s)", self.path, self.stop_reason)
        if not self.has_footer and not self.stop_reason:
            self.stop_reason = "the file ends without a footer"

    def on_message(self, channel: Channel, schema: Schema | None, message: Message) -> None:
        """A message on a declared channel (``schema`` None when the channel names none the file holds)."""

    def on_orphan(self, message: Message) -> None:
        """A message on a channel the file never declared."""

    def on_damaged_chunk(self, reason: str) -> None:
        """A chunk that could not be read was skipped (already counted in :attr:`damaged_chunks`)."""
        log.warning("%s: %s", self.path, reason)

    def _take(self, record: object) -> None:
        if isinstance(record, Chunk):
            try:
                inner = breakup_chunk(record, validate_crc=True)
            except Exception as error:  # noqa: BLE001 - a damaged chunk (CRC, zstd, struct, decode...): count it, keep reading
                self.damaged_chunks += 1
                self.on_damaged_chunk(f"a damaged chunk was skipped ({type(error).__name__}: {error})")
                return
            for item in inner:
                self._take(item)
        elif isinstance(record, Schema):
            self.schemas[record.id] = record
        elif isinstance(record, Channel):
            self.channels[record.id] = record
        elif isinstance(record, Metadata):
            self.metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Message):
            channel = self.channels.get(record.channel_id)
            if channel is None:
                self.on_orphan(record)
            else:
                self.on_message(channel, self.schemas.get(channel.schema_id), record)
        elif isinstance(record, Statistics):
            self.has_summary_section = True
        elif isinstance(record, Footer):
            self.has_footer = True


class _Scanner(McapWalker):
    """Keeps every message as a :class:`RawMessage`."""

    def __init__(self, path: Path) -> None:
        super().__init__(path)
        self.messages: list[RawMessage] = []
        self.orphan_messages = 0

    def on_message(self, channel: Channel, schema: Schema | None, message: Message) -> None:
        self.messages.append(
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

    def on_orphan(self, message: Message) -> None:
        self.orphan_messages += 1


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
    scanner = _Scanner(Path(path))
    scanner.walk()
    return McapScan(
        path=scanner.path,
        messages=scanner.messages,
        schemas=scanner.schemas,
        channels=scanner.channels,
        has_summary_section=scanner.has_summary_section,
        has_footer=scanner.has_footer,
        damaged_chunks=scanner.damaged_chunks,
        orphan_messages=scanner.orphan_messages,
        stop_reason=scanner.stop_reason,
    )
