"""Write a flight log: one MCAP file with JSON messages on four topics, and Foxglove's scene beside them.

Beside the four FlySafe topics, every tick is also written on the Foxglove
topics of :mod:`gcs.foxglove.topics` (``foxglove.SceneUpdate`` and
``foxglove.PosesInFrame`` in protobuf, the plot metrics in JSON), so the file
replays in Foxglove's 3D panel; ``foxglove=False`` leaves them out.

The writer flushes a chunk to disk at least every ``flush_interval_s`` of
mission time (and after the mission and summary messages), so a crash loses at
most that much; :func:`gcs.log.reader.read_flight_log` reads such a cut-off
file up to its last complete chunk.
"""

from __future__ import annotations

import importlib.util
import json
import logging
import math
from collections.abc import Mapping
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import IO, Any, Protocol, Self

from mcap.writer import CompressionType, Writer

from gcs.config.models import MissionConfig
from gcs.config.public import public_record
from gcs.foxglove.channels import ChannelSpec, foxglove_channels
from gcs.foxglove.ticks import TickEncoder
from gcs.log.errors import FlightLogError
from gcs.log.jsonvalue import json_value
from gcs.log.records import TickRecord
from gcs.log.schemas import (
    EVENT_TOPIC,
    FORMAT_NAME,
    FORMAT_VERSION,
    MESSAGE_ENCODING,
    METADATA_NAME,
    METRICS_TOPIC,
    MISSION_TOPIC,
    POSES_TOPIC,
    SCENE_TOPIC,
    SCHEMA_ENCODING,
    SUMMARY_TOPIC,
    TICK_TOPIC,
    TOPIC_SCHEMAS,
    schema_bytes,
)

log = logging.getLogger(__name__)

_MAX_LOG_TIME_NS = 2**64 - 1


class LoggableEvent(Protocol):
    """Anything with a time and a JSON-ready record (see :mod:`drivers.events`)."""

    @property
    def time_s(self) -> float: ...

    def to_record(self) -> dict[str, Any]: ...


def _software_version() -> str:
    try:
        return version("flysafe")
    except PackageNotFoundError:
        return "unknown"


def _best_compression() -> CompressionType:
    """zstd when the optional ``zstandard`` package is installed, else none."""
    return CompressionType.ZSTD if importlib.util.find_spec("zstandard") is not None else CompressionType.NONE


def _strict_json_bytes(value: Any) -> bytes:
    return json.dumps(value, separators=(",", ":"), allow_nan=False, ensure_ascii=False, check_circular=False).encode("utf-8")


def encode_message(value: Any) -> bytes:
    """``value`` as compact strict-JSON UTF-8 bytes (non-finite floats as null)."""
    return _strict_json_bytes(json_value(value))


