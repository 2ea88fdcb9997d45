"""Which ports the SITL vehicles use (where they start: :mod:`sim.placement`)."""

from __future__ import annotations

import socket

import numpy as np

from sim.errors import SimConfigError
from sim.ports import free_base_port

PX4_GCS_BASE_PORT = 14540
PX4_VEHICLE_PORT_OFFSET = 40
"""PX4 SITL instance ``i`` binds 14580+i and sends to 14540+i (the offboard API ports)."""
ARDUPILOT_TCP_BASE_PORT = 5760
ARDUPILOT_INSTANCE_PORT_STEP = 10
"""ArduPilot SITL serves SERIAL0 on TCP 5760; instance ``i`` (``-I i``) adds 10*i to every port."""


def px4_ports(count: int, gcs_base_port: int = PX4_GCS_BASE_PORT) -> list[tuple[int, int]]:
    """(vehicle port, GCS port) of each instance, as PX4's SITL numbers them."""
    if gcs_base_port < 1024 or gcs_base_port + PX4_VEHICLE_PORT_OFFSET + count - 1 > 65535:
        raise SimConfigError(
            f"base port must leave ports {gcs_base_port}..{gcs_base_port + PX4_VEHICLE_PORT_OFFSET + count - 1} within 1024..65535"
        )
    return [(gcs_base_port + PX4_VEHICLE_PORT_OFFSET + i, gcs_base_port + i) for i in range(count)]


def tcp_ports(count: int, base_port: int = ARDUPILOT_TCP_BASE_PORT) -> list[tuple[int, None]]:
    """(listening port, no GCS port) of each instance, as ArduPilot's SITL numbers SERIAL0."""
    last = base_port + ARDUPILOT_INSTANCE_PORT_STEP * (count - 1)
    if count < 1 or base_port < 1024 or last > 65535:
        raise SimConfigError(f"base port must leave ports {base_port}..{last} (every {ARDUPILOT_INSTANCE_PORT_STEP}th) within 1024..65535")
    return [(base_port + ARDUPILOT_INSTANCE_PORT_STEP * i, None) for i in range(count)]


def free_px4_base_port(count: int, rng: np.random.Generator | None = None) -> int:
    """A GCS base port with UDP ``base+i`` and ``base+40+i`` free for ``count`` instances."""
    return free_base_port(
        lambda base: [base + i for i in range(count)] + [base + PX4_VEHICLE_PORT_OFFSET + i for i in range(count)], socket.SOCK_DGRAM, rng
    )


def free_tcp_base_port(count: int, rng: np.random.Generator | None = None) -> int:
    """A base port with TCP ``base+10*i`` free for ``count`` instances (ArduPilot's layout)."""
    return free_base_port(lambda base: [port for port, _ in tcp_ports(count, base)], socket.SOCK_STREAM, rng)
