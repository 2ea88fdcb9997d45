"""The SITL Crazyflie's position estimate: it drifts without external poses and follows them (SimClock)."""

from __future__ import annotations

import asyncio
import struct

import numpy as np
import pytest

from sim.kernel.clock import SimClock
from sim.sitl.crazyflie import CrazyflieSitlFleet
from sim.sitl.crazyflie.crtp import Packet, Port
from sim.sitl.crazyflie.drift_report import drift
from sim.sitl.crazyflie.drift_report import main as drift_main
from sim.sitl.crazyflie.estimator import INITIAL_STD_DEV_M, TRUTH_VARIANCE_M2, FleetEstimator
from sim.sitl.crazyflie.log_blocks import CMD_CREATE_BLOCK_V2, CMD_START_LOGGING, DATA_CHANNEL, SETTINGS_CHANNEL
from sim.sitl.crazyflie.log_toc import LOG_TOC
from sim.sitl.crazyflie.params import PARAM_INDEX
from sim.sitl.crazyflie.services import LOC_EXT_POSE, LOC_GENERIC_CHANNEL
from sim.sitl.crazyflie.toc import LogType
from tests.crazyflie.harness import make_world
from tests.crazyflie.test_firmware import fly_for
from tests.crazyflie.test_malformed import RawCrtp

START_M = np.array([[1.0, 1.0, 0.0], [2.5, 1.0, 0.0]])


def fleet_on(clock: SimClock, **options) -> CrazyflieSitlFleet:
    fleet = CrazyflieSitlFleet(make_world(clock), START_M, ports=[0, 0], **options)
    fleet.start()
    return fleet


def extpose(position_m: np.ndarray) -> Packet:
    """A localization ``extpose`` packet, as cflib's ``send_extpose`` builds it."""
    return Packet(Port.LOCALIZATION, LOC_GENERIC_CHANNEL, struct.pack("<Bfffffff", LOC_EXT_POSE, *position_m, 0.0, 0.0, 0.0, 1.0))


def errors_m(fleet: CrazyflieSitlFleet) -> np.ndarray:
    return np.array([np.linalg.norm(fleet.estimate_m(index) - fleet.position_m(index)) for index in range(fleet.count)])


async def test_without_external_poses_the_estimate_drifts_and_its_variance_grows() -> None:
    clock = SimClock()
    fleet = fleet_on(clock, external_positioning=True, seed=3)
    await fly_for(clock, 10.0, 0.05)
    drift_m = errors_m(fleet)
    assert np.all(drift_m > 0.1), f"10 s without poses: estimates only {drift_m} m off"
    assert np.all(fleet.estimator.variance_m2 > 1e-3)
    truth = fleet_on(SimClock(), seed=3)  # the default profile: the estimate is the simulated position
    await fly_for(truth.world.clock, 10.0, 0.05)
    assert np.all(errors_m(truth) == 0.0) and np.all(truth.estimator.variance_m2 == TRUTH_VARIANCE_M2)
    fleet.close()
    truth.close()


async def test_the_drift_is_seeded() -> None:
    drifts = []
    for _ in range(2):
        clock = SimClock()
        fleet = fleet_on(clock, external_positioning=True, seed=11)
        await fly_for(clock, 3.0, 0.05)
        drifts.append(fleet.estimator.offset_m.copy())
        fleet.close()
    assert np.array_equal(drifts[0], drifts[1])


async def test_with_external_poses_the_estimate_follows_the_truth() -> None:
    clock = SimClock()
    fleet = fleet_on(clock, external_positioning=True, seed=3)
    await fly_for(clock, 5.0, 0.05)
    assert np.all(errors_m(fleet) > 0.05)
    for _ in range(100):  # 2 s of mocap at 50 Hz, vehicle 0 only
        fleet.services.handle(0, extpose(fleet.position_m(0)))
        await fly_for(clock, 0.02)
    error_m = errors_m(fleet)
    assert error_m[0] < 0.01, f"with poses the estimate is {error_m[0]:.3f} m off"
    assert np.all(fleet.estimator.variance_m2[0] < 1e-4)
    assert error_m[1] > 0.1 and np.all(fleet.estimator.variance_m2[1] > 1e-3), "vehicle 1 got no poses"
    assert fleet.stats().vehicles[0].external_poses == 100
    fleet.close()


