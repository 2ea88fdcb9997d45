"""The dry run of a mission: every check that needs no hardware, all problems at once.

``flysafe validate`` and ``flysafe run`` both go through
:func:`load_checked_mission`; a file either passes every check or raises
one :class:`~gcs.config.loader.MissionFileError` listing every problem, one
line each, each starting with its key path::

    vehicles[1].options.system_id: system 1 on udpin:127.0.0.1:14540 is already flown by vehicles[0] (mav1): ...
    vehicles[0].options.stream_rate: unknown option (did you mean 'stream_rate_hz'?)
    safety.floor_m: 2 m must be below safety.ceiling_m (1.5 m)

The checks, in order: the loader's (keys, types, ranges, the model's own
rules); the checks across sections (:mod:`gcs.config.cross_checks`: fence,
take-off, starts, goals, battery, preflight, mocap bodies; and
:mod:`gcs.config.obstacle_checks`: goals and starts inside an obstacle, the
flight volume cut in two); what setting the
mission up would refuse (:mod:`gcs.config.setup_checks`: ``--fast``, clocks,
random placement, supervisor, Zenoh); and every vehicle's driver
(``Driver.check_spec`` per vehicle, ``Driver.check_fleet`` per driver
kind). When the file fails the loader, the other checks still run on the
sections that validate on their own, so one run lists everything.
"""

from __future__ import annotations

import re
from collections import defaultdict
from collections.abc import Iterable
from pathlib import Path

from drivers.base import Driver, VehicleSpec
from drivers.errors import DriverError
from drivers.registry import UnknownDriverKind, load_driver_class
from gcs.config.cross_checks import cross_check_problems
from gcs.config.loader import MissionFileError, load_mission
from gcs.config.models import MissionConfig, VehicleConfig
from gcs.config.obstacle_checks import obstacle_problems
from gcs.config.sections import MissionSections
from gcs.config.setup_checks import setup_problems

_SPEC_KEY = re.compile(r"^(options|address)[.\[:]")


def vehicle_spec(vehicle: VehicleConfig) -> VehicleSpec:
    """The driver's view of a vehicle of the mission file."""
    return VehicleSpec(vehicle.id, vehicle.driver, vehicle.address, dict(vehicle.options), vehicle.radius_m)


def driver_problems(sections: MissionSections) -> list[str]:
    """What each vehicle's driver refuses in it, and in the vehicles of its kind together."""
    problems: list[str] = []
    by_kind: dict[type[Driver], list[tuple[int, VehicleSpec]]] = defaultdict(list)
    for index, vehicle in sections.vehicles:
        try:
            driver_class = load_driver_class(vehicle.driver)
        except UnknownDriverKind as error:
            problems.append(f"vehicles[{index}].driver: {error}")
            continue
        spec = vehicle_spec(vehicle)
        by_kind[driver_class].append((index, spec))
        try:
            driver_class.check_spec(spec)
        except (DriverError, ValueError, TypeError) as error:
            reason = error.reason if isinstance(error, DriverError) else str(error)
            problems += [_keyed(index, vehicle.id, line) for line in reason.splitlines() if line.strip()]
    for driver_class, specs in by_kind.items():
        problems += driver_class.check_fleet(specs)
    return problems


def _keyed(index: int, vehicle_id: str, line: str) -> str:
    """A driver's ``options.x: why`` as ``vehicles[i].options.x: why``; other lines name the vehicle."""
    if _SPEC_KEY.match(line):
        return f"vehicles[{index}].{line}"
    return f"vehicles[{index}] ({vehicle_id}): {line}"


def section_problems(sections: MissionSections, *, fast: bool = False) -> list[str]:
    """The cross checks, the set-up checks and the drivers' checks of ``sections``."""
    return _unique(
        [*cross_check_problems(sections), *obstacle_problems(sections), *setup_problems(sections, fast=fast), *driver_problems(sections)]
    )


def mission_problems(config: MissionConfig, *, fast: bool = False) -> list[str]:
    """Every problem of a mission that validated, past the loader; ``fast``: flown with ``--fast``."""
    return section_problems(MissionSections.of(config), fast=fast)


def load_checked_mission(path: str | Path, *, fast: bool = False) -> MissionConfig:
    """Load the mission at ``path`` and dry-run it: the config, or one :class:`MissionFileError` with every problem."""
    try:
        config = load_mission(path)
    except MissionFileError as error:
        if error.raw is None:
            raise
        more = section_problems(MissionSections.from_raw(error.raw), fast=fast)
        raise MissionFileError(_unique([*error.problems, *more]), error.source, error.raw) from None
    problems = mission_problems(config, fast=fast)
    if problems:
        raise MissionFileError(problems, str(path))
    return config


def _unique(lines: Iterable[str]) -> list[str]:
    return list(dict.fromkeys(lines))


__all__ = ["driver_problems", "load_checked_mission", "mission_problems", "section_problems", "vehicle_spec"]
