"""SITL Crazyflies and Crazyflie drivers wired together for the tests (all on 127.0.0.1).

cflib runs on wall-clock threads, so the world and the drivers share a
:class:`SimClock` paced in real time: the simulated firmware's 0.5 s and 2 s
watchdogs are real half seconds for cflib too. Each rig binds ports the
system picks (no clash with a SITL someone runs on 19850..).
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
from collections.abc import AsyncIterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drivers.base import DriverContext, VehicleSpec
from sim.kernel.clock import Clock, SimClock
from sim.placement import grid_positions
from sim.ports import free_udp_ports
from sim.sitl.crazyflie import CRAZYFLIE_BASE_PORT, CrazyflieSitlFleet
from sim.world import SimWorld
from tests.drivers.conformance import Recorder

ARENA_MIN_M = (0.0, 0.0, 0.0)
ARENA_MAX_M = (4.0, 4.0, 2.5)
SCAN_PORTS = range(CRAZYFLIE_BASE_PORT, CRAZYFLIE_BASE_PORT + 10)


@dataclass
class CrazyflieRig:
    """A world, its SITL Crazyflies, and drivers for some of them."""

    clock: Clock
    world: SimWorld
    fleet: CrazyflieSitlFleet
    recorder: Recorder
    cache_dir: Path | None
    drivers: list = field(default_factory=list)

    def context(self) -> DriverContext:
        return DriverContext(clock=self.clock, on_state=self.recorder.on_state, on_event=self.recorder.on_event)

    def driver(self, index: int = 0, **options: object):
        """A :class:`~drivers.crazyflie.driver.CrazyflieDriver` for vehicle ``index`` (not connected)."""
        from drivers.crazyflie.driver import CrazyflieDriver

        options.setdefault("toc_cache_dir", str(self.cache_dir) if self.cache_dir else None)
        spec = VehicleSpec(self.fleet.vehicle_ids[index], "crazyflie", self.fleet.uri(index), options)
        driver = CrazyflieDriver(spec, self.context())
        self.drivers.append(driver)
        return driver


def make_world(clock: Clock, seed: int = 5, **world_options: object) -> SimWorld:
    return SimWorld(clock, ARENA_MIN_M, ARENA_MAX_M, rng=np.random.default_rng(seed), **world_options)


@contextlib.asynccontextmanager
async def crazyflie_rig(
    count: int = 1,
    *,
    cache_dir: Path | None = None,
    positions_m: np.ndarray | None = None,
    ports: list[int] | None = None,
    world_options: Mapping[str, object] | None = None,
    **fleet_options: object,
) -> AsyncIterator[CrazyflieRig]:
    clock = SimClock(realtime=True)
    world = make_world(clock, **(world_options or {}))
    positions = grid_positions(count, world.arena_min_m, world.arena_max_m, 1.0) if positions_m is None else positions_m
    fleet = CrazyflieSitlFleet(world, positions, ports=ports or [0] * count, **fleet_options)
    fleet.start()
    rig = CrazyflieRig(clock, world, fleet, Recorder(), cache_dir)
    try:
        yield rig
    finally:
        await close_while_ticking(clock, *(driver.close() for driver in rig.drivers))
        fleet.close()
        world.close()


async def close_while_ticking(clock: Clock, *closing) -> None:
    """Await ``closing`` while the simulated clock runs on, so the SITL keeps talking and
    cflib's threads, which wait for packets, finish at once."""
    done = asyncio.Event()

    async def tick() -> None:
        while not done.is_set():
            await clock.sleep(0.01)

    ticker = asyncio.ensure_future(tick())
    try:
        await asyncio.gather(*closing)
    finally:
        done.set()
        await ticker


def free_scan_port() -> int:
    """A port of cflib's scan range (19850..19859) free right now."""
    for port in SCAN_PORTS:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind(("127.0.0.1", port))
            return port
        except OSError:
            continue
        finally:
            sock.close()
    raise RuntimeError("every port of 19850..19859 is taken")


__all__ = ["CrazyflieRig", "crazyflie_rig", "free_scan_port", "free_udp_ports", "make_world"]