class FlightLogWriter:
    """Writes one mission's flight log to ``path`` (parent directories are created).

    Use as a context manager, or call :meth:`close` when done::

        with FlightLogWriter(path, mission) as flight_log:
            flight_log.write_tick(record)
            flight_log.write_event(event)
            flight_log.write_summary({"steps": 812}, time_s=81.2)

    Log times are the mission clock's seconds in nanoseconds. A time that is
    NaN, infinite or negative is logged at the previous message's time (and
    counted in :attr:`bad_time_count`). I/O failures raise :class:`FlightLogError`.
    """

    def __init__(
        self,
        path: str | Path,
        mission: MissionConfig,
        *,
        start_time_s: float = 0.0,
        flush_interval_s: float = 1.0,
        chunk_size_bytes: int = 256 * 1024,
        foxglove: bool = True,
    ) -> None:
        if not flush_interval_s > 0:
            raise ValueError(f"flush_interval_s must be > 0, got {flush_interval_s}")
        self.path = Path(path)
        self._flush_interval_ns = int(flush_interval_s * 1e9)
        self._last_time_ns = 0
        self._last_flush_ns = 0
        self._sequence: dict[int, int] = {}
        self._closed = False
        self.tick_count = 0
        self.event_count = 0
        self.bad_time_count = 0
        self.summary_written = False
        self.foxglove_errors = 0
        """Ticks whose Foxglove messages could not be encoded (the tick itself is still logged)."""
        self._foxglove = TickEncoder(mission) if foxglove else None
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._stream: IO[bytes] = open(self.path, "wb")  # noqa: SIM115 - the writer owns the stream until close()
        except OSError as error:
            raise FlightLogError(f"{self.path}: cannot create the flight log: {error.strerror or error}") from error
        try:
            self._writer = Writer(self._stream, chunk_size=chunk_size_bytes, compression=_best_compression())
            self._writer.start(profile="", library=f"flysafe {_software_version()}")
            self._channels = {
                topic: self._writer.register_channel(
                    topic=topic,
                    message_encoding=MESSAGE_ENCODING,
                    schema_id=self._writer.register_schema(name=str(schema["title"]), encoding=SCHEMA_ENCODING, data=schema_bytes(schema)),
                )
                for topic, schema in TOPIC_SCHEMAS.items()
            }
            if self._foxglove is not None:
                for spec in foxglove_channels(self._foxglove.vehicle_ids):
                    self._channels[spec.topic] = self._register(spec)
            self._writer.add_metadata(
                METADATA_NAME,
                {"format": FORMAT_NAME, "format_version": str(FORMAT_VERSION), "mission_name": mission.name},
            )
            self._write(MISSION_TOPIC, public_record(mission), start_time_s)  # no password in a file that gets shared
            self.flush()
        except BaseException:
            self._stream.close()
            raise

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        return self._closed

    def write_tick(self, record: TickRecord) -> None:
        """Log one loop tick at ``record.time_s``."""
        if not isinstance(record, TickRecord):
            raise TypeError(f"write_tick expects a TickRecord, got {type(record).__name__}")
        self._check_open()
        time_ns = self._log_time_ns(record.time_s)  # once: a bad time is counted and warned about once per tick
        self._write_at(TICK_TOPIC, _strict_json_bytes(record.to_json_dict()), time_ns)
        self.tick_count += 1
        if self._foxglove is not None:
            self._write_foxglove(self._foxglove, record, time_ns)

    def _write_foxglove(self, encoder: TickEncoder, record: TickRecord, time_ns: int) -> None:
        try:
            messages = encoder.encode(record)
        except ValueError as error:  # a tick of other vehicles than the mission's: the JSON tick has it all
            self.foxglove_errors += 1
            if self.foxglove_errors == 1:
                log.warning("%s: the Foxglove scene of a tick could not be encoded (%s); the tick itself is logged", self.path, error)
            return
        self._write_at(SCENE_TOPIC, messages.scene, time_ns)
        self._write_at(POSES_TOPIC, messages.poses, time_ns)
        self._write_at(METRICS_TOPIC, messages.metrics, time_ns)

    def _register(self, spec: ChannelSpec) -> int:
        schema_id = self._writer.register_schema(name=spec.schema_name, encoding=spec.schema_encoding, data=spec.schema_data)
        return self._writer.register_channel(
            topic=spec.topic, message_encoding=spec.message_encoding, schema_id=schema_id, metadata=dict(spec.metadata)
        )

    def write_event(self, event: LoggableEvent) -> None:
        """Log one event (its ``to_record()`` dict) at ``event.time_s``."""
        self._write(EVENT_TOPIC, event.to_record(), event.time_s)
        self.event_count += 1

    def write_summary(self, summary: Mapping[str, Any], time_s: float) -> None:
        """Log the mission's outcome; normally once, at the end."""
        if self.summary_written:
            log.warning("%s: a second summary was written; readers keep the last", self.path)
        self._write(SUMMARY_TOPIC, dict(summary), time_s)
        self.summary_written = True
        self.flush()

    def flush(self) -> None:
        """Write everything buffered so far to the file."""
        self._check_open()
        try:
            self._writer.flush()
        except OSError as error:
            raise FlightLogError(f"{self.path}: cannot write the flight log: {error.strerror or error}") from error
        self._last_flush_ns = self._last_time_ns

    def close(self) -> None:
        """Finish the file (indexes and footer) and close it. Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
        except OSError as error:
            raise FlightLogError(f"{self.path}: cannot finish the flight log: {error.strerror or error}") from error
        finally:
            self._stream.close()
        log.info("flight log %s: %d ticks, %d events", self.path, self.tick_count, self.event_count)

    def _check_open(self) -> None:
        if self._closed:
            raise FlightLogError(f"{self.path}: the flight log is closed")

    def _log_time_ns(self, time_s: float) -> int:
        try:
            seconds = float(time_s)
        except (TypeError, ValueError):
            seconds = math.nan
        if not (math.isfinite(seconds) and seconds >= 0):
            self.bad_time_count += 1
            log.warning("%s: message time %r is not a finite time >= 0; logged at the previous time", self.path, time_s)
            return self._last_time_ns
        return min(round(seconds * 1e9), _MAX_LOG_TIME_NS)

    def _write(self, topic: str, payload: Any, time_s: float) -> None:
        self._write_bytes(topic, encode_message(payload), time_s)

    def _write_bytes(self, topic: str, data: bytes, time_s: float) -> None:
        self._check_open()
        self._write_at(topic, data, self._log_time_ns(time_s))

    def _write_at(self, topic: str, data: bytes, time_ns: int) -> None:
        channel_id = self._channels[topic]
        sequence = self._sequence.get(channel_id, 0)
        self._sequence[channel_id] = sequence + 1
        try:
            self._writer.add_message(
                channel_id=channel_id, log_time=time_ns, publish_time=time_ns, data=data, sequence=sequence & 0xFFFFFFFF
            )
        except OSError as error:
            raise FlightLogError(f"{self.path}: cannot write the flight log: {error.strerror or error}") from error
        self._last_time_ns = max(self._last_time_ns, time_ns)
        if self._last_time_ns - self._last_flush_ns >= self._flush_interval_ns:
            self.flush()
