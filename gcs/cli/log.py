"""``flysafe log``: read a flight log (MCAP) or a MAVLink telemetry log (.tlog).

- ``flysafe log LOG`` (``log show LOG``): ticks, events, the mission's
  summary, or for a ``.tlog`` its systems, message counts, modes and arming;
- ``flysafe log plot LOG [--out DIR]``: PNG figures (:mod:`gcs.log.plot`);
- ``flysafe log export LOG --csv DIR``: one CSV per topic (:mod:`gcs.log.export`),
  for a ``.tlog`` one per MAVLink message type.

A truncated or damaged log is reported as such on stderr, with what could be
read, and the command exits 1 after using what it read; a file that cannot be
read at all exits 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

from gcs.cli.common import EXIT_BAD_INPUT, EXIT_MISSION_UNSUCCESSFUL, EXIT_OK, Commands
from gcs.log.condition import LogCondition, flight_log_condition, scan_condition
from gcs.log.errors import FlightLogError
from gcs.log.export import export_csv, export_groups_csv
from gcs.log.raw import scan_mcap
from gcs.log.reader import FlightLog, read_flight_log
from gcs.log.tlog import format_tlog_summary, read_tlog, tlog_condition

EXIT_LOG_DAMAGED = EXIT_MISSION_UNSUCCESSFUL
"""``flysafe log``: the log is truncated or damaged; what could be read was used."""

TLOG_SUFFIX = ".tlog"


def _report(condition: LogCondition) -> int:
    """Print a damaged log's sentence on stderr; the exit code it means."""
    for note in condition.notes:
        print(f"note: {note}", file=sys.stderr)
    if condition.whole:
        return EXIT_OK
    print(f"warning: {condition.sentence}", file=sys.stderr)
    return EXIT_LOG_DAMAGED


def _read(path: str) -> FlightLog | None:
    try:
        return read_flight_log(Path(path))
    except FlightLogError as error:
        print(f"error: {error}", file=sys.stderr)
        return None


def _show_tlog(path: str) -> int:
    try:
        summary = read_tlog(path)
    except FlightLogError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(format_tlog_summary(summary))
    if summary.whole:
        return EXIT_OK
    print(f"warning: {tlog_condition(summary)}", file=sys.stderr)
    return EXIT_LOG_DAMAGED


def format_flight_log(flight_log: FlightLog) -> str:
    """The lines ``flysafe log show`` prints for a flight log (before the JSON summary)."""
    times = flight_log.times_s()
    span = f"t={times[0]:.1f} to {times[-1]:.1f} s" if times.size else "no ticks"
    mission = flight_log.mission
    lines = [
        f"{flight_log.path}: {len(flight_log.ticks)} ticks, {len(flight_log.events)} events",
        f"mission      {mission.get('name', '?')} ({len(flight_log.vehicle_ids)} vehicles: {', '.join(flight_log.vehicle_ids)}), {span}",
    ]
    kinds = Counter(str(event.get("kind", "?")) for event in flight_log.events)
    if kinds:
        lines.append("events       " + ", ".join(f"{kind} {count}" for kind, count in kinds.most_common()))
    return "\n".join(lines)


def _show(path: str) -> int:
    if Path(path).suffix == TLOG_SUFFIX:
        return _show_tlog(path)
    flight_log = _read(path)
    if flight_log is None:
        return EXIT_BAD_INPUT
    print(format_flight_log(flight_log))
    if flight_log.summary:
        print(json.dumps(flight_log.summary, indent=2, default=str))
    return _report(flight_log_condition(flight_log))


def default_plot_folder(log_path: str) -> Path:
    """``logs/x.mcap`` -> ``logs/x-plots``."""
    path = Path(log_path)
    return path.with_name(f"{path.stem}-plots")


def _plot(path: str, out: Path) -> int:
    flight_log = _read(path)
    if flight_log is None:
        return EXIT_BAD_INPUT
    from gcs.log.plot import plot_flight_log  # matplotlib: loaded only to plot, so the other commands start quickly

    try:
        written = plot_flight_log(flight_log, out)
    except FlightLogError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for written_path in written:
        print(written_path)
    return _report(flight_log_condition(flight_log))


