"""Errors special to the Crazyflie driver (the rest are :mod:`drivers.errors`).

Every message is one line naming the vehicle and what to check, e.g.
``cf1: no Crazyradio found for radio://0/80/2M/E7E7E7E701 (is the dongle plugged in?)``.
"""

from __future__ import annotations

import math

from drivers.errors import CommandRejected, CommandTimeout, DriverError, LinkLost


class CrazyflieConfigError(DriverError, ValueError):
    """The vehicle's address or options are wrong; the message names the key."""


class ParameterRejected(CommandRejected):
    """The Crazyflie did not take a parameter value (it is not in its TOC, or read-only)."""

    def __init__(self, vehicle_id: str, name: str, why: str) -> None:
        super().__init__(vehicle_id, f"set parameter {name}", "refused", why)
        self.name = name


class RadioNotFound(LinkLost):
    """No Crazyradio (or not the one the URI names) is plugged in, or it cannot be opened."""


class NoLinkDriver(LinkLost):
    """cflib has no link driver for the URI (a malformed or unsupported address)."""


class VehicleUnreachable(LinkLost, CommandTimeout):
    """The link opened but the Crazyflie never answered (switched off, wrong channel or address).

    A :class:`LinkLost` and, when it is the connection sequence that ran out of
    time, a :class:`CommandTimeout` of ``connect`` (``timeout_s``; NaN otherwise).
    """

    def __init__(self, vehicle_id: str, message: str, timeout_s: float = math.nan) -> None:
        DriverError.__init__(self, vehicle_id, message)
        self.command = "connect"
        self.timeout_s = timeout_s
