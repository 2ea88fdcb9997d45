"""Errors special to the Crazyflie driver (the rest are :mod:`drivers.errors`)."""

from __future__ import annotations

from drivers.errors import CommandRejected, DriverError


class CrazyflieConfigError(DriverError, ValueError):
    """The vehicle's address or options are wrong; the message names the key."""


class ParameterRejected(CommandRejected):
    """The Crazyflie did not take a parameter value (it is not in its TOC, or read-only)."""

    def __init__(self, vehicle_id: str, name: str, why: str) -> None:
        super().__init__(vehicle_id, f"set parameter {name}", "refused", why)
        self.name = name
