"""The Crazyflie driver beyond the conformance suite: options, parameters, poses, link loss."""

from __future__ import annotations

import socket

import numpy as np
import pytest

from drivers.base import DriverContext, VehicleSpec
from drivers.crazyflie.driver import CrazyflieDriver, Intent
from drivers.crazyflie.errors import CrazyflieConfigError, ParameterRejected
from drivers.errors import CommandTimeout, LinkLost, NotReady
from drivers.events import (
    CommandEvent,
    FailsafeTriggered,
    LinkChanged,
    Severity,
    VehicleMessage,
)
from drivers.registry import load_driver_class
from drivers.state import FlightState, LinkState, Pose
from sim.kernel.clock import SimClock
from sim.sitl.crazyflie import SupervisorState
from sim.sitl.crazyflie.firmware import Source
from tests.crazyflie.harness import crazyflie_rig, free_udp_ports
from tests.crazyflie.test_conformance import CRAZYFLIE_PHYSICS
from tests.drivers.conformance import Recorder, stream_velocity, wait_until

pytestmark = pytest.mark.wall_clock  # real time: tests/conftest.py starts these files first


def spec(address: str = "udp://127.0.0.1:19850", **options: object) -> VehicleSpec:
    return VehicleSpec("cf1", "crazyflie", address, options)


def test_the_entry_point_names_the_driver() -> None:
    assert load_driver_class("crazyflie") is CrazyflieDriver


@pytest.mark.parametrize(
    ("address", "options", "message"),
    [
        ("", {}, "address: a cflib URI is required"),
        ("udp://127.0.0.1", {}, "is not a cflib URI"),
        ("radio://0/200/2M/E7E7E7E701", {}, "radio channel 200"),
        ("radio://0/80/2M/E7E7E7E701", {"estimatr": "kalman"}, "options.estimatr: unknown option"),
        ("radio://0/80/2M/E7E7E7E701", {"estimator": "kalmann"}, "options.estimator: expected one of auto, complementary, kalman, ukf"),
        ("radio://0/80/2M/E7E7E7E701", {"stream_rate_hz": 2}, "options.stream_rate_hz: must be within 4..100"),
        ("radio://0/80/2M/E7E7E7E701", {"parameters": {"extPosStdDev": 1}}, "options.parameters: parameter names are group.name"),
        (
            "radio://0/80/2M/E7E7E7E701",
            {"parameters": {"locSrv.extPosStdDev": "x"}},
            "options.parameters: locSrv.extPosStdDev: expected a finite number",
        ),
        ("radio://0/80/2M/E7E7E7E701", {"external_pose": "both"}, "options.external_pose: expected one of pose, position, off"),
        ("radio://0/80/2M/E7E7E7E701", {"reconnect": "yes"}, "options.reconnect: expected true or false"),
    ],
)
def test_bad_addresses_and_options_name_the_key(address: str, options: dict, message: str) -> None:
    with pytest.raises(CrazyflieConfigError, match=message.replace(".", r"\.")):
        CrazyflieDriver(spec(address, **options), DriverContext(clock=SimClock()))


async def test_connect_to_nothing_fails_with_a_typed_error(toc_cache_dir) -> None:
    clock = SimClock(realtime=True)
    (port,) = free_udp_ports(1)
    refused = CrazyflieDriver(spec(f"udp://127.0.0.1:{port}", toc_cache_dir=str(toc_cache_dir)), DriverContext(clock=clock))
    with pytest.raises(LinkLost, match="failed"):
        await refused.connect(timeout_s=2.0)  # nothing bound: the port is unreachable
    assert refused.state.link_state is LinkState.DISCONNECTED
    silent_socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    silent_socket.bind(("127.0.0.1", 0))
    try:
        silent = CrazyflieDriver(
            spec(f"udp://127.0.0.1:{silent_socket.getsockname()[1]}", toc_cache_dir=str(toc_cache_dir)), DriverContext(clock=clock)
        )
        with pytest.raises(CommandTimeout, match=r"no answer from udp://127\.0\.0\.1:.* within 0\.5 s"):
            await silent.connect(timeout_s=0.5)  # bound, never answers
        assert silent.state.link_state is LinkState.DISCONNECTED
        await silent.close()
    finally:
        silent_socket.close()


