"""SITL vehicles that speak real MAVLink 2 on 127.0.0.1 (UDP, TCP or a serial pty), on the simulator's physics.

They imitate PX4 or ArduCopter closely enough for any MAVLink client (see
:mod:`sim.mavlink_sitl.autopilot` and :mod:`sim.mavlink_sitl.streams`). This
package imports ``sim`` and pymavlink only.
"""

from sim.mavlink_sitl.fleet import SitlFleet
from sim.mavlink_sitl.modes import Autopilot
from sim.mavlink_sitl.placement import (
    ARDUPILOT_TCP_BASE_PORT,
    PX4_GCS_BASE_PORT,
    px4_ports,
    tcp_ports,
)
from sim.mavlink_sitl.stats import FleetStats, VehicleStats
from sim.mavlink_sitl.stream_transport import TRANSPORTS

__all__ = [
    "ARDUPILOT_TCP_BASE_PORT",
    "PX4_GCS_BASE_PORT",
    "TRANSPORTS",
    "Autopilot",
    "FleetStats",
    "SitlFleet",
    "VehicleStats",
    "px4_ports",
    "tcp_ports",
]