def _export_tlog(path: str, out: Path) -> int:
    try:
        summary = read_tlog(path, keep_messages=True)
        result = export_groups_csv(summary.records, out)
    except FlightLogError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for exported in result.files:
        print(f"{exported.path}  {exported.topic}: {exported.rows:,} rows, {exported.columns:,} columns")
    if summary.whole:
        return EXIT_OK
    print(f"warning: {tlog_condition(summary)}", file=sys.stderr)
    return EXIT_LOG_DAMAGED


def _export(path: str, out: Path) -> int:
    if Path(path).suffix == TLOG_SUFFIX:
        return _export_tlog(path, out)
    try:
        scan = scan_mcap(path)
        result = export_csv(scan, out)
    except FlightLogError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    for exported in result.files:
        print(f"{exported.path}  {exported.topic}: {exported.rows:,} rows, {exported.columns:,} columns")
    for topic, reason in result.skipped_topics.items():
        print(f"warning: {topic} not exported: {reason}", file=sys.stderr)
    if result.undecodable:
        print(f"warning: {result.undecodable} messages could not be decoded and were left out", file=sys.stderr)
    code = _report(scan_condition(scan))
    return EXIT_LOG_DAMAGED if result.undecodable and code == EXIT_OK else code


def output_for(path: str, folder: str | None, paths: Sequence[str], default: Path) -> Path:
    """Where one log's output goes: ``folder`` for a single log, ``folder/<log stem>`` for several, else ``default``."""
    if folder is None:
        return default
    return Path(folder) if len(paths) == 1 else Path(folder) / Path(path).stem


def _worst(codes: Sequence[int]) -> int:
    """Several logs: bad input beats damage beats success."""
    return max(codes, default=EXIT_OK)


def _cmd_show(args: argparse.Namespace) -> int:
    return _worst([_show(path) for path in args.paths])


def _cmd_plot(args: argparse.Namespace) -> int:
    return _worst([_plot(path, output_for(path, args.out, args.paths, default_plot_folder(path))) for path in args.paths])


def _cmd_export(args: argparse.Namespace) -> int:
    return _worst([_export(path, output_for(path, args.csv, args.paths, Path(args.csv))) for path in args.paths])


def add_log_command(commands: Commands) -> None:
    """``log`` with its actions ``show`` (the default), ``plot`` and ``export``."""
    log_command = commands.add_parser(
        "log",
        help="read a flight log (.mcap) or MAVLink telemetry log (.tlog): summary, plots, CSV",
        description="flysafe log LOG is flysafe log show LOG.",
    )
    actions = log_command.add_subparsers(dest="log_action", required=True, metavar="{show,plot,export}")
    show = actions.add_parser("show", help="a flight log's counts and summary, or a .tlog's systems, messages, modes and arming")
    show.add_argument("paths", nargs="+", metavar="LOG", help="flight logs (.mcap) or MAVLink telemetry logs (.tlog)")
    show.set_defaults(func=_cmd_show)

    plot = actions.add_parser("plot", help="PNGs: paths and height, pairwise distances, distance to goal, interventions")
    plot.add_argument("paths", nargs="+", metavar="LOG", help="flight logs (.mcap), e.g. logs/sim-search-*.mcap")
    plot.add_argument(
        "--out",
        metavar="DIR",
        help="folder for the PNGs (several logs: one folder each inside; default: LOG's name with -plots, beside it)",
    )
    plot.set_defaults(func=_cmd_plot)

    export = actions.add_parser("export", help="one CSV per topic (a .tlog: per message type), one row per message, fields flattened")
    export.add_argument(
        "paths", nargs="+", metavar="LOG", help="flight logs or any MCAP files with JSON or protobuf messages, or .tlog files"
    )
    export.add_argument(
        "--csv", metavar="DIR", required=True, help="folder for the CSV files (created; several logs: one folder each inside)"
    )
    export.set_defaults(func=_cmd_export)
