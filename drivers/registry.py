"""Drivers are found by their ``kind`` through the ``flysafe.drivers`` entry points,
so another package can add one without touching this one.
"""

from __future__ import annotations

import functools
from importlib.metadata import EntryPoint, entry_points

from drivers.base import Driver, DriverContext, VehicleSpec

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
