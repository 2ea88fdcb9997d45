"""The SITL Crazyflie answers a plain cflib client over CRTP/UDP on 127.0.0.1."""

from __future__ import annotations

import asyncio
import math
import warnings

import numpy as np
import pytest
from cflib.crtp.udpdriver import UdpDriver

from sim.sitl.crazyflie import PROTOCOL_VERSION, SupervisorState
from sim.sitl.crazyflie.firmware import WDT_SHUTDOWN_S, WDT_STABILIZE_S
from sim.vehicle_model import MultirotorParams
from tests.crazyflie.cflib_client import CflibClient
from tests.crazyflie.harness import crazyflie_rig, free_scan_port

pytestmark = pytest.mark.wall_clock  # real time: tests/conftest.py starts these files first

HOVER_Z_M = 0.8
TICK_EPSILON_S = 1e-6
"""Firmware ticks fall on the 10 ms grid; a watchdog limit of 2.0 s may read 1.99999999999998."""


async def test_cflib_scan_finds_the_vehicle_on_the_scan_ports() -> None:
    port = free_scan_port()
    async with crazyflie_rig(ports=[port]) as rig:
        found = await asyncio.to_thread(UdpDriver().scan_interface)
        assert [f"udp://127.0.0.1:{port}", ""] in found
        assert rig.fleet.uri(0) == f"udp://127.0.0.1:{port}"
        assert rig.fleet.services.counts[0].null_packets >= 1


async def test_a_full_cflib_connection_and_the_toc_cache(toc_cache_dir) -> None:
    async with crazyflie_rig() as rig:
        cold = tmp_cache = toc_cache_dir / "cold"
        client = CflibClient(rig.clock, rig.fleet.uri(0), tmp_cache)
        await client.connect()
        cf = client.cf
        assert cf.platform.get_protocol_version() == PROTOCOL_VERSION
        assert cf.param.toc.get_element_by_complete_name("stabilizer.estimator") is not None
        assert cf.log.toc.get_element_by_complete_name("supervisor.info").ctype == "uint16_t"
        assert float(cf.param.get_value("locSrv.extPosStdDev")) == np.float32(0.01)
        assert len(list(cold.glob("*.json"))) == 2, "the log and parameter TOCs are cached by their CRCs"
        toc_requests = rig.fleet.stats().vehicles[0].packets
        await client.close()
        again = CflibClient(rig.clock, rig.fleet.uri(0), tmp_cache)
        await again.connect()
        assert rig.fleet.stats().vehicles[0].packets - toc_requests < toc_requests / 2, (
            "the second connection reads the TOCs from the cache"
        )
        await again.close()


async def test_parameters_read_and_write(toc_cache_dir) -> None:
    async with crazyflie_rig() as rig:
        client = CflibClient(rig.clock, rig.fleet.uri(0), toc_cache_dir)
        await client.connect()
        cf = client.cf
        assert cf.param.get_value("stabilizer.estimator") == "0"
        echoes = []
        cf.param.add_update_callback(group="stabilizer", name="estimator", cb=lambda name, value: echoes.append(value))
        cf.param.set_value("stabilizer.estimator", 2)
        cf.param.set_value("locSrv.extQuatStdDev", 0.05)
        await client.wait(
            lambda: echoes == ["2"] and math.isclose(rig.fleet.param(0, "locSrv.extQuatStdDev"), 0.05, rel_tol=1e-6), 2.0, "the writes"
        )
        assert rig.fleet.param(0, "stabilizer.estimator") == 2
        cf.param.request_param_update("stabilizer.estimator")
        await client.wait(lambda: len(echoes) == 2, 2.0, "a read back")
        assert echoes[-1] == "2"
        await client.close()


async def test_a_log_block_streams_at_its_period(toc_cache_dir) -> None:
    async with crazyflie_rig() as rig:
        client = CflibClient(rig.clock, rig.fleet.uri(0), toc_cache_dir)
        await client.connect()
        samples = client.log_block("pose", ["stateEstimate.x", "stateEstimate.y", "stateEstimate.z", "pm.vbat", "supervisor.info"], 50)
        await client.wait(lambda: len(samples) >= 21, 3.0, "21 samples")
        stamps = np.array([stamp for stamp, _ in samples])
        assert set(np.diff(stamps).tolist()) == {50}, "the firmware timestamps are 50 ms apart"
        x, y, z = (samples[-1][1][f"stateEstimate.{axis}"] for axis in "xyz")
        assert np.allclose([x, y, z], rig.fleet.position_m(0), atol=1e-5)
        assert 3.0 < samples[-1][1]["pm.vbat"] <= 4.25, "a 1S LiPo"
        assert samples[-1][1]["supervisor.info"] & 1, "can be armed"
        await client.close()


def _arm_and_take_off(client: CflibClient) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        client.cf.platform.send_arming_request(True)
    client.cf.high_level_commander.takeoff(HOVER_Z_M, 1.0)


