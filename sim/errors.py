"""Typed errors of the simulator."""

from __future__ import annotations


class SimError(Exception):
    """Base of every error the simulator raises."""


class SimConfigError(SimError, ValueError):
    """A simulator parameter or a vehicle's placement is invalid."""


class SimCommandError(SimError):
    """A command is not valid in the simulated vehicle's current mode."""


class UnknownVehicle(SimError, LookupError):
    """No vehicle of that id or index is in the world."""
