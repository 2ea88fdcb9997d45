"""The SITL Crazyflie's 1S battery, seen through the driver: a given starting charge, drain in flight."""

from __future__ import annotations

import pytest

from sim.battery import BatteryParams, voltage_v
from sim.errors import SimConfigError
from tests.crazyflie.harness import crazyflie_rig
from tests.drivers.conformance import wait_until


async def test_a_low_battery_shows_and_drains_while_flying(toc_cache_dir) -> None:
    async with crazyflie_rig(cache_dir=toc_cache_dir, battery_fraction=0.3, world_options={"battery_capacity_s": 20.0}) as rig:
        driver = rig.driver(0)
        await driver.connect()
        state = driver.state
        assert state.battery_fraction == pytest.approx(0.3, abs=0.011), "pm.batteryLevel is a whole percent"
        assert state.battery_v == pytest.approx(float(voltage_v(0.3, 0.0, BatteryParams(cell_count=1))), abs=0.01), "1S, unloaded"
        assert 3.6 < state.battery_v < 3.8
        await driver.arm()
        await driver.takeoff(0.5, 1.0)
        before = driver.state.battery_fraction
        await rig.clock.sleep(2.0)
        await wait_until(rig.clock, lambda: driver.state.battery_fraction <= before - 0.05, 2.0, "the drain")
        assert driver.state.battery_v < state.battery_v - 0.05, "lower charge and the hover load sag the voltage"
        assert driver.state.battery_fraction == pytest.approx(float(rig.world.battery_fraction[0]), abs=0.011)


async def test_a_battery_charge_outside_0_to_1_is_refused() -> None:
    with pytest.raises(SimConfigError, match=r"battery fraction .*must be within 0..1, got 1.5"):
        async with crazyflie_rig(battery_fraction=1.5):
            pass
