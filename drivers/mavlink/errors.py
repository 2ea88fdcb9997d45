"""Errors special to the MAVLink driver (the rest are :mod:`drivers.errors`)."""

from __future__ import annotations

from drivers.errors import CommandRejected, DriverError


class MavlinkConfigError(DriverError, ValueError):
    """The vehicle's address or options are wrong; the message names the key."""


class ParameterRejected(CommandRejected):
    """The vehicle did not take a parameter value (it answered with another one)."""

    def __init__(self, vehicle_id: str, name: str, wanted: float, actual: float) -> None:
        super().__init__(vehicle_id, f"set parameter {name}", f"kept {actual:g}", f"wanted {wanted:g}")
        self.name = name
        self.wanted = wanted
        self.actual = actual
