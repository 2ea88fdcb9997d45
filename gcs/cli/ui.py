"""``flysafe ui --connect ENDPOINT``: the operator's console for a mission flying in another process.

The GCS publishes its state with ``console.publish`` (or ``flysafe run
--console-listen ENDPOINT``); this attaches the same terminal UI to it over
Zenoh (:class:`gcs.remote.link.RemoteLink`). Read-only unless the GCS names
this console's identity among its operators. ``--send COMMAND`` sends one
command and exits instead (0 accepted, 1 refused), for scripts. The
operator UI (Textual) is imported only when the UI runs.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import logging
import math
import os
import sys

from gcs.cli.exits import EXIT_BAD_INPUT, EXIT_MISSION_UNSUCCESSFUL, EXIT_OK, Commands
from gcs.config.models import MissionConfig
from gcs.console.commands import VEHICLE_KINDS, CommandError, CommandKind, OperatorCommand
from gcs.remote.keys import DEFAULT_PREFIX
from gcs.remote.link import RemoteLink, RemoteUnavailable
from gcs.remote.server import DEFAULT_CONSOLE_ENDPOINT
from mocap.cli_options import add_zenoh_arguments, zenoh_settings_from_args
from mocap.errors import SettingsError
from mocap.transport import Role, ZenohSettings

log = logging.getLogger(__name__)

SENDABLE = tuple(kind.value for kind in CommandKind)

DEFAULT_CONSOLE_NICE = 10
"""How much the console lowers its own CPU priority: on the GCS's machine it yields to the control loop."""


def console_zenoh_settings(args: argparse.Namespace) -> ZenohSettings:
    """The console's Zenoh settings: it only connects (to ``DEFAULT_CONSOLE_ENDPOINT`` when no endpoint is given)."""
    if not (args.connect or args.router) and args.mode == "peer":
        args.connect = [DEFAULT_CONSOLE_ENDPOINT]
    args.listen = []
    return zenoh_settings_from_args(args, Role.SUBSCRIBER)


def goal_position(text: str) -> tuple[float, float, float]:
    """``--position X,Y,Z`` in metres."""
    parts = text.split(",")
    try:
        values = [float(part) for part in parts]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(value) for value in values):
        raise CommandError(f"--position: three finite numbers of metres as X,Y,Z, got {text!r}")
    return values[0], values[1], values[2]


def command_of(args: argparse.Namespace) -> OperatorCommand:
    """The command of ``--send`` and its arguments; a :class:`CommandError` names what is missing or wrong."""
    kind = CommandKind(args.send)
    goal_given = args.goal is not None or args.position is not None
    if kind is CommandKind.SET_GOAL:
        if args.goal is None or args.position is None:
            raise CommandError("set_goal: needs --goal N (1.. moves that goal, one more than the count adds one) and --position X,Y,Z")
        if args.goal < 1:
            raise CommandError(f"--goal: goals count from 1, got {args.goal}")
        return OperatorCommand.set_goal(args.goal - 1, goal_position(args.position))
    if goal_given:
        raise CommandError(f"{kind.value}: takes no --goal or --position (those are for set_goal)")
    return OperatorCommand(kind, vehicle_id=args.vehicle if kind in VEHICLE_KINDS else None)


async def _send(args: argparse.Namespace, settings: ZenohSettings, command: OperatorCommand) -> int:
    link = await RemoteLink.connect(settings, mission=args.mission, prefix=args.prefix, timeout_s=args.timeout_s, console_name=args.name)
    link.command_timeout_s = args.command_timeout_s
    try:
        result = await link.submit(command)
    finally:
        await link.close()
    print(json.dumps({"command": command.to_record(), "accepted": result.accepted, "reason": result.reason}))
    return EXIT_OK if result.accepted else EXIT_MISSION_UNSUCCESSFUL


