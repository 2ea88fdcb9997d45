"""Link health, firmware, preflight and battery of real SITL vehicles, over real UDP on 127.0.0.1."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drivers.base import DriverContext, VehicleSpec
from drivers.errors import CommandRejected
from drivers.events import LinkChanged
from drivers.mavlink.driver import MavlinkDriver
from drivers.mavlink.health import WINDOW_S
from drivers.preflight import CheckName
from drivers.state import LinkCounter, LinkState
from sim.battery import voltage_v
from sim.kernel.clock import SimClock
from sim.sitl.mavlink import Autopilot
from tests.mavlink.harness import run_for, sitl_rig


async def sample_link(rig, driver, duration_s: float, every_s: float = 0.5) -> tuple[list[float], list[float]]:
    """packet_loss and link_quality of the driver's state, every ``every_s`` for ``duration_s``."""
    losses, qualities = [], []
    end_s = rig.clock.now_s() + duration_s
    while rig.clock.now_s() < end_s:
        await run_for(rig.clock, every_s)
        losses.append(driver.state.packet_loss)
        qualities.append(driver.state.link_quality)
    return losses, qualities


async def test_a_clean_link_loses_nothing_and_says_so() -> None:
    async with sitl_rig(Autopilot.PX4) as rig:
        driver = rig.driver(0)
        await driver.connect()
        losses, qualities = await sample_link(rig, driver, 3.0)
        assert losses == [0.0] * len(losses) and qualities == [1.0] * len(qualities)
        assert driver.state.link_counters == dict.fromkeys(LinkCounter, 0)


async def test_twenty_percent_drop_reads_as_twenty_percent_loss() -> None:
    async with sitl_rig(Autopilot.PX4, drop_probability=0.2, rng=np.random.default_rng(42)) as rig:
        driver = rig.driver(0, command_retries=8, link_timeout_s=1.2)
        await driver.connect()
        await run_for(rig.clock, WINDOW_S)
        losses, qualities = await sample_link(rig, driver, 12.0)
        assert not [event for event in rig.recorder.events_of(LinkChanged) if event.new is LinkState.LOST], (
            "a lost heartbeat (one in five) is no lost link while the vehicle's other frames arrive"
        )
        dropped = rig.fleet.stats().vehicles[0].dropped_downlink
        assert float(np.mean(losses)) == pytest.approx(0.2, abs=0.04)
        assert float(np.mean(qualities)) == pytest.approx(0.8, abs=0.04)
        assert all(0.08 <= loss <= 0.35 for loss in losses), losses
        lost = driver.state.link_counters[LinkCounter.LOST]
        assert dropped > 100 and lost == pytest.approx(dropped, rel=0.05), "every dropped frame is a gap (bar those before the first)"
        assert driver.state.link_counters[LinkCounter.MALFORMED] == 0


async def test_link_quality_recovers_when_the_drop_stops() -> None:
    async with sitl_rig(Autopilot.ARDUPILOT) as rig:
        driver = rig.driver(0)
        await driver.connect()
        rig.fleet.set_link_drop(0, downlink=0.5, uplink=0.0)
        await run_for(rig.clock, WINDOW_S + 0.5)
        assert driver.state.packet_loss == pytest.approx(0.5, abs=0.15)
        rig.fleet.set_link_drop(0, downlink=0.0)
        await run_for(rig.clock, WINDOW_S + 0.5)
        assert driver.state.packet_loss == 0.0 and driver.state.link_quality == 1.0


async def test_a_weak_radio_lowers_link_quality_without_any_loss() -> None:
    async with sitl_rig(Autopilot.PX4, radio_status=True) as rig:
        driver = rig.driver(0)
        await driver.connect()
        await run_for(rig.clock, 1.5)
        assert driver.link.stats.radio_status >= 1 and driver.state.link_quality == 1.0
        rig.fleet.set_radio(0, rssi=59, noise=40)  # a 19-unit (about 10 dB) fade margin
        await run_for(rig.clock, 1.5)
        assert driver.state.packet_loss == 0.0
        assert driver.state.link_quality == pytest.approx(19 / 38, abs=0.01)
        assert driver.state.link_counters[LinkCounter.UNKNOWN] == 0, "the radio's frames are its own, not unknown"


async def test_radio_receive_errors_count_against_the_link() -> None:
    async with sitl_rig(Autopilot.PX4, radio_status=True) as rig:
        driver = rig.driver(0)
        await driver.connect()
        await driver.arm()
        rig.fleet.set_link_drop(0, downlink=0.0, uplink=0.3)  # the vehicle's radio loses the GCS's frames
        await run_for(rig.clock, 3.0)
        assert driver.state.packet_loss == 0.0
        assert rig.fleet.stats().vehicles[0].dropped_uplink > 10
        assert 0.5 < driver.state.link_quality < 1.0


