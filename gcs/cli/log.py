"""``flysafe log``: a flight log's tick and event counts and its summary."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from gcs.cli.common import EXIT_BAD_INPUT, EXIT_OK, Commands
from gcs.log.reader import FlightLogError, read_flight_log


def _cmd_log(args: argparse.Namespace) -> int:
    try:
        flight_log = read_flight_log(Path(args.path))
    except (FlightLogError, OSError) as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"{args.path}: {len(flight_log.ticks)} ticks, {len(flight_log.events)} events")
    if flight_log.summary:
        print(json.dumps(flight_log.summary, indent=2, default=str))
    return EXIT_OK


def add_log_command(commands: Commands) -> None:
    log_command = commands.add_parser("log", help="show a flight log's summary")
    log_command.add_argument("path")
    log_command.set_defaults(func=_cmd_log)
