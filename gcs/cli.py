"""The ``flysafe`` command line."""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path

log = logging.getLogger("flysafe")

EXIT_OK = 0
EXIT_MISSION_UNSUCCESSFUL = 1
EXIT_BAD_INPUT = 2


def _configure_logging(verbosity: int) -> None:
    level = logging.WARNING - 10 * verbosity
    logging.basicConfig(level=max(logging.DEBUG, level), format="%(asctime)s %(levelname)-7s %(name)s: %(message)s")


def _load(path: str, *, fast: bool = False):
    """The mission at ``path``, dry-run as ``flysafe validate`` does, or None after printing every problem."""
    from gcs.config.dry_run import load_checked_mission
    from gcs.config.loader import MissionFileError

    try:
        return load_checked_mission(path, fast=fast)
    except MissionFileError as error:
        print(f"error: {error}", file=sys.stderr)
        for problem in error.problems:
            print(f"  {problem}", file=sys.stderr)
        return None


def _cmd_validate(args: argparse.Namespace) -> int:
    """The dry run (:func:`gcs.config.dry_run.load_checked_mission`): every problem, or ok."""
    config = _load(args.mission, fast=args.fast)
    if config is None:
        return EXIT_BAD_INPUT
    print(f"{args.mission}: ok ({len(config.vehicles)} vehicles, {len(config.goals.positions_m)} goals, {config.algorithm.name.value})")
    return EXIT_OK


def _install_operator_signals(mission, clock=time.monotonic) -> None:
    """Ctrl-C: land everything, in any phase, and warn; a second Ctrl-C within 3 s of the
    warning is the emergency stop (a press sooner than 0.3 s is the same press repeating;
    a lone press later is another land-all). SIGTERM and SIGHUP land everything."""
    from gcs.mission.confirm import ConfirmWindow, Press

    loop = asyncio.get_running_loop()
    window = ConfirmWindow()

    def on_interrupt() -> None:
        press = window.press(clock())
        if press is Press.CONFIRMED:
            print("\nEMERGENCY STOP: cutting every motor", file=sys.stderr)
            mission.request_emergency_stop()
        elif press is Press.FIRST:
            print(
                f"\nlanding all vehicles (Ctrl-C again within {window.window_s:g} s for EMERGENCY STOP: motors off, vehicles fall)",
                file=sys.stderr,
            )
            mission.request_abort("operator interrupt (Ctrl-C)")

    def on_terminate(name: str) -> None:
        print(f"\n{name}: landing all vehicles", file=sys.stderr)
        mission.request_abort(f"{name} received")

    try:
        loop.add_signal_handler(signal.SIGINT, on_interrupt)
        loop.add_signal_handler(signal.SIGTERM, on_terminate, "SIGTERM")
        loop.add_signal_handler(signal.SIGHUP, on_terminate, "SIGHUP")
    except (NotImplementedError, RuntimeError):  # not the main thread, or no signals here
        pass


def _build_mission(args: argparse.Namespace, **options):
    """The mission of ``args.mission``, or None after printing why it cannot be built."""
    from gcs.mission import Mission, MissionSetupError

    config = _load(args.mission, fast=bool(options.get("fast")))
    if config is None:
        return None
    try:
        return Mission(config, **options)
    except (MissionSetupError, ValueError, LookupError) as error:
        print(f"error: {error}", file=sys.stderr)
        return None


def _cmd_run(args: argparse.Namespace) -> int:
    from gcs.mission import MissionSetupError

    log_path: str | bool | None = False if args.no_log else args.log
    mission = _build_mission(args, fast=args.fast, log_path=log_path)
    if mission is None:
        return EXIT_BAD_INPUT

    async def fly():
        _install_operator_signals(mission)
        return await mission.run()

    try:
        if args.tui:
            from gcs.tui.app import fly_with_operator_ui

            summary = asyncio.run(fly_with_operator_ui(mission))
        else:
            summary = asyncio.run(fly())
    except MissionSetupError as error:  # found before anything started (an unwritable flight log)
        print(f"error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if mission.preflight_report is not None and not mission.preflight_report.passed:
        print(mission.preflight_report.format(), file=sys.stderr)
    if args.json:
        print(json.dumps(summary.to_record(), indent=2, default=str))
    else:
        print(summary.format())
    return EXIT_OK if summary.outcome == "success" else EXIT_MISSION_UNSUCCESSFUL


def _cmd_preflight(args: argparse.Namespace) -> int:
    """Connect, check every vehicle, print the table; nothing arms or flies."""
    from drivers.errors import DriverError
    from gcs.mission.mocap_poses import MocapUnavailable
    from gcs.mission.runner import PhaseFailed

    mission = _build_mission(args, log_path=False)
    if mission is None:
        return EXIT_BAD_INPUT

    async def check():
        _install_operator_signals(mission)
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
    if args.json:
        print(json.dumps(report.to_record(), indent=2))
    else:
        print(report.format())
    return EXIT_OK if report.passed else EXIT_MISSION_UNSUCCESSFUL


def _cmd_log(args: argparse.Namespace) -> int:
    from gcs.log.reader import FlightLogError, read_flight_log

    try:
        flight_log = read_flight_log(Path(args.path))
    except (FlightLogError, OSError) as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"{args.path}: {len(flight_log.ticks)} ticks, {len(flight_log.events)} events")
    if flight_log.summary:
        print(json.dumps(flight_log.summary, indent=2, default=str))
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="flysafe", description="Ground-control station for aerial swarms (FFPSO).")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging (-v info, -vv debug)")
    commands = parser.add_subparsers(dest="command", required=True)

    run = commands.add_parser("run", help="fly a mission file")
    run.add_argument("mission", help="mission YAML file")
    run.add_argument("--fast", action="store_true", help="simulated vehicles only: as fast as the machine allows")
    run.add_argument("--log", help="flight log path (overrides the mission file)")
    run.add_argument("--no-log", action="store_true", help="write no flight log")
    run.add_argument("--json", action="store_true", help="print the summary as JSON")
    run.add_argument("--tui", action="store_true", help="fly with the operator's terminal UI (l: land all, e e: emergency stop, q: land and quit)")
    run.set_defaults(func=_cmd_run)

    preflight = commands.add_parser("preflight", help="connect, check every vehicle (a PASS/FAIL table), fly nothing")
    preflight.add_argument("mission", help="mission YAML file")
    preflight.add_argument("--json", action="store_true", help="print the report as JSON")
    preflight.set_defaults(func=_cmd_preflight)

    validate = commands.add_parser("validate", help="check a mission file and exit")
    validate.add_argument("mission")
    validate.add_argument("--fast", action="store_true", help="check it as flown with run --fast (simulated vehicles only)")
    validate.set_defaults(func=_cmd_validate)

    log_command = commands.add_parser("log", help="show a flight log's summary")
    log_command.add_argument("path")
    log_command.set_defaults(func=_cmd_log)

    _add_optional_commands(commands)
    return parser


def _add_optional_commands(commands) -> None:
    """Sub-commands that live in their own modules."""
    from gcs.cli_experiment import add_experiment_commands
    from gcs.cli_mocap import add_mocap_commands
    from gcs.cli_sim import add_sim_commands

    add_experiment_commands(commands)
    add_mocap_commands(commands)
    add_sim_commands(commands)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    _configure_logging(args.verbose)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