async def test_the_firmware_is_in_the_state_and_preflight_passes_on_a_healthy_vehicle() -> None:
    for autopilot, firmware in ((Autopilot.PX4, "px4 1.14.3"), (Autopilot.ARDUPILOT, "ardupilot 4.5.7")):
        async with sitl_rig(autopilot) as rig:
            driver = rig.driver(0)
            await driver.connect()
            await run_for(rig.clock, 2.5)
            assert driver.state.firmware == firmware and str(driver.firmware) == firmware
            results = {result.check: result for result in await driver.preflight()}
            assert set(results) == {CheckName.FIRMWARE, CheckName.ESTIMATE}
            assert results[CheckName.FIRMWARE].passed and results[CheckName.FIRMWARE].detail == firmware
            assert results[CheckName.ESTIMATE].passed, results[CheckName.ESTIMATE].detail
            assert "estimator flags" in results[CheckName.ESTIMATE].detail


@pytest.mark.parametrize(
    ("autopilot", "params"),
    [(Autopilot.PX4, {"EKF2_GPS_CTRL": 0, "EKF2_EV_CTRL": 15}), (Autopilot.ARDUPILOT, {"EK3_SRC1_POSXY": 6})],
)
async def test_preflight_fails_without_a_position_estimate(autopilot: Autopilot, params: dict) -> None:
    async with sitl_rig(autopilot, params=params) as rig:
        driver = rig.driver(0)
        await driver.connect()
        await run_for(rig.clock, 2.5)
        (estimate,) = [result for result in await driver.preflight() if result.check is CheckName.ESTIMATE]
        assert not estimate.passed
        assert "no LOCAL_POSITION_NED" in estimate.detail
        assert "estimator lacks horizontal velocity, horizontal position" in estimate.detail
        assert "constant position mode" in estimate.detail and "AHRS unhealthy" in estimate.detail
        published = len(rig.recorder.states)
        await run_for(rig.clock, 2.1)
        assert len(rig.recorder.states) - published >= 2, "without positions the state still goes out every second"
        assert driver.state.link_quality == 1.0 and driver.state.packet_loss == 0.0


async def test_a_vehicle_started_with_a_part_used_battery_reports_it_and_drains() -> None:
    async with sitl_rig(Autopilot.PX4, 2, battery_fraction=[1.0, 0.5], world_options={"battery_capacity_s": 100.0}) as rig:
        full, half = rig.driver(0), rig.driver(1)
        await full.connect()
        await half.connect()
        await run_for(rig.clock, 1.5)
        assert full.state.battery_fraction == pytest.approx(1.0, abs=0.011)
        assert half.state.battery_fraction == pytest.approx(0.5, abs=0.011)
        expected_v = float(voltage_v(rig.world.battery_fraction[1], 0.0, rig.world.battery_params))
        assert half.state.battery_v == pytest.approx(expected_v, abs=0.005)
        await half.arm()
        await half.takeoff(1.0, 2.0)
        before = half.state.battery_fraction
        await run_for(rig.clock, 10.0)
        drained = before - half.state.battery_fraction
        assert drained == pytest.approx(10.0 / 100.0, abs=0.03), "hover drains capacity_s per full charge"
        assert half.state.battery_v < expected_v
        assert full.state.battery_fraction == pytest.approx(1.0, abs=0.011), "the idle one keeps its charge"


async def test_an_almost_empty_battery_refuses_to_arm() -> None:
    async with sitl_rig(Autopilot.PX4, battery_fraction=0.04) as rig:
        driver = rig.driver(0)
        await driver.connect()
        await run_for(rig.clock, 1.2)
        assert driver.state.battery_fraction == pytest.approx(0.04, abs=0.011)
        with pytest.raises(CommandRejected, match="battery low"):
            await driver.arm()


def test_link_health_is_unknown_before_connect() -> None:
    driver = MavlinkDriver(VehicleSpec("mav1", "mavlink", "udpin:127.0.0.1:14540"), DriverContext(clock=SimClock()))
    assert math.isnan(driver.state.link_quality) and math.isnan(driver.state.packet_loss) and driver.state.firmware == ""


async def test_republished_states_keep_the_pose_time() -> None:
    async with sitl_rig(Autopilot.PX4) as rig:
        driver = rig.driver(0)
        await driver.connect()
        await run_for(rig.clock, 1.0)
        rig.fleet.pause_link(0)
        silent_s = rig.clock.now_s()
        published = len(rig.recorder.states)
        await run_for(rig.clock, 3.0)
        later = rig.recorder.states[published:]
        assert len(later) >= 2 and all(state.time_s <= silent_s for state in later), "link-health republishes keep the pose's time"
        assert later[-1].packet_loss == 1.0 and later[-1].link_quality == 0.0, "nothing got through in the window"
