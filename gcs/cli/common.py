"""What every ``flysafe`` command shares: exit codes, loading a mission file, ``--vehicle ID=ADDRESS``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import TypeAlias

from gcs.cli.exits import EXIT_BAD_INPUT, EXIT_MISSION_UNSUCCESSFUL, EXIT_OK, Commands
from gcs.config.dry_run import load_checked_mission, mission_problems
from gcs.config.loader import MissionFileError, load_mission
from gcs.config.models import MissionConfig

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_MISSION_UNSUCCESSFUL",
    "EXIT_OK",
    "Commands",
    "VehicleAddress",
    "add_vehicle_option",
    "load_or_report",
    "load_with_vehicle_addresses",
    "vehicle_address_arg",
    "with_vehicle_addresses",
]


VehicleAddress: TypeAlias = tuple[str, str]
"""One ``--vehicle ID=ADDRESS``: the vehicle id and its address."""


def vehicle_address_arg(text: str) -> VehicleAddress:
    """``--vehicle ID=ADDRESS`` (e.g. ``mav1=udpin:127.0.0.1:14541``, ``cf1=radio://0/80/2M/E7E7E7E701``)."""
    vehicle_id, equals, address = text.partition("=")
    if not equals or not vehicle_id.strip() or not address.strip():
        raise argparse.ArgumentTypeError(f"{text!r}: expected ID=ADDRESS, e.g. mav1=udpin:127.0.0.1:14541")
    return vehicle_id.strip(), address.strip()


def add_vehicle_option(parser: argparse.ArgumentParser) -> None:
    """``--vehicle ID=ADDRESS`` (repeatable) on a command that loads a mission file."""
    parser.add_argument(
        "--vehicle",
        action="append",
        type=vehicle_address_arg,
        default=[],
        metavar="ID=ADDRESS",
        help="fly vehicle ID at ADDRESS instead of the file's address (checked as the file's field; repeatable)",
    )


def with_vehicle_addresses(config: MissionConfig, addresses: Sequence[VehicleAddress], source: str) -> MissionConfig:
    """``config`` with the given vehicles' addresses replaced; :class:`MissionFileError` for an unknown or repeated id."""
    ids = [vehicle.id for vehicle in config.vehicles]
    problems: list[str] = []
    seen: set[str] = set()
    vehicles = list(config.vehicles)
    for vehicle_id, address in addresses:
        flag = f"--vehicle {vehicle_id}={address}"
        if vehicle_id in seen:
            problems.append(f"{flag}: vehicle {vehicle_id!r} is given more than once")
        elif vehicle_id not in ids:
            problems.append(f"{flag}: no vehicle {vehicle_id!r} in {source} (its vehicles: {', '.join(ids)})")
        else:
            index = ids.index(vehicle_id)
            vehicles[index] = vehicles[index].model_copy(update={"address": address})
        seen.add(vehicle_id)
    if problems:
        raise MissionFileError(problems, source)
    return config.model_copy(update={"vehicles": vehicles})


def load_with_vehicle_addresses(path: str, addresses: Sequence[VehicleAddress] = (), *, fast: bool = False) -> MissionConfig:
    """The mission at ``path`` with ``--vehicle`` addresses applied, dry-run as ``flysafe validate`` does.

    A problem with a given address is named as the file's field would be
    (``vehicles[1].address: ...``) and marked as coming from ``--vehicle``.
    """
    if not addresses:
        return load_checked_mission(path, fast=fast)
    try:
        config = load_mission(path)
    except MissionFileError:
        return load_checked_mission(path, fast=fast)  # raises again, with every problem of the file
    config = with_vehicle_addresses(config, addresses, path)
    problems = mission_problems(config, fast=fast)
    if problems:
        given = dict(addresses)
        marks = {
            f"vehicles[{index}].address": f" (address given by --vehicle {vehicle.id}={given[vehicle.id]})"
            for index, vehicle in enumerate(config.vehicles)
            if vehicle.id in given
        }
        raise MissionFileError([_marked(problem, marks) for problem in problems], path)
    return config


def _marked(problem: str, marks: dict[str, str]) -> str:
    for key, mark in marks.items():
        if problem.startswith(key):
            return problem + mark
    return problem


def load_or_report(path: str, *, fast: bool = False, vehicle_addresses: Sequence[VehicleAddress] = ()) -> MissionConfig | None:
    """The mission at ``path`` (with ``--vehicle`` addresses), dry-run as ``flysafe validate`` does, or None after printing every problem."""
    try:
        return load_with_vehicle_addresses(path, vehicle_addresses, fast=fast)
    except MissionFileError as error:
        print(f"error: {error}", file=sys.stderr)
        for problem in error.problems:
            print(f"  {problem}", file=sys.stderr)
        return None
