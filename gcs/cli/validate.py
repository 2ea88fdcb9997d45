"""``flysafe validate``: the dry run of a mission file (everything that needs no hardware)."""

from __future__ import annotations

import argparse

from gcs.cli.common import EXIT_BAD_INPUT, EXIT_OK, Commands, add_vehicle_option, load_or_report
from gcs.config.models import VehicleRole


def _cmd_validate(args: argparse.Namespace) -> int:
    """The dry run (:func:`gcs.config.dry_run.load_checked_mission`): every problem, or ok."""
    config = load_or_report(args.mission, fast=args.fast, vehicle_addresses=args.vehicle)
    if config is None:
        return EXIT_BAD_INPUT
    spares = [vehicle.id for vehicle in config.vehicles if vehicle.role is VehicleRole.SPARE]
    vehicles = f"{len(config.vehicles)} vehicles"
    if spares:
        vehicles += f": {len(config.vehicles) - len(spares)} active, spares {', '.join(spares)};"
    else:
        vehicles += ","
    print(f"{args.mission}: ok ({vehicles} {len(config.goals.positions_m)} goals, {config.algorithm.name.value})")
    return EXIT_OK


def add_validate_command(commands: Commands) -> None:
    validate = commands.add_parser("validate", help="check a mission file and exit")
    validate.add_argument("mission")
    validate.add_argument("--fast", action="store_true", help="check it as flown with run --fast (simulated vehicles only)")
    add_vehicle_option(validate)
    validate.set_defaults(func=_cmd_validate)