async def test_high_level_takeoff_and_land_then_disarm(toc_cache_dir) -> None:
    async with crazyflie_rig(world_options={"params": MultirotorParams(landing_speed_mps=0.5)}) as rig:
        client = CflibClient(rig.clock, rig.fleet.uri(0), toc_cache_dir)
        await client.connect()
        status = client.log_block("status", ["supervisor.info", "stateEstimate.z"], 20)
        client.cf.high_level_commander.takeoff(HOVER_Z_M, 1.0)
        await rig.clock.sleep(0.5)
        assert rig.fleet.position_m(0)[2] == 0.0, "no motor runs before the arming request"
        _arm_and_take_off(client)
        await client.wait(lambda: abs(rig.fleet.position_m(0)[2] - HOVER_Z_M) < 0.03, 3.0, "the take-off height")
        assert status[-1][1]["supervisor.info"] & 0b11010 == 0b11010, "armed, can fly, is flying"
        await rig.clock.sleep(WDT_SHUTDOWN_S + 0.2)
        assert rig.fleet.supervisor_state(0) is SupervisorState.FLYING, "the high-level commander feeds the watchdog"
        client.cf.high_level_commander.land(0.0, 2.0)
        await client.wait(lambda: rig.fleet.position_m(0)[2] == 0.0 and not rig.fleet.armed(0), 6.0, "down and disarmed")
        await client.wait(
            lambda: status[-1][1]["supervisor.info"] & 0b10011 == 0b00001, 1.0, "the log to say: can be armed, not armed, not flying"
        )
        await client.close()


async def test_the_commander_watchdog_levels_out_after_half_a_second_and_stops_the_motors_after_two(toc_cache_dir) -> None:
    async with crazyflie_rig() as rig:
        client = CflibClient(rig.clock, rig.fleet.uri(0), toc_cache_dir)
        await client.connect()
        _arm_and_take_off(client)
        await client.wait(lambda: abs(rig.fleet.position_m(0)[2] - HOVER_Z_M) < 0.03, 3.0, "the take-off height")
        world, row = rig.world, int(rig.fleet.world_indices[0])
        end_s = rig.clock.now_s() + 1.0
        while rig.clock.now_s() < end_s:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                client.cf.commander.send_velocity_world_setpoint(0.4, 0.0, 0.0, 0.0)
            last_setpoint_s = rig.clock.now_s()
            await rig.clock.sleep(0.05)
        assert world.velocity_mps(row)[0] > 0.3, "tracking the stream"
        await rig.clock.sleep(WDT_STABILIZE_S - 0.15)
        assert rig.fleet.supervisor_state(0) is SupervisorState.FLYING
        assert world.velocity_mps(row)[0] > 0.3, "the last setpoint still flies until the watchdog"
        await client.wait(lambda: rig.fleet.supervisor_state(0) is SupervisorState.LEVEL_OUT, 0.5, "level out")
        assert rig.clock.now_s() - last_setpoint_s >= WDT_STABILIZE_S - TICK_EPSILON_S
        await rig.clock.sleep(0.6)
        assert abs(world.velocity_mps(row)[0]) < 0.05, "levelled out: no more sideways motion"
        assert abs(rig.fleet.position_m(0)[2] - HOVER_Z_M) < 0.05, "the height is kept"
        await client.wait(lambda: rig.fleet.supervisor_state(0) is SupervisorState.LOCKED, 1.5, "the shutdown")
        locked_after_s = rig.clock.now_s() - last_setpoint_s
        assert WDT_SHUTDOWN_S - TICK_EPSILON_S <= locked_after_s <= WDT_SHUTDOWN_S + 0.2
        await client.wait(lambda: rig.fleet.position_m(0)[2] == 0.0, 1.5, "the fall")
        await client.wait(lambda: "Locked, reboot required" in client.console_text(), 1.0, "the console")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            client.cf.platform.send_arming_request(True)
        await rig.clock.sleep(0.2)
        assert not rig.fleet.armed(0), "locked until a reboot"
        rig.fleet.reboot(0)
        assert rig.fleet.supervisor_state(0) is SupervisorState.PRE_FLIGHT
        await client.close()


async def test_localization_emergency_stop_and_its_watchdog(toc_cache_dir) -> None:
    async with crazyflie_rig(2, positions_m=np.array([[1.0, 1.0, 0.0], [3.0, 3.0, 0.0]])) as rig:
        clients = [CflibClient(rig.clock, rig.fleet.uri(index), toc_cache_dir) for index in range(2)]
        for client in clients:
            await client.connect()
            _arm_and_take_off(client)
        await clients[0].wait(lambda: min(rig.fleet.position_m(i)[2] for i in range(2)) > HOVER_Z_M - 0.03, 3.0, "both up")
        clients[0].cf.loc.send_extpose([1.0, 1.0, HOVER_Z_M], [0.0, 0.0, 0.0, 1.0])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            clients[0].cf.loc.send_emergency_stop()
            clients[1].cf.loc.send_emergency_stop_watchdog()
        await clients[0].wait(lambda: rig.fleet.supervisor_state(0) is SupervisorState.LOCKED, 0.5, "the emergency stop")
        assert rig.fleet.supervisor_state(1) is SupervisorState.FLYING
        await clients[1].wait(lambda: rig.fleet.supervisor_state(1) is SupervisorState.LOCKED, 1.5, "the emergency stop watchdog")
        stats = rig.fleet.stats().vehicles
        assert stats[0].external_poses == 1 and stats[0].lock_reason == "Emergency stop"
        assert "watchdog" in stats[1].lock_reason
        for client in clients:
            await client.close()