async def test_connect_sets_the_mission_parameters(toc_cache_dir) -> None:
    async with crazyflie_rig(cache_dir=toc_cache_dir) as rig:
        driver = rig.driver(0, estimator="kalman", controller="mellinger", reset_estimator=True, parameters={"locSrv.extPosStdDev": 0.005})
        await driver.connect()
        assert rig.fleet.param(0, "stabilizer.estimator") == 2
        assert rig.fleet.param(0, "stabilizer.controller") == 2
        assert rig.fleet.param(0, "locSrv.extPosStdDev") == pytest.approx(0.005)
        set_events = [event.reason for event in rig.recorder.events_of(CommandEvent) if event.command == "set_parameter"]
        assert set_events[:3] == ["stabilizer.estimator = 2", "stabilizer.controller = 2", "locSrv.extPosStdDev = 0.005"]
        assert driver.protocol_version == 12 and driver.state.firmware == "crazyflie 2026.08 (protocol 12)"
        unknown = rig.driver(0, parameters={"nope.nothing": 1})
        with pytest.raises(ParameterRejected, match=r"nope\.nothing.*not in the Crazyflie's parameter TOC"):
            await unknown.connect()
        read_only = rig.driver(0, parameters={"firmware.revision0": 1})
        with pytest.raises(ParameterRejected, match="read-only"):
            await read_only.connect()


async def test_external_poses_are_forwarded_thinned_to_their_rate(toc_cache_dir) -> None:
    async with crazyflie_rig(cache_dir=toc_cache_dir) as rig:
        driver = rig.driver(0, external_pose_rate_hz=20)
        await driver.connect()
        start_s = rig.clock.now_s()
        for step in range(100):
            await driver.send_external_pose(Pose(np.array([1.0, 2.0 + step * 0.001, 0.0]), (1.0, 0.0, 0.0, 0.0), rig.clock.now_s()))
            await rig.clock.sleep(0.01)
        elapsed_s = rig.clock.now_s() - start_s
        await rig.clock.sleep(0.1)
        received = rig.fleet.stats().vehicles[0].external_poses
        assert driver.external_poses_sent == received
        assert abs(received - 20 * elapsed_s) <= 3, f"{received} poses in {elapsed_s:.2f} s at 20 Hz"
        assert driver.external_poses_dropped == 100 - received
        assert rig.fleet.firmware.external_position_m[0] == pytest.approx([1.0, 2.1, 0.0], abs=0.02), (
            "the SITL's locSrv has the latest pose"
        )


async def test_arming_console_and_the_supervisor_port_of_newer_firmware(toc_cache_dir) -> None:
    async with crazyflie_rig(cache_dir=toc_cache_dir, protocol_version=12) as rig:
        driver = rig.driver(0)
        await driver.connect()
        assert driver.protocol_version == 12
        await driver.arm()
        assert rig.fleet.stats().vehicles[0].arming_requests == 1 and rig.fleet.services.counts[0].unknown_port == 0
        await wait_until(
            rig.clock,
            lambda: any("Ready to fly" in event.reason for event in rig.recorder.events_of(VehicleMessage)),
            1.0,
            "the console line",
        )
        await driver.takeoff(0.4, 0.4)
        await driver.emergency_stop()
        await wait_until(
            rig.clock, lambda: driver.state.flight_state is FlightState.STOPPED and rig.fleet.position_m(0)[2] == 0.0, 2.0, "the stop"
        )
        assert rig.fleet.supervisor_state(0) is SupervisorState.LOCKED
        critical = [event for event in rig.recorder.events_of(VehicleMessage) if event.severity is Severity.CRITICAL]
        assert critical and "Locked, reboot required" in critical[0].reason
        with pytest.raises(NotReady):
            await driver.takeoff(0.5, 1.0)


