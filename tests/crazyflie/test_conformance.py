"""The driver conformance suite, against SITL Crazyflies over real CRTP/UDP through cflib."""

from __future__ import annotations

import contextlib
from collections.abc import AsyncIterator

import pytest

from sim.vehicle_model import MultirotorParams
from tests.crazyflie.harness import crazyflie_rig
from tests.drivers.conformance import DriverConformance, DriverHarness

pytestmark = pytest.mark.wall_clock  # real time: tests/conftest.py starts these files first

CRAZYFLIE_PHYSICS = MultirotorParams(landing_speed_mps=0.5)
"""A Crazyflie-class vehicle that lands at 0.5 m/s (the suite runs in real time: cflib's threads)."""


class TestCrazyflieConformance(DriverConformance):
    """In real time (cflib's threads), so a little shorter than the suite's defaults: a 0.6 m
    take-off in 0.6 s, 1.5 s of tracking; the tolerances are the suite's."""

    takeoff_height_m = 0.6
    takeoff_duration_s = 0.6
    tracking_duration_s = 1.5

    @pytest.fixture(autouse=True)
    def _cache(self, toc_cache_dir) -> None:
        self.cache_dir = toc_cache_dir

    @contextlib.asynccontextmanager
    async def open_harness(self) -> AsyncIterator[DriverHarness]:
        async with crazyflie_rig(cache_dir=self.cache_dir, world_options={"params": CRAZYFLIE_PHYSICS}) as rig:
            driver = rig.driver(0)
            yield DriverHarness(
                driver, rig.clock, rig.recorder, floor_z_m=rig.world.floor_z_m, true_position_m=lambda: rig.fleet.position_m(0)
            )
