"""Typed driver errors. Drivers raise them; nothing swallows them."""

from __future__ import annotations


class DriverError(Exception):
    """Base of every error a driver raises."""

    def __init__(self, vehicle_id: str, message: str) -> None:
        super().__init__(f"{vehicle_id}: {message}")
        self.vehicle_id = vehicle_id
        self.reason = message


class NotReady(DriverError):
    """The command is not valid in the vehicle's current state (misuse)."""


class CommandRejected(DriverError):
    """The vehicle refused the command; ``result`` carries its own code."""

    def __init__(self, vehicle_id: str, command: str, result: object, message: str = "") -> None:
        text = f"{command} rejected ({result})" + (f": {message}" if message else "")
        super().__init__(vehicle_id, text)
        self.command = command
        self.result = result


class CommandTimeout(DriverError):
    """No acknowledgement or completion within the timeout."""

    def __init__(self, vehicle_id: str, command: str, timeout_s: float) -> None:
        super().__init__(vehicle_id, f"{command} not acknowledged within {timeout_s:g} s")
        self.command = command
        self.timeout_s = timeout_s


class LinkLost(DriverError):
    """The link to the vehicle is down."""
