"""SITL Crazyflies that speak real CRTP over UDP on 127.0.0.1, on the simulator's physics.

Any CRTP client (cflib's ``udp://`` driver, the cfclient) connects to them as
to a Crazyflie running crazyflie-firmware 2026.08 (CRTP protocol 12), or
the older protocol-7 build (:mod:`sim.sitl.crazyflie.profiles`): see
:mod:`sim.sitl.crazyflie.firmware` for the behaviour imitated,
:mod:`sim.sitl.crazyflie.estimator` for the position estimate and
:mod:`sim.sitl.crazyflie.services` for the ports served. This package
imports ``sim`` and the standard library only (never cflib).
"""

from sim.sitl.crazyflie.firmware import (
    FIRMWARE_RELEASE,
    PROTOCOL_VERSION,
    SupervisorState,
)
from sim.sitl.crazyflie.fleet import (
    CRAZYFLIE_BASE_PORT,
    CrazyflieSitlFleet,
    crazyflie_ports,
)
from sim.sitl.crazyflie.profiles import (
    CURRENT,
    LEGACY,
    PROFILES,
    FirmwareProfile,
    firmware_profile,
)
from sim.sitl.crazyflie.stats import CrazyflieFleetStats, CrazyflieStats

__all__ = [
    "CRAZYFLIE_BASE_PORT",
    "CURRENT",
    "FIRMWARE_RELEASE",
    "LEGACY",
    "PROFILES",
    "PROTOCOL_VERSION",
    "CrazyflieFleetStats",
    "CrazyflieSitlFleet",
    "CrazyflieStats",
    "FirmwareProfile",
    "SupervisorState",
    "crazyflie_ports",
    "firmware_profile",
]
