"""Read a flight log back: the mission, every tick, every event, the summary.

The file is read front to back, so a log cut short by a crash (no footer, a
half-written last chunk) still gives everything up to its last whole chunk;
:attr:`FlightLog.complete` tells the two apart. A message that cannot be
decoded is counted in :attr:`FlightLog.dropped_messages` and skipped.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.records import Channel, Message, Schema

from gcs.config.models import MissionConfig
from gcs.config.public import config_of_public_record
from gcs.log.errors import FlightLogError
from gcs.log.raw import McapWalker
from gcs.log.records import TickRecord, TickRecordFormatError
from gcs.log.schemas import EVENT_TOPIC, FORMAT_VERSION, METADATA_NAME, MISSION_TOPIC, SUMMARY_TOPIC, TICK_TOPIC

log = logging.getLogger(__name__)


@dataclass
class FlightLog:
    """The content of one flight log file."""

    path: Path
    mission: dict[str, Any]
    ticks: list[TickRecord]
    events: list[dict[str, Any]]
    summary: dict[str, Any] | None
    complete: bool = True
    """False when the file ends early (the writer never closed it)."""
    dropped_messages: int = 0
    """Messages that could not be decoded and were skipped."""
    warnings: list[str] = field(default_factory=list)
    message_count: int = 0
    """Messages read, on every topic (the mission, ticks, events, the summary, other tools' topics)."""
    last_time_s: float = 0.0
    """The latest log time read, seconds of mission time."""
    has_summary_section: bool = True
    """The file carries its MCAP summary section (statistics and indexes, written on close)."""
    damaged_chunks: int = 0
    """Chunks that failed their checksum or decompression, skipped whole (their messages are not counted)."""

    @property
    def vehicle_ids(self) -> tuple[str, ...]:
        if self.ticks:
            return self.ticks[0].vehicle_ids
        return tuple(str(vehicle.get("id", "")) for vehicle in self.mission.get("vehicles", []))

    def times_s(self) -> np.ndarray:
        """(T,) the time of every tick."""
        return np.array([tick.time_s for tick in self.ticks], dtype=float)

    def positions_array(self) -> np.ndarray:
        """(T, N, 3) every tick's vehicle positions; (0, N, 3) for a log without ticks."""
        return self._stacked("positions_m")

    def velocities_array(self) -> np.ndarray:
        """(T, N, 3) every tick's vehicle velocities."""
        return self._stacked("velocities_mps")

    def mission_config(self) -> MissionConfig:
        """The mission as a :class:`MissionConfig` again."""
        try:
            return config_of_public_record(self.mission)
        except ValueError as error:
            raise FlightLogError(f"{self.path}: the logged mission is not a valid mission config: {error}") from error

    def _stacked(self, name: str) -> np.ndarray:
        if not self.ticks:
            return np.empty((0, len(self.vehicle_ids), 3))
        counts = {tick.vehicle_count for tick in self.ticks}
        if len(counts) != 1:
            raise FlightLogError(f"{self.path}: the vehicle count changes between ticks ({sorted(counts)}); cannot stack")
        return np.stack([getattr(tick, name) for tick in self.ticks])


class _Collector(McapWalker):
    """Sorts the messages of one file into a :class:`FlightLog`."""

    def __init__(self, path: Path) -> None:
        super().__init__(path)
        self.mission: dict[str, Any] | None = None
        self.ticks: list[TickRecord] = []
        self.events: list[dict[str, Any]] = []
        self.summary: dict[str, Any] | None = None
        self.dropped = 0
        self.warnings: list[str] = []
        self.message_count = 0
        self.last_time_ns = 0

    @property
    def complete(self) -> bool:
        return self.has_footer and not self.stop_reason

    def on_damaged_chunk(self, reason: str) -> None:
        self._warn(reason)

    def on_orphan(self, message: Message) -> None:
        self._drop(f"a message on unknown channel {message.channel_id} was skipped")

    def _drop(self, reason: str) -> None:
        self.dropped += 1
        self._warn(reason)

    def _warn(self, reason: str) -> None:
        if len(self.warnings) < 20:
            self.warnings.append(reason)
        log.warning("%s: %s", self.path, reason)

    def on_message(self, channel: Channel, schema: Schema | None, message: Message) -> None:
        self.message_count += 1
        self.last_time_ns = max(self.last_time_ns, message.log_time)
        if channel.topic not in (MISSION_TOPIC, TICK_TOPIC, EVENT_TOPIC, SUMMARY_TOPIC):
            return  # a topic this reader does not know; other tools may add their own
        try:
            payload = json.loads(message.data)
        except (UnicodeDecodeError, ValueError) as error:
            self._drop(f"{channel.topic} message at {message.log_time} ns is not JSON ({error})")
            return
        if channel.topic == TICK_TOPIC:
            if not isinstance(payload, dict):
                self._drop(f"{channel.topic} message at {message.log_time} ns is not a JSON object")
                return
            try:
                self.ticks.append(TickRecord.from_json_dict(payload))
            except (TickRecordFormatError, ValueError) as error:
                self._drop(f"{channel.topic} message at {message.log_time} ns: {error}")
            return
        if not isinstance(payload, dict):
            self._drop(f"{channel.topic} message at {message.log_time} ns is not a JSON object")
        elif channel.topic == MISSION_TOPIC:
            self.mission = payload
        elif channel.topic == EVENT_TOPIC:
            self.events.append(payload)
        else:
            self.summary = payload

    def result(self) -> FlightLog:
        topics = sorted({channel.topic for channel in self.channels.values()})
        if MISSION_TOPIC not in topics:
            shown = ", ".join(topics) if topics else "none"
            raise FlightLogError(f"{self.path}: not a FlySafe flight log (no {MISSION_TOPIC} topic; topics found: {shown})")
        if self.mission is None:
            raise FlightLogError(f"{self.path}: the flight log has no mission message")
        identity = self.metadata.get(METADATA_NAME, {})
        version = identity.get("format_version", "")
        if version.isdigit() and int(version) > FORMAT_VERSION:
            self.warnings.append(f"written by a newer format version ({version} > {FORMAT_VERSION}); some fields may be missed")
        if not self.complete:
            self.warnings.append("the file ends early (the writer did not close it); read up to the last whole chunk")
        return FlightLog(
            path=self.path,
            mission=self.mission,
            ticks=self.ticks,
            events=self.events,
            summary=self.summary,
            complete=self.complete,
            dropped_messages=self.dropped,
            warnings=self.warnings,
            message_count=self.message_count,
            last_time_s=self.last_time_ns / 1e9,
            has_summary_section=self.has_summary_section,
            damaged_chunks=self.damaged_chunks,
        )


def read_flight_log(path: str | Path) -> FlightLog:
    """Read a flight log written by :class:`gcs.log.writer.FlightLogWriter`.

    Raises :class:`FlightLogError` for a missing file, a file that is not
    MCAP, or an MCAP file that is not a FlySafe flight log.
    """
    collector = _Collector(Path(path))
    collector.walk()
    return collector.result()
