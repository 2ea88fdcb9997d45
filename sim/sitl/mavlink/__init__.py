"""SITL vehicles that speak real MAVLink 2 on 127.0.0.1 (UDP, TCP or a serial pty), on the simulator's physics.

They imitate PX4 or ArduCopter closely enough for any MAVLink client (see
:mod:`sim.sitl.mavlink.autopilot` and :mod:`sim.sitl.mavlink.streams`). This
package imports ``sim`` and pymavlink only.
"""

from sim.sitl.mavlink.fleet import SitlFleet
from sim.sitl.mavlink.modes import Autopilot
from sim.sitl.mavlink.placement import (
    ARDUPILOT_TCP_BASE_PORT,
    PX4_GCS_BASE_PORT,
    px4_ports,
    tcp_ports,
)
from sim.sitl.mavlink.stats import FleetStats, VehicleStats
from sim.sitl.mavlink.stream_transport import TRANSPORTS, Transport

__all__ = [
    "ARDUPILOT_TCP_BASE_PORT",
    "PX4_GCS_BASE_PORT",
    "TRANSPORTS",
    "Autopilot",
    "FleetStats",
    "SitlFleet",
    "Transport",
    "VehicleStats",
    "px4_ports",
    "tcp_ports",
]