async def test_a_radio_cut_while_tracking_is_lost_then_the_firmware_locks_and_the_driver_says_so(toc_cache_dir) -> None:
    async with crazyflie_rig(cache_dir=toc_cache_dir) as rig:
        driver = rig.driver(0, link_timeout_s=0.5)
        await driver.connect()
        await driver.arm()
        await driver.takeoff(0.5, 0.5)
        await stream_velocity(rig_harness := _Harness(driver, rig.clock), np.array([0.2, 0.0, 0.0]), 0.5, 10.0)
        rig.fleet.pause_link(0)
        cut_s = rig.clock.now_s()
        await wait_until(rig.clock, lambda: driver.state.link_state is LinkState.LOST, 1.5, "LOST")
        assert 0.5 - 0.1 <= rig.clock.now_s() - cut_s <= 0.5 + 0.5  # from the last packet, up to a sample period before the cut
        with pytest.raises(LinkLost):
            await driver.set_velocity(np.array([0.2, 0.0, 0.0]))
        await wait_until(rig.clock, lambda: rig.fleet.supervisor_state(0) is SupervisorState.LOCKED, 3.0, "the firmware's watchdog")
        assert rig.clock.now_s() - cut_s >= 2.0 - 0.1, (
            "alone, the vehicle locks 2 s after its last setpoint (sent up to 0.05 s before the cut)"
        )
        rig.fleet.resume_link(0)
        await wait_until(
            rig.clock,
            lambda: driver.state.link_state is LinkState.CONNECTED and driver.state.flight_state is FlightState.STOPPED,
            1.5,
            "back, stopped",
        )
        changes = [(event.old, event.new) for event in rig.recorder.events_of(LinkChanged)]
        assert (LinkState.CONNECTED, LinkState.LOST) in changes and (LinkState.LOST, LinkState.CONNECTED) in changes
        failsafes = rig.recorder.events_of(FailsafeTriggered)
        assert failsafes[-1].action == "motors off" and "locked" in failsafes[-1].reason  # its console line was lost with the radio
        assert driver.intent is Intent.STOPPED and rig_harness is not None


async def test_cflib_losing_the_link_reconnects_when_the_vehicle_is_back(toc_cache_dir) -> None:
    async with crazyflie_rig(cache_dir=toc_cache_dir, ports=[0]) as rig:  # restarted, the vehicle binds the port it got
        driver = rig.driver(0, reconnect_interval_s=0.3)
        await driver.connect()
        rig.fleet.close()  # the port goes away: cflib's pings come back unreachable
        await wait_until(rig.clock, lambda: driver.state.link_state is LinkState.LOST, 2.0, "LOST")
        rig.fleet.start()
        await wait_until(rig.clock, lambda: driver.state.link_state is LinkState.CONNECTED, 5.0, "reconnected")
        assert any(event.command == "reconnect" for event in rig.recorder.events_of(CommandEvent))
        await driver.arm()
        assert rig.fleet.armed(0)


async def test_close_while_airborne_lands_on_the_high_level_commander(toc_cache_dir) -> None:
    async with crazyflie_rig(cache_dir=toc_cache_dir, world_options={"params": CRAZYFLIE_PHYSICS}) as rig:
        driver = rig.driver(0)
        await driver.connect()
        await driver.arm()
        await driver.takeoff(0.4, 0.4)
        await driver.set_velocity(np.array([0.1, 0.0, 0.0]))
        await driver.close()
        assert rig.recorder.events_of(FailsafeTriggered)[-1].action == "land"
        await wait_until(rig.clock, lambda: rig.fleet.position_m(0)[2] == 0.0 and not rig.fleet.armed(0), 4.0, "landed")
        assert rig.fleet.supervisor_state(0) is SupervisorState.PRE_FLIGHT, "landed, not dropped"


async def test_a_new_session_takes_off_after_cflibs_closing_stop_setpoint(toc_cache_dir) -> None:
    """cflib's close sends a low-level (zero-thrust) setpoint, which keeps the commander's priority
    from the high-level commander; the next session's take-off hands it back first."""
    async with crazyflie_rig(cache_dir=toc_cache_dir) as rig:
        first = rig.driver(0)
        await first.connect()
        await first.close()
        assert rig.fleet.firmware.source[0] == Source.LOW_LEVEL
        second = rig.driver(0)
        await second.connect()
        await second.arm()
        await second.takeoff(0.3, 0.3)
        assert abs(rig.fleet.position_m(0)[2] - 0.3) <= 0.1


class _Harness:
    """What :func:`stream_velocity` needs of a harness."""

    def __init__(self, driver: CrazyflieDriver, clock) -> None:
        self.driver = driver
        self.clock = clock
        self.recorder = Recorder()
