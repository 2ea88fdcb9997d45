"""One Driver contract and the drivers that implement it (sim, MAVLink, Crazyflie).

Protocol libraries are imported only inside the module that speaks the
protocol, so this package loads without them.
"""

from drivers.base import Driver, DriverContext, VehicleSpec
from drivers.errors import CommandRejected, CommandTimeout, DriverError, LinkLost, NotReady
from drivers.registry import available_kinds, create_driver, load_driver_class
from drivers.state import FlightState, LinkState, Pose, VehicleState

__all__ = [
    "CommandRejected",
    "CommandTimeout",
    "Driver",
    "DriverContext",
    "DriverError",
    "FlightState",
    "LinkLost",
    "LinkState",
    "NotReady",
    "Pose",
    "VehicleSpec",
    "VehicleState",
    "available_kinds",
    "create_driver",
    "load_driver_class",
]
