"""examples/lab-crazyflie.yaml: three Crazyflies under OptiTrack, poses forwarded, the Kalman estimator."""

from __future__ import annotations

from pathlib import Path

import pytest

from drivers.crazyflie.options import ESTIMATORS, parse_options
from drivers.preflight import CheckName
from gcs.config.loader import load_mission
from tests.crazyflie.harness import crazyflie_rig

LAB_FILE = Path(__file__).resolve().parents[2] / "examples" / "lab-crazyflie.yaml"


def test_the_lab_file_forwards_mocap_poses_to_kalman_estimators() -> None:
    mission = load_mission(LAB_FILE)
    assert mission.pose_source == "mocap" and mission.mocap.forward_to_vehicles
    assert mission.mocap.zenoh.connect == ("tcp/127.0.0.1:7447",) and mission.mocap.zenoh.listen == ()
    assert [vehicle.mocap_body for vehicle in mission.vehicles] == ["cf1", "cf2", "cf3"]
    for vehicle in mission.vehicles:
        options = parse_options(vehicle.id, vehicle.address, vehicle.options)
        assert options.estimator == ESTIMATORS["kalman"] and options.reset_estimator and options.external_pose == "pose"
        assert set(options.parameters) == {"locSrv.extPosStdDev", "locSrv.extQuatStdDev"}
        assert vehicle.battery_cells == 1
    assert mission.safety.battery.cells == 1 and mission.preflight.enabled


async def test_the_lab_files_vehicle_options_fail_preflight_in_the_sitl_without_poses(toc_cache_dir) -> None:
    vehicle = load_mission(LAB_FILE).vehicles[0]
    async with crazyflie_rig(cache_dir=toc_cache_dir) as rig:
        driver = rig.driver(0, **{**vehicle.options, "toc_cache_dir": str(toc_cache_dir)})
        await driver.connect()
        assert rig.fleet.param(0, "locSrv.extPosStdDev") == pytest.approx(0.005)
        assert rig.fleet.param(0, "locSrv.extQuatStdDev") == pytest.approx(0.008)
        estimate = {result.check: result for result in await driver.preflight()}[CheckName.ESTIMATE]
        assert not estimate.passed and "are mocap poses forwarded?" in estimate.detail
