"""Errors special to the MAVLink driver (the rest are :mod:`drivers.errors`)."""

from __future__ import annotations

from drivers.errors import CommandRejected, CommandTimeout, DriverError, LinkLost


class MavlinkConfigError(DriverError, ValueError):
    """The vehicle's address or options are wrong; the message names the key."""


class ParameterRejected(CommandRejected):
    """The vehicle did not take a parameter value (it answered with another one)."""

    def __init__(self, vehicle_id: str, name: str, wanted: float, actual: float) -> None:
        super().__init__(vehicle_id, f"set parameter {name}", f"kept {actual:g}", f"wanted {wanted:g}")
        self.name = name
        self.wanted = wanted
        self.actual = actual


class AddressInUse(LinkLost):
    """The address the GCS listens on is bound by another program: one owner per vehicle."""

    def __init__(self, vehicle_id: str, host: str, port: int) -> None:
        super().__init__(vehicle_id, f"{host}:{port} is already in use by another program (another GCS?)")
        self.host = host
        self.port = port


class AnotherGcs(DriverError):
    """Another ground station with this GCS's system id is on the link: it would fly our vehicles too."""

    def __init__(self, vehicle_id: str, system_id: int, address: str) -> None:
        super().__init__(
            vehicle_id,
            f"another GCS with system id {system_id} is on this link ({address}); stop it or give one of them another gcs_system_id",
        )
        self.system_id = system_id
        self.address = address


class NoHeartbeat(CommandTimeout):
    """Connect heard no heartbeat from the vehicle in time: it is off, or the address is wrong."""

    def __init__(self, vehicle_id: str, address: str, who: str, timeout_s: float) -> None:
        DriverError.__init__(self, vehicle_id, f"no heartbeat from {address}{who} within {timeout_s:g} s")
        self.command = "connect"
        self.timeout_s = timeout_s
        self.address = address
