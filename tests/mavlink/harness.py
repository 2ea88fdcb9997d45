"""SITL fleets and MAVLink drivers wired together for the tests (all on 127.0.0.1).

By default the world and the drivers share one fast :class:`SimClock`: the
UDP traffic is real, read by the loop between clock steps, so a minute of
flight takes a second or two.
"""

from __future__ import annotations

import contextlib
import socket
from collections.abc import AsyncIterator, Mapping
from dataclasses import dataclass, field

import numpy as np

from drivers.base import DriverContext, VehicleSpec
from drivers.mavlink.driver import MavlinkDriver
from sim.clock import Clock, SimClock
from sim.mavlink_sitl import Autopilot, SitlFleet, grid_positions
from sim.world import SimWorld
from tests.drivers.conformance import Recorder

ARENA_MIN_M = (0.0, 0.0, 0.0)
ARENA_MAX_M = (10.0, 10.0, 5.0)


@dataclass
class Rig:
    """A world, its SITL fleet, and drivers for some of its vehicles."""

    clock: Clock
    world: SimWorld
    fleet: SitlFleet
    recorder: Recorder
    resources: dict = field(default_factory=dict)
    drivers: list[MavlinkDriver] = field(default_factory=list)

    def context(self) -> DriverContext:
        return DriverContext(clock=self.clock, on_state=self.recorder.on_state, on_event=self.recorder.on_event, resources=self.resources)

    def driver(self, index: int = 0, address: str | None = None, **options: object) -> MavlinkDriver:
        options.setdefault("system_id", int(self.fleet.system_ids[index]))
        spec = VehicleSpec(self.fleet.vehicle_ids[index], "mavlink", address or self.fleet.gcs_address(index), options)
        driver = MavlinkDriver(spec, self.context())
        self.drivers.append(driver)
        return driver


def make_world(clock: Clock, seed: int = 5, **world_options: object) -> SimWorld:
    return SimWorld(clock, ARENA_MIN_M, ARENA_MAX_M, rng=np.random.default_rng(seed), **world_options)


@contextlib.asynccontextmanager
async def sitl_rig(
    autopilot: Autopilot = Autopilot.PX4,
    count: int = 1,
    *,
    clock: Clock | None = None,
    positions_m: np.ndarray | None = None,
    world_options: Mapping[str, object] | None = None,
    **fleet_options: object,
) -> AsyncIterator[Rig]:
    clock = clock or SimClock()
    world = make_world(clock, **(world_options or {}))
    positions = grid_positions(count, world.arena_min_m, world.arena_max_m, 1.5) if positions_m is None else positions_m
    fleet = SitlFleet(world, autopilot, positions, **fleet_options)
    fleet.start()
    rig = Rig(clock, world, fleet, Recorder())
    try:
        yield rig
    finally:
        for driver in rig.drivers:
            await driver.close()
        fleet.close()
        world.close()


def free_udp_ports(count: int) -> list[int]:
    """``count`` UDP ports on 127.0.0.1 that are free right now."""
    sockets = []
    try:
        for _ in range(count):
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.bind(("127.0.0.1", 0))
            sockets.append(sock)
        return [sock.getsockname()[1] for sock in sockets]
    finally:
        for sock in sockets:
            sock.close()
