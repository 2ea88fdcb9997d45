"""``flysafe run`` and ``flysafe preflight``: fly a mission file, or only check its vehicles.

The operator UI (Textual) is imported only by ``run --tui``, so headless runs
load without it.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from typing import Any

from drivers.errors import DriverError
from gcs.cli.common import EXIT_BAD_INPUT, EXIT_MISSION_UNSUCCESSFUL, EXIT_OK, Commands, add_vehicle_option, load_or_report
from gcs.cli.signals import install_operator_signals
from gcs.cli.ui import add_console_listen_argument, with_console_listen
from gcs.foxglove.live import DEFAULT_HOST, DEFAULT_PORT, LiveView, LiveViewError
from gcs.mission import CheckAborted, Mission, MissionSetupError
from gcs.mission.mocap_poses import MocapUnavailable
from gcs.mission.preflight import PreflightReport
from gcs.mission.runner import PhaseFailed
from gcs.mission.summary import RunSummary
from gcs.outcome import Outcome


def build_mission(args: argparse.Namespace, **options: Any) -> Mission | None:
    """The mission of ``args.mission``, or None after printing why it cannot be built."""
    config = load_or_report(args.mission, fast=bool(options.get("fast")), vehicle_addresses=getattr(args, "vehicle", ()))
    if config is None:
        return None
    config = with_console_listen(config, getattr(args, "console_listen", None))
    try:
        return Mission(config, **options)
    except (MissionSetupError, ValueError, LookupError) as error:
        print(f"error: {error}", file=sys.stderr)
        return None


def _cmd_run(args: argparse.Namespace) -> int:
    log_path: str | bool | None = False if args.no_log else args.log
    mission = build_mission(args, fast=args.fast, log_path=log_path)
    if mission is None:
        return EXIT_BAD_INPUT

    async def fly() -> RunSummary:
        install_operator_signals(mission)
        return await mission.run()

    live_view: LiveView | None = None
    if args.foxglove:
        try:
            live_view = LiveView(mission.config, host=args.foxglove_host, port=args.foxglove_port)
        except (LiveViewError, ValueError) as error:
            print(f"error: {error}", file=sys.stderr)
            return EXIT_BAD_INPUT
        live_view.attach(mission)
        print(f"Foxglove live view: open {live_view.url} in Foxglove (Open connection > Foxglove WebSocket)", file=sys.stderr)
    try:
        if args.tui:
            from gcs.tui.app import fly_with_operator_ui  # Textual: loaded only for the operator UI

            summary = asyncio.run(fly_with_operator_ui(mission))
        else:
            summary = asyncio.run(fly())
    except MissionSetupError as error:  # found before anything started (an unwritable flight log)
        print(f"error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    finally:
        if live_view is not None:
            live_view.close()
    if mission.preflight_report is not None and not mission.preflight_report.passed:
        print(mission.preflight_report.format(), file=sys.stderr)
    if args.json:
        print(json.dumps(summary.to_record(), indent=2, default=str))
    else:
        print(summary.format())
    return EXIT_OK if summary.outcome is Outcome.SUCCESS else EXIT_MISSION_UNSUCCESSFUL


def _cmd_preflight(args: argparse.Namespace) -> int:
    """Connect, check every vehicle, print the table; nothing arms or flies."""
    mission = build_mission(args, log_path=False)
    if mission is None:
        return EXIT_BAD_INPUT

    async def check() -> PreflightReport:
        install_operator_signals(mission)
        return await mission.check()

    try:
        report = asyncio.run(check())
    except PhaseFailed as error:
        print(f"preflight FAILED: {error.phase.value} failed", file=sys.stderr)
        for failure in error.failures:
            print(f"  {failure}", file=sys.stderr)
        return EXIT_MISSION_UNSUCCESSFUL
    except (DriverError, MocapUnavailable, TimeoutError) as error:
        print(f"preflight FAILED: {error}", file=sys.stderr)
        return EXIT_MISSION_UNSUCCESSFUL
    except CheckAborted as aborted:
        print(f"preflight aborted ({aborted.reason}): the vehicles were not all checked; nothing was armed", file=sys.stderr)
        return EXIT_MISSION_UNSUCCESSFUL
    if args.json:
        print(json.dumps(report.to_record(), indent=2))
    else:
        print(report.format())
    return EXIT_OK if report.passed else EXIT_MISSION_UNSUCCESSFUL


def add_mission_commands(commands: Commands) -> None:
    """``run`` and ``preflight``."""
    run = commands.add_parser("run", help="fly a mission file")
    run.add_argument("mission", help="mission YAML file")
    run.add_argument("--fast", action="store_true", help="simulated vehicles only: as fast as the machine allows")
    run.add_argument("--log", help="flight log path (overrides the mission file)")
    run.add_argument("--no-log", action="store_true", help="write no flight log")
    run.add_argument("--json", action="store_true", help="print the summary as JSON")
    run.add_argument(
        "--tui",
        action="store_true",
        help="fly with the operator's terminal UI (l: land all, e e: emergency stop, L/h/r: land/hold/resume the selected vehicle, p: pause, g: goal, ?: every key, q: land and quit)",
    )
    run.add_argument(
        "--foxglove", action="store_true", help="stream the mission live to Foxglove's 3D panel over WebSocket (docs/foxglove.md)"
    )
    run.add_argument(
        "--foxglove-host",
        default=DEFAULT_HOST,
        metavar="HOST",
        help=f"address the live view listens on (default {DEFAULT_HOST}, this machine only; it has no authentication)",
    )
    run.add_argument(
        "--foxglove-port",
        type=int,
        default=DEFAULT_PORT,
        metavar="PORT",
        help=f"TCP port of the live view (default {DEFAULT_PORT}; 0: any free port)",
    )
    add_vehicle_option(run)
    add_console_listen_argument(run)
    run.set_defaults(func=_cmd_run)

    preflight = commands.add_parser("preflight", help="connect, check every vehicle (a PASS/FAIL table), fly nothing")
    preflight.add_argument("mission", help="mission YAML file")
    preflight.add_argument("--json", action="store_true", help="print the report as JSON")
    add_vehicle_option(preflight)
    preflight.set_defaults(func=_cmd_preflight)