async def _watch(args: argparse.Namespace, settings: ZenohSettings) -> int:
    from gcs.tui.app import OperatorApp  # Textual: loaded only for the operator UI

    lower_priority(args.nice)
    link = await RemoteLink.connect(settings, mission=args.mission, prefix=args.prefix, timeout_s=args.timeout_s, console_name=args.name)
    mode = "commands allowed" if link.commands_allowed else "read-only"
    log.info("attached to mission %s under %s (%s)", link.description.name, link.keys.root, mode)
    app = OperatorApp(link)
    if args.headless:  # nobody to press q: close with the mission
        link.on_end(lambda _end: app.exit())
    try:
        await app.run_async(headless=args.headless)
    finally:
        summary = await app.finish()
    if summary is not None:
        print(summary.format())
    return EXIT_OK


def check_nice(increment: int) -> None:
    """``--nice`` is 0 or more (the ``ValueError`` names the option)."""
    if increment < 0:
        raise ValueError(f"--nice: a console only lowers its priority (0 or more), got {increment}")


def lower_priority(increment: int) -> None:
    """``os.nice(increment)``: a watching console never competes with a mission's loop for the cores (0: unchanged).

    Only the UI does this; ``--send`` (a land-all from a script) keeps its priority.
    """
    if increment and hasattr(os, "nice"):
        os.nice(increment)


def _cmd_ui(args: argparse.Namespace) -> int:
    try:
        check_nice(args.nice)
        settings = console_zenoh_settings(args)
        command = command_of(args) if args.send else None
    except (SettingsError, CommandError, ValueError) as error:
        print(f"ui: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        return asyncio.run(_send(args, settings, command) if command is not None else _watch(args, settings))
    except RemoteUnavailable as error:
        print(f"ui: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT


def with_console_listen(config: MissionConfig, endpoints: list[str] | None) -> MissionConfig:
    """``flysafe run --console-listen ENDPOINT``: the mission with ``console.publish`` on, listening there."""
    if not endpoints:
        return config
    zenoh = dataclasses.replace(config.console.zenoh, listen=tuple(endpoints))
    return config.model_copy(update={"console": config.console.model_copy(update={"publish": True, "zenoh": zenoh})})


def add_console_listen_argument(parser: argparse.ArgumentParser) -> None:
    """``--console-listen ENDPOINT`` (repeatable) of ``flysafe run``."""
    parser.add_argument(
        "--console-listen",
        action="append",
        metavar="ENDPOINT",
        help=f"publish the mission's state for remote consoles (flysafe ui --connect) here, e.g. {DEFAULT_CONSOLE_ENDPOINT}",
    )


def add_ui_command(commands: Commands) -> None:
    """``ui``: attach the operator's console to a mission flying elsewhere."""
    ui = commands.add_parser(
        "ui",
        help="the operator's console for a mission flying in another process (over Zenoh)",
        description=__doc__.splitlines()[0] if __doc__ else None,
    )
    ui.add_argument("--mission", help="the mission's name (needed when several GCSs answer)")
    ui.add_argument("--prefix", default=DEFAULT_PREFIX, help=f"the GCS's console.prefix (default: {DEFAULT_PREFIX})")
    ui.add_argument("--timeout-s", type=float, default=10.0, help="how long to look for the mission (default: 10)")
    ui.add_argument("--name", default="", help="this console's name, shown in the GCS's log with its commands")
    ui.add_argument("--send", choices=SENDABLE, help="send one command, print its result as JSON and exit (0 accepted, 1 refused)")
    ui.add_argument("--vehicle", help="the vehicle of --send land|hold|resume")
    ui.add_argument(
        "--goal", type=int, metavar="N", help="the goal of --send set_goal: 1.. moves that goal, one more than the count adds one"
    )
    ui.add_argument(
        "--position", metavar="X,Y,Z", help="the new goal's position of --send set_goal, metres (checked against the fence by the GCS)"
    )
    ui.add_argument("--command-timeout-s", type=float, default=3.0, help="how long a command waits for the GCS's answer (default: 3)")
    ui.add_argument(
        "--nice",
        type=int,
        default=DEFAULT_CONSOLE_NICE,
        help=f"lower this console's CPU priority by N (default {DEFAULT_CONSOLE_NICE}), so a console on the GCS's machine never slows its loop; 0 keeps it; --send keeps its priority",
    )
    ui.add_argument("--headless", action="store_true", help="run the UI without drawing to the terminal (tests, benchmarks)")
    add_zenoh_arguments(ui, Role.SUBSCRIBER)
    ui.set_defaults(func=_cmd_ui)
