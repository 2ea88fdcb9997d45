"""The Crazyflie driver's preflight and firmware profiles, against SITL Crazyflies over cflib."""

from __future__ import annotations

import numpy as np
import pytest

from drivers.crazyflie.driver import ESTIMATE_VARIANCE_MAX_M2, SUPERVISOR_PROTOCOL
from drivers.preflight import CheckName, CheckResult
from drivers.state import FlightState, Pose
from sim.sitl.crazyflie import LEGACY, SupervisorState
from tests.crazyflie.harness import crazyflie_rig
from tests.drivers.conformance import wait_until

pytestmark = pytest.mark.wall_clock  # real time: tests/conftest.py starts these files first


def by_name(results: list[CheckResult]) -> dict[CheckName, CheckResult]:
    return {result.check: result for result in results}


async def test_the_current_firmware_passes_and_arms_through_the_supervisor_port(toc_cache_dir) -> None:
    async with crazyflie_rig(cache_dir=toc_cache_dir) as rig:
        driver = rig.driver(0)
        await driver.connect()
        assert driver.state.firmware == "crazyflie 2026.08 (protocol 12)"
        checks = by_name(await driver.preflight())
        assert [check.passed for check in checks.values()] == [True, True, True], checks
        assert checks[CheckName.SUPERVISOR].detail == "can be armed"
        assert checks[CheckName.ESTIMATE].detail.startswith("converged: Kalman position variance")
        assert not driver.state.armed
        await driver.arm()
        counts = rig.fleet.services.counts[0]
        assert (counts.arming_requests, counts.platform_arming_requests, counts.unknown_port) == (1, 0, 0), (
            "the supervisor port, not the platform's"
        )
        assert rig.fleet.supervisor_state(0) is SupervisorState.READY


async def test_the_protocol_7_build_flies_but_fails_the_firmware_check(toc_cache_dir) -> None:
    async with crazyflie_rig(cache_dir=toc_cache_dir, firmware=LEGACY) as rig:
        driver = rig.driver(0)
        await driver.connect()
        assert driver.state.firmware == "crazyflie 2023.11 (protocol 7)"
        checks = by_name(await driver.preflight())
        firmware = checks[CheckName.FIRMWARE]
        assert (
            not firmware.passed and f"CRTP protocol 7 < {SUPERVISOR_PROTOCOL}" in firmware.detail and "2026.04 or later" in firmware.detail
        )
        assert checks[CheckName.SUPERVISOR] == CheckResult(CheckName.SUPERVISOR, True, "armed by the firmware (auto-arming)")
        assert driver.state.armed and driver.state.flight_state is FlightState.ARMED, "the brushed build arms itself"
        await driver.arm()  # nothing to do
        assert rig.fleet.services.counts[0].arming_requests == 0
        await driver.takeoff(0.5, 1.0)
        assert rig.fleet.position_m(0)[2] == pytest.approx(0.5, abs=0.1)
        await driver.emergency_stop()  # cflib's legacy fallback: the localization port
        await wait_until(rig.clock, lambda: rig.fleet.supervisor_state(0) is SupervisorState.LOCKED, 2.0, "the stop")
        await rig.clock.sleep(0.25)  # the next supervisor.info sample
        supervisor = by_name(await driver.preflight())[CheckName.SUPERVISOR]
        assert not supervisor.passed and "supervisor locked" in supervisor.detail


async def test_an_unconverged_estimate_fails_until_mocap_poses_are_forwarded(toc_cache_dir) -> None:
    async with crazyflie_rig(cache_dir=toc_cache_dir, seed=4) as rig:
        driver = rig.driver(0, estimator="kalman", reset_estimator=True, external_pose="position")
        await driver.connect()
        await rig.clock.sleep(0.3)
        estimate = by_name(await driver.preflight())[CheckName.ESTIMATE]
        assert not estimate.passed and "not converged" in estimate.detail and "are mocap poses forwarded?" in estimate.detail
        truth_m = rig.fleet.position_m(0)
        assert np.linalg.norm(driver.state.position_m - truth_m) > 0.5, "reset: the estimate is at kalman.initialX/Y/Z"
        for _ in range(40):  # 2 s of mocap at 20 Hz
            await driver.send_external_pose(Pose(rig.fleet.position_m(0), time_s=rig.clock.now_s()))
            await rig.clock.sleep(0.05)
        await rig.clock.sleep(0.25)  # the next variance sample
        estimate = by_name(await driver.preflight())[CheckName.ESTIMATE]
        assert estimate.passed, estimate.detail
        assert float(np.max(rig.fleet.estimator.variance_m2[0])) < ESTIMATE_VARIANCE_MAX_M2
        assert np.linalg.norm(driver.state.position_m - rig.fleet.position_m(0)) < 0.1, "within what preflight's mocap check allows"


async def test_preflight_before_connect_fails_every_check(toc_cache_dir) -> None:
    async with crazyflie_rig(cache_dir=toc_cache_dir) as rig:
        checks = by_name(await rig.driver(0).preflight())
        assert not any(check.passed for check in checks.values())
        assert checks[CheckName.FIRMWARE].detail == "unknown firmware (not connected)"