async def test_the_logged_state_estimate_is_the_estimate_not_the_truth() -> None:
    clock = SimClock()
    fleet = fleet_on(clock, external_positioning=True, seed=3)
    client = RawCrtp(fleet.ports[0])
    try:
        await fly_for(clock, 5.0, 0.05)
        variables = ("stateEstimate.x", "stateEstimate.y", "stateEstimate.z", "kalman.varPX")
        operations = b"".join(struct.pack("<BH", LogType.FLOAT, LOG_TOC.index_of[name]) for name in variables)  # float, 16-bit id
        client.send(Port.LOG, SETTINGS_CHANNEL, bytes((CMD_CREATE_BLOCK_V2, 1)) + operations)
        client.send(Port.LOG, SETTINGS_CHANNEL, bytes((CMD_START_LOGGING, 1, 10)))  # every 100 ms
        samples: list[tuple[float, ...]] = []
        for _ in range(50):
            await asyncio.sleep(0.005)  # let the loop read the sockets
            await fly_for(clock, 0.02)
            samples += [
                struct.unpack_from("<ffff", packet.data, 4)
                for packet in client.received()
                if packet.port == Port.LOG and packet.channel == DATA_CHANNEL
            ]
            if samples:
                break
        assert samples, "no log data"
        x, y, z, variance = samples[-1]
        assert [x, y, z] == pytest.approx(fleet.estimate_m(0), abs=0.02), "stateEstimate is the estimate"
        assert np.linalg.norm(np.array([x, y, z]) - fleet.position_m(0)) > 0.05, "and not the truth"
        assert variance == pytest.approx(fleet.estimator.variance_m2[0, 0], rel=0.1)
    finally:
        client.close()
        fleet.close()


async def test_selecting_the_kalman_estimator_needs_external_poses_and_a_reset_forgets_the_position() -> None:
    clock = SimClock()
    fleet = fleet_on(clock, seed=3)
    estimator = PARAM_INDEX["stabilizer.estimator"]
    fleet.services.handle(1, Packet(Port.PARAM, 2, struct.pack("<HB", estimator, 2)))  # vehicle 1: Kalman
    assert fleet.param(1, "stabilizer.estimator") == 2
    await fly_for(clock, 5.0, 0.05)
    error_m = errors_m(fleet)
    assert error_m[0] == 0.0 and error_m[1] > 0.05
    reset = PARAM_INDEX["kalman.resetEstimation"]
    fleet.services.handle(1, Packet(Port.PARAM, 2, struct.pack("<HB", reset, 1)))
    assert fleet.estimate_m(1) == pytest.approx([0.0, 0.0, 0.0], abs=1e-6), "at kalman.initialX/Y/Z"
    assert fleet.estimator.variance_m2[1] == pytest.approx(INITIAL_STD_DEV_M**2)
    fleet.close()


def test_the_estimator_refuses_an_unseeded_generator() -> None:
    with pytest.raises(TypeError, match=r"numpy\.random\.Generator"):
        FleetEstimator(2, 7)  # type: ignore[arg-type]


def test_the_drift_report_shows_poses_hold_the_estimate(capsys) -> None:
    alone_m, alone_var = drift(5, 5.0, None, 1)
    held_m, held_var = drift(5, 5.0, 50.0, 1)
    assert np.all(held_m < 0.05) and np.median(alone_m) > 5 * np.median(held_m)
    assert np.all(held_var < 1e-3) and np.all(alone_var > 1e-3)
    assert drift_main(["--count", "3", "--seconds", "2"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in lines] == ["2 s, no poses", "2 s, poses at 50 Hz"]
