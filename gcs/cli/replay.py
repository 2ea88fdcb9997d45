"""``flysafe replay LOG``: the flight again in the operator UI, at any speed, with pause and seek.

Keys: space pause/play, left/right seek 5 s (shift or page up/down: 30 s),
home/end, + or f faster, - or s slower (x2 each), q close. The flying keys
(l, e) are refused: a replay is read-only.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
from pathlib import Path

from gcs.cli.common import EXIT_BAD_INPUT, EXIT_MISSION_UNSUCCESSFUL, EXIT_OK, Commands
from gcs.log.condition import flight_log_condition
from gcs.log.errors import FlightLogError
from gcs.log.reader import read_flight_log
from gcs.log.replay import ReplayError, ReplayLink, check_speed


def _speed_arg(text: str) -> float:
    try:
        return check_speed(float(text))
    except (ValueError, ReplayError) as error:
        raise argparse.ArgumentTypeError(str(error) if isinstance(error, ReplayError) else f"{text!r}: expected a number, e.g. 4") from None


def _cmd_replay(args: argparse.Namespace) -> int:
    try:
        flight_log = read_flight_log(Path(args.path))
        link = ReplayLink(flight_log, speed=args.speed, paused=args.paused)
        if args.start_s is not None:
            link.seek(args.start_s)
    except (FlightLogError, ReplayError) as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    condition = flight_log_condition(flight_log)
    if not condition.whole:
        print(f"warning: {condition.sentence}", file=sys.stderr)
    from gcs.cli.replay_app import ReplayApp  # Textual: loaded only for the UI

    app = ReplayApp(link)
    try:
        asyncio.run(app.run_async())
    finally:
        asyncio.run(link.close())
    return EXIT_OK if condition.whole else EXIT_MISSION_UNSUCCESSFUL


def add_replay_command(commands: Commands) -> None:
    replay = commands.add_parser(
        "replay",
        help="play a flight log in the operator UI: any speed, pause, seek (read-only)",
        description=__doc__.split("\n\n")[1] if __doc__ else None,
    )
    replay.add_argument("path", metavar="LOG", help="a flight log (.mcap)")
    replay.add_argument("--speed", type=_speed_arg, default=1.0, help="playback factor (default 1: as flown; 4: four times faster)")
    replay.add_argument("--start-s", type=float, default=None, help="start at this mission time, seconds (default: the start)")
    replay.add_argument("--paused", action="store_true", help="start paused (space plays)")
    replay.set_defaults(func=_cmd_replay)
