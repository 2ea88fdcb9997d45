"""Drivers are found by their ``kind`` through the ``flysafe.drivers`` entry points,
so another package can add one without touching this one.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Sequence
from importlib.metadata import EntryPoint, entry_points

from drivers.base import Driver, DriverContext, FleetSetup, VehicleSpec

ENTRY_POINT_GROUP = "flysafe.drivers"


class UnknownDriverKind(LookupError):
    """No installed package provides a driver of this kind."""


@functools.cache
def _entry_points() -> tuple[EntryPoint, ...]:
    """The installed drivers, read once per process (reading metadata is slow)."""
    return tuple(entry_points(group=ENTRY_POINT_GROUP))


def available_kinds() -> list[str]:
    return sorted(point.name for point in _entry_points())


@functools.cache
def load_driver_class(kind: str) -> type[Driver]:
    matches = [point for point in _entry_points() if point.name == kind]
    if not matches:
        raise UnknownDriverKind(f"no driver of kind {kind!r}; installed kinds: {', '.join(available_kinds()) or 'none'}")
    driver_class = matches[0].load()
    if not (isinstance(driver_class, type) and issubclass(driver_class, Driver)):
        raise UnknownDriverKind(f"entry point {kind!r} does not name a Driver subclass")
    return driver_class


def create_driver(spec: VehicleSpec, context: DriverContext) -> Driver:
    return load_driver_class(spec.kind)(spec, context)


def runs_on_simulated_time(kinds: Iterable[str]) -> bool:
    """Whether every kind's vehicles can fly on a simulated clock (none is real hardware)."""
    try:
        return all(load_driver_class(kind).simulated_time for kind in kinds)
    except UnknownDriverKind:
        return False


def create_fleet(specs: Sequence[VehicleSpec], context: DriverContext, setup: FleetSetup) -> list[Driver]:
    """Every vehicle's driver, in order, each kind's shared resources set up first.

    Each kind's :meth:`Driver.shared_resources` is called once with its own
    vehicles; what it returns joins ``context.resources`` (which all the
    drivers share) and the specs it rewrote in ``setup.specs`` are the ones
    its drivers get.
    """
    setup.specs.update((spec.vehicle_id, spec) for spec in specs)
    by_kind: dict[str, list[VehicleSpec]] = {}
    for spec in specs:
        by_kind.setdefault(spec.kind, []).append(spec)
    for kind, kind_specs in by_kind.items():
        context.resources.update(load_driver_class(kind).shared_resources(kind_specs, setup))
    return [create_driver(setup.specs[spec.vehicle_id], context) for spec in specs]
