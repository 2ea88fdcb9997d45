"""The driver conformance suite, against SITL vehicles over real MAVLink on 127.0.0.1."""

from __future__ import annotations

import contextlib
from collections.abc import AsyncIterator
from typing import ClassVar

from sim.sitl.mavlink import Autopilot
from tests.drivers.conformance import DriverConformance, DriverHarness
from tests.mavlink.harness import sitl_rig


class TestPx4Conformance(DriverConformance):
    autopilot = Autopilot.PX4
    fleet_options: ClassVar[dict] = {}
    driver_options: ClassVar[dict] = {}
    world_options: ClassVar[dict] = {}

    @contextlib.asynccontextmanager
    async def open_harness(self) -> AsyncIterator[DriverHarness]:
        async with sitl_rig(self.autopilot, world_options=self.world_options, **self.fleet_options) as rig:
            driver = rig.driver(0, **self.driver_options)
            yield DriverHarness(
                driver, rig.clock, rig.recorder, floor_z_m=rig.world.floor_z_m, true_position_m=lambda: rig.fleet.position_m(0)
            )


class TestArduPilotConformance(TestPx4Conformance):
    autopilot = Autopilot.ARDUPILOT


class TestPx4ConformanceSpawnOriginWithNoise(TestPx4Conformance):
    """Each vehicle's NED origin at its spawn point (told to the driver), 2 cm pose noise."""

    fleet_options: ClassVar[dict] = {"origin": "spawn"}
    driver_options: ClassVar[dict] = {"local_origin_m": (5.0, 5.0, 0.0)}
    world_options: ClassVar[dict] = {"pose_noise_m": 0.02}
