"""Whether a log was read whole, and if not, what could be read: one sentence for the operator.

``logs/x.mcap is truncated: read 4,120 messages up to t=41.2 s; the summary section is missing``
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from gcs.log.raw import McapScan
from gcs.log.reader import FlightLog


@dataclass(frozen=True)
class LogCondition:
    """``whole`` when nothing is missing; else ``sentence`` says what is and what was read."""

    whole: bool
    sentence: str
    notes: tuple[str, ...] = ()
    """Things worth knowing that are not damage (e.g. no mission summary)."""


def _read_part(messages: int, last_time_s: float) -> str:
    return f"read {messages:,} message{'s' if messages != 1 else ''} up to t={last_time_s:.1f} s"


def _describe(path: Path, truncated: bool, summary_section: bool, lost: int, lost_chunks: int, messages: int, last_time_s: float) -> str:
    problems: list[str] = []
    if truncated:
        problems.append("truncated")
    if lost or lost_chunks:
        problems.append("damaged")
    if not problems:
        return f"{path}: read whole, {messages:,} messages up to t={last_time_s:.1f} s"
    details = [_read_part(messages, last_time_s)]
    if lost_chunks:
        details.append(f"{lost_chunks} damaged chunk{'s' if lost_chunks != 1 else ''} skipped")
    if lost:
        details.append(f"{lost} message{'s' if lost != 1 else ''} could not be read")
    if truncated and not summary_section:
        details.append("the summary section is missing")
    elif truncated:
        details.append("the footer is missing")
    return f"{path} is {' and '.join(problems)}: " + "; ".join(details)


def flight_log_condition(flight_log: FlightLog) -> LogCondition:
    """The condition of a FlySafe flight log read by :func:`gcs.log.reader.read_flight_log`."""
    lost = flight_log.dropped_messages
    chunks = flight_log.damaged_chunks
    truncated = not flight_log.complete
    sentence = _describe(
        flight_log.path, truncated, flight_log.has_summary_section, lost, chunks, flight_log.message_count, flight_log.last_time_s
    )
    notes = () if flight_log.summary is not None else ("no mission summary: the mission did not end normally",)
    return LogCondition(whole=not truncated and lost == 0 and chunks == 0, sentence=sentence, notes=notes)


def scan_condition(scan: McapScan) -> LogCondition:
    """The condition of any MCAP file read by :func:`gcs.log.raw.scan_mcap`."""
    lost = scan.orphan_messages
    sentence = _describe(
        scan.path, scan.truncated, scan.has_summary_section, lost, scan.damaged_chunks, len(scan.messages), scan.last_time_s()
    )
    return LogCondition(whole=scan.complete, sentence=sentence)
