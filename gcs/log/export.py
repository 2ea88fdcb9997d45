"""``flysafe log export``: one CSV file per topic, one row per message, nested fields flattened.

A nested key becomes a dotted column name (``global_best_position_m.x``);
a list of objects that each carry an ``id`` is keyed by the id
(``vehicles.sim1.position_m.x``), any other list by position (``goal_m.0``).
Every row starts with ``log_time_s``. Missing values (JSON null, a field a
message does not have) are empty cells.
"""

from __future__ import annotations

import csv
import logging
import re
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gcs.log.decode import Decoder, UndecodableMessage, message_decoder
from gcs.log.errors import FlightLogError
from gcs.log.raw import McapScan, RawMessage

log = logging.getLogger(__name__)

TIME_COLUMN = "log_time_s"


@dataclass(frozen=True)
class ExportedTopic:
    topic: str
    path: Path
    rows: int
    columns: int


@dataclass
class ExportResult:
    """The CSV files written, and the topics (or messages) that could not be."""

    files: list[ExportedTopic] = field(default_factory=list)
    skipped_topics: dict[str, str] = field(default_factory=dict)
    """Topic -> why none of its messages could be exported."""
    undecodable: int = 0
    """Messages of an exported topic whose bytes did not decode (left out)."""


def _is_keyed_list(items: list[Any]) -> bool:
    ids = [item.get("id") for item in items if isinstance(item, Mapping)]
    return len(ids) == len(items) > 0 and all(isinstance(key, str) and key for key in ids) and len(set(ids)) == len(ids)


def flatten(value: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    """``(column, cell)`` pairs of one JSON value (see the module docstring)."""
    if isinstance(value, Mapping):
        for key, item in value.items():
            yield from flatten(item, f"{prefix}.{key}" if prefix else str(key))
    elif isinstance(value, list):
        if _is_keyed_list(value):
            for item in value:
                name = f"{prefix}.{item['id']}" if prefix else str(item["id"])
                yield from flatten({key: cell for key, cell in item.items() if key != "id"}, name)
        else:
            for index, item in enumerate(value):
                yield from flatten(item, f"{prefix}.{index}" if prefix else str(index))
    else:
        yield prefix or "value", value


def csv_name(topic: str, taken: set[str]) -> str:
    """A file name for ``topic``: ``/flysafe/tick`` -> ``flysafe_tick.csv`` (made unique among ``taken``)."""
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", topic).strip("_.") or "topic"
    name = f"{stem}.csv"
    counter = 2
    while name in taken:
        name = f"{stem}_{counter}.csv"
        counter += 1
    taken.add(name)
    return name


def _cell(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    return value


def _by_topic(messages: Iterable[RawMessage]) -> dict[str, list[RawMessage]]:
    topics: dict[str, list[RawMessage]] = {}
    for message in messages:
        topics.setdefault(message.topic, []).append(message)
    return topics


def write_csv(path: Path, rows: Iterable[tuple[float, Any]]) -> tuple[int, int]:
    """Write ``(log time in seconds, JSON value)`` rows as one CSV (see the module docstring); returns (rows, columns)."""
    table: list[dict[str, Any]] = []
    columns: dict[str, None] = {TIME_COLUMN: None}
    for time_s, payload in rows:
        row = {TIME_COLUMN: f"{time_s:.9f}"}
        for column, value in flatten(payload):
            row[column] = _cell(value)
            columns.setdefault(column, None)
        table.append(row)
    try:
        with open(path, "w", encoding="utf-8", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(columns), restval="")
            writer.writeheader()
            writer.writerows(table)
    except OSError as error:
        raise FlightLogError(f"{path}: cannot write: {error.strerror or error}") from error
    return len(table), len(columns)


def _decoded(decoder: Decoder, messages: list[RawMessage], result: ExportResult) -> Iterator[tuple[float, Any]]:
    for message in messages:
        try:
            payload = decoder(message.data)
        except UndecodableMessage as error:
            result.undecodable += 1
            log.warning("%s at %d ns: %s; left out", message.topic, message.log_time_ns, error)
            continue
        yield message.log_time_s, payload


def output_folder(out_dir: str | Path) -> Path:
    """``out_dir``, created; :class:`FlightLogError` if it cannot be."""
    folder = Path(out_dir)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise FlightLogError(f"{folder}: cannot create the output folder: {error.strerror or error}") from error
    return folder


def export_csv(scan: McapScan, out_dir: str | Path) -> ExportResult:
    """Write one CSV per topic of ``scan`` into ``out_dir`` (created); :class:`FlightLogError` if it cannot be written."""
    folder = output_folder(out_dir)
    result = ExportResult()
    taken: set[str] = set()
    for topic, messages in _by_topic(scan.messages).items():
        first = messages[0]
        decoder = message_decoder(first.message_encoding, first.schema_name, first.schema_encoding, first.schema_data)
        if isinstance(decoder, str):
            result.skipped_topics[topic] = decoder
            continue
        path = folder / csv_name(topic, taken)
        rows, columns = write_csv(path, _decoded(decoder, messages, result))
        result.files.append(ExportedTopic(topic, path, rows, columns))
    return result


def export_groups_csv(groups: Mapping[str, Iterable[tuple[float, Any]]], out_dir: str | Path) -> ExportResult:
    """One CSV per group of ``(time in seconds, JSON value)`` rows (e.g. a .tlog's messages by type)."""
    folder = output_folder(out_dir)
    result = ExportResult()
    taken: set[str] = set()
    for name, rows in groups.items():
        path = folder / csv_name(name, taken)
        count, columns = write_csv(path, rows)
        result.files.append(ExportedTopic(name, path, count, columns))
    return result
