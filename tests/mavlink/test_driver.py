"""What is special to the MAVLink driver: options, typed refusals, link loss, signing, tlogs, shared links."""

from __future__ import annotations

import asyncio
import hashlib

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from drivers.base import DriverContext, VehicleSpec
from drivers.errors import CommandRejected, CommandTimeout, LinkLost, NotReady
from drivers.events import CommandEvent, FailsafeTriggered, LinkChanged, VehicleMessage
from drivers.mavlink.dialect import MavResult
from drivers.mavlink.driver import FLIGHT_LOG_RESOURCE, MavlinkDriver
from drivers.mavlink.errors import MavlinkConfigError, ParameterRejected
from drivers.mavlink.link import POOL_RESOURCE
from drivers.registry import create_driver
from drivers.state import FlightState, LinkState, Pose
from sim.kernel.clock import SimClock
from sim.sitl.mavlink import Autopilot, px4_ports
from sim.sitl.mavlink.placement import free_px4_base_port
from tests.drivers.conformance import Recorder, wait_until
from tests.mavlink.harness import GCS_ANY_PORT, listening_gcs, run_for, sitl_rig


async def fly(driver: MavlinkDriver, height_m: float = 1.0) -> None:
    await driver.connect()
    await driver.arm()
    await driver.takeoff(height_m, 2.0)


def spec(address: str = "udpin:127.0.0.1:14540", **options: object) -> VehicleSpec:
    return VehicleSpec("mav1", "mavlink", address, options)


# ------------------------------------------------------------------ options


def test_the_registry_builds_the_mavlink_driver() -> None:
    driver = create_driver(spec(system_id=3), DriverContext(clock=SimClock()))
    assert isinstance(driver, MavlinkDriver) and driver.kind == "mavlink"
    assert driver.options.system_id == 3 and driver.stream_rate_hz == 20.0


@pytest.mark.parametrize(
    ("address", "options", "message"),
    [
        ("", {}, "address: a pymavlink connection string is required"),
        ("radio://0/80", {}, "is not a connection string"),
        ("udpout:127.0.0.1:0", {}, "port in 1..65535"),
        ("udpin:127.0.0.1:99999", {}, "port in 1..65535 .or 0 for a port the system picks.$"),
        ("udpin::0", {}, "port in 1..65535"),
        ("udpin:127.0.0.1:14540", {"stream_hz": 20}, "options.stream_hz: unknown option"),
        ("udpin:127.0.0.1:14540", {"stream_rate_hz": 5}, "options.stream_rate_hz: must be within 10..200"),
        ("udpin:127.0.0.1:14540", {"system_id": 0}, "options.system_id: must be within 1..255"),
        ("udpin:127.0.0.1:14540", {"local_origin_m": [1, 2]}, "options.local_origin_m: expected 3 numbers"),
        ("udpin:127.0.0.1:14540", {"external_pose": "odometry"}, "options.external_pose: expected one of"),
        ("udpin:127.0.0.1:14540", {"parameters": {"COM_OF_LOSS_T": "fast"}}, "options.parameters: COM_OF_LOSS_T: expected a finite number"),
        ("udpin:127.0.0.1:14540", {"link_timeout_s": float("nan")}, "options.link_timeout_s: expected a finite number"),
    ],
)
def test_bad_options_name_the_key(address: str, options: dict, message: str) -> None:
    with pytest.raises(MavlinkConfigError, match=message):
        MavlinkDriver(spec(address, **options), DriverContext(clock=SimClock()))


def test_signing_keys_from_hex_or_passphrase() -> None:
    hex_key = "ab" * 32
    assert MavlinkDriver(spec(signing_key=hex_key), DriverContext(clock=SimClock())).options.signing_key == bytes.fromhex(hex_key)
    assert (
        MavlinkDriver(spec(signing_key="swarm lab"), DriverContext(clock=SimClock())).options.signing_key
        == hashlib.sha256(b"swarm lab").digest()
    )


# ------------------------------------------------------------------ connect


async def test_connect_finds_the_flavour_and_sets_the_telemetry_rates() -> None:
    for autopilot, name in ((Autopilot.PX4, "PX4"), (Autopilot.ARDUPILOT, "ArduPilot")):
        async with sitl_rig(autopilot) as rig:
            driver = rig.driver(0)
            await driver.connect()
            assert driver.flavour.name == name
            assert driver.state.link_state is LinkState.CONNECTED and driver.state.mode in ("HOLD", "STABILIZE")
            counted = driver.telemetry.counts.get("LOCAL_POSITION_NED", 0)
            await run_for(rig.clock, 2.0)
            assert 55 <= driver.telemetry.counts["LOCAL_POSITION_NED"] - counted <= 62, "30 Hz asked for and delivered"
            assert driver.telemetry.home_m is not None and np.allclose(driver.telemetry.home_m, rig.fleet.position_m(0), atol=1e-3)
            assert driver.state.battery_fraction == pytest.approx(1.0) and driver.state.battery_v == pytest.approx(4.2, abs=0.01)


async def test_connect_times_out_without_a_heartbeat() -> None:
    clock = SimClock()
    recorder = Recorder()
    driver = MavlinkDriver(spec(GCS_ANY_PORT, system_id=1), DriverContext(clock, recorder.on_state, recorder.on_event))
    with pytest.raises(CommandTimeout, match=r"^mav1: no heartbeat from udpin:127.0.0.1:0 \(system 1\) within 2 s$"):
        await driver.connect(timeout_s=2.0)
    assert clock.now_s() == pytest.approx(2.0, abs=0.05)
    assert driver.state.link_state is LinkState.DISCONNECTED
    await driver.close()


async def test_the_first_unclaimed_vehicle_is_taken_without_a_system_id() -> None:
    async with sitl_rig(Autopilot.PX4, 2, shared_port=True) as rig:
        first = rig.driver(0, system_id=None)
        second = rig.driver(1, address=rig.fleet.gcs_address(0), system_id=None)
        await first.connect()
        await second.connect()
        assert {first.system_id, second.system_id} == {1, 2}
        assert len(rig.resources[POOL_RESOURCE].links()) == 1, "one shared link"


async def test_two_vehicles_on_one_link_are_told_apart_by_system_id() -> None:
    async with sitl_rig(Autopilot.PX4, 2, shared_port=True) as rig:
        one = rig.driver(0)
        two = rig.driver(1, address=rig.fleet.gcs_address(0))
        await asyncio.gather(fly(one), fly(two, 1.5))
        velocities = {one: np.array([0.4, 0.0, 0.0]), two: np.array([0.0, -0.4, 0.0])}
        for _ in range(20):
            for driver, velocity in velocities.items():
                await driver.set_velocity(velocity)
            await run_for(rig.clock, 0.1)
        assert rig.world.velocity_mps(0) == pytest.approx([0.4, 0.0, 0.0], abs=0.05)
        assert rig.world.velocity_mps(1) == pytest.approx([0.0, -0.4, 0.0], abs=0.05)
        assert rig.fleet.position_m(1)[2] == pytest.approx(1.5, abs=0.1)
        assert one.state.position_m == pytest.approx(rig.fleet.position_m(0), abs=0.05)
        assert two.state.position_m == pytest.approx(rig.fleet.position_m(1), abs=0.05)
        await one.emergency_stop()
        await run_for(rig.clock, 1.0)
        assert not rig.fleet.armed(0) and rig.fleet.armed(1)
        link = one.link
        assert link is two.link and link.stats.lost == 0


async def test_px4_default_port_layout() -> None:
    base = free_px4_base_port(2)  # a contiguous layout (base + i, base + 40 + i) is numbers by nature: free a moment ago
    async with sitl_rig(Autopilot.PX4, 2, ports=px4_ports(2, base)) as rig:
        assert rig.fleet.ports == [base + 40, base + 41]
        drivers = [rig.driver(i, address=f"udpin:127.0.0.1:{base + i}") for i in range(2)]
        await asyncio.gather(*(fly(driver) for driver in drivers))
        assert [driver.state.flight_state for driver in drivers] == [FlightState.HOLDING] * 2


# --------------------------------------------------------- commands, refusals


async def test_a_refused_arm_is_a_typed_error_with_the_result_and_the_reason() -> None:
    async with sitl_rig(Autopilot.PX4, params={"EKF2_GPS_CTRL": 0, "EKF2_EV_CTRL": 15}) as rig:
        driver = rig.driver(0)
        await driver.connect()
        with pytest.raises(CommandRejected) as refused:
            await driver.arm()
        assert refused.value.result is MavResult.TEMPORARILY_REJECTED
        assert "position" in refused.value.reason and "MAV_RESULT_TEMPORARILY_REJECTED" in str(refused.value)
        assert any(event.command == "arm" and event.outcome == "CommandRejected" for event in rig.recorder.events_of(CommandEvent))
        assert any("Arming denied" in event.reason for event in rig.recorder.events_of(VehicleMessage))
        where = rig.fleet.position_m(0)
        for _ in range(10):
            await driver.send_external_pose(Pose(where + np.array([0.0, 0.0, 0.01]), (1.0, 0.0, 0.0, 0.0)))
            await run_for(rig.clock, 0.03)
        assert rig.fleet.state.vision_ned_m[0] == pytest.approx([where[1], where[0], -0.01])
        await driver.arm()
        assert driver.state.armed


async def test_ardupilot_refusal_carries_failed() -> None:
    async with sitl_rig(Autopilot.ARDUPILOT, params={"EK3_SRC1_POSXY": 6}) as rig:
        driver = rig.driver(0)
        await driver.connect()
        with pytest.raises(CommandRejected) as refused:
            await driver.arm()
        assert refused.value.result is MavResult.FAILED and "GUIDED" in refused.value.command


async def test_commands_retry_then_time_out_and_say_link_lost_when_it_is() -> None:
    async with sitl_rig(Autopilot.PX4) as rig:
        driver = rig.driver(0, ack_timeout_s=0.2, command_retries=2, link_timeout_s=1.0)
        await fly(driver)
        commands_before = rig.fleet.stats().vehicles[0].commands
        rig.fleet.pause_link(0, downlink=False)
        sent_before = driver._session.commands.sent
        with pytest.raises(CommandTimeout) as timed_out:
            await driver.emergency_stop()
        assert driver._session.commands.sent - sent_before == 3 and timed_out.value.timeout_s == pytest.approx(0.6)
        assert rig.fleet.stats().vehicles[0].commands == commands_before
        rig.fleet.pause_link(0)
        await run_for(rig.clock, 1.2)
        with pytest.raises(LinkLost):
            await driver.emergency_stop()


async def test_mission_parameters_are_set_and_confirmed() -> None:
    async with sitl_rig(Autopilot.PX4) as rig:
        driver = rig.driver(0, parameters={"COM_OF_LOSS_T": 0.8, "COM_OBL_RC_ACT": 5})
        await driver.connect()
        assert rig.fleet.param(0, "COM_OF_LOSS_T") == pytest.approx(0.8) and rig.fleet.param(0, "COM_OBL_RC_ACT") == 5
        assert await driver.parameters.get("COM_OBL_RC_ACT") == 5.0
        with pytest.raises(ParameterRejected, match="COM_FAIL_ACT_T"):
            await driver.parameters.set("COM_FAIL_ACT_T", 99.0)
    async with sitl_rig(Autopilot.ARDUPILOT) as rig:
        driver = rig.driver(0, parameters={"DISARM_DELAY": 4})
        await driver.connect()
        assert rig.fleet.param(0, "DISARM_DELAY") == 4
        with pytest.raises(CommandTimeout, match="NO_SUCH_PARAM"):
            await driver.parameters.get("NO_SUCH_PARAM")


# -------------------------------------------------------------- the stream


async def test_setpoints_stream_at_the_drivers_rate_whatever_the_callers_rate() -> None:
    async with sitl_rig(Autopilot.PX4) as rig:
        driver = rig.driver(0, stream_rate_hz=40)
        await fly(driver)
        before = rig.fleet.stats().vehicles[0].setpoints
        for _ in range(6):
            await driver.set_velocity(np.array([0.2, 0.0, 0.0]))
            await run_for(rig.clock, 0.5)
        received = rig.fleet.stats().vehicles[0].setpoints - before
        assert 115 <= received <= 125, f"{received} setpoints in 3 s at 40 Hz"
        assert not rig.recorder.events_of(FailsafeTriggered)
        assert driver.state.flight_state is FlightState.FLYING


async def test_a_vehicle_that_stops_hearing_the_gcs_fails_safe_and_the_driver_says_so() -> None:
    async with sitl_rig(Autopilot.PX4) as rig:
        driver = rig.driver(0)
        await fly(driver)
        rig.fleet.pause_link(0, downlink=False)  # the setpoint stream no longer reaches the vehicle
        with pytest.raises(NotReady, match="failsafe"):
            for _ in range(40):  # the mission goes on steering until the driver refuses
                await driver.set_velocity(np.array([0.2, 0.0, 0.0]))
                await run_for(rig.clock, 0.1)
        (event,) = rig.recorder.events_of(FailsafeTriggered)
        assert event.action == "hold" and "switched to HOLD by itself" in event.reason and "no offboard signal" in event.reason
        assert driver.state.flight_state is FlightState.FAILSAFE
        with pytest.raises(NotReady, match="failsafe"):
            await driver.hold()
        await wait_until(rig.clock, lambda: driver.state.flight_state is FlightState.LANDING, 6.0, "the failsafe landing")
        await wait_until(rig.clock, lambda: driver.state.flight_state is FlightState.LANDED, 10.0, "landed and disarmed")
        assert rig.fleet.position_m(0)[2] == pytest.approx(0.0, abs=1e-6)


async def test_link_loss_is_detected_in_time_and_recovers_by_itself() -> None:
    async with sitl_rig(Autopilot.PX4) as rig:
        driver = rig.driver(0, link_timeout_s=1.5)
        await fly(driver)
        await driver.set_velocity(np.array([0.3, 0.0, 0.0]))
        rig.fleet.pause_link(0)
        silent_s = rig.clock.now_s()
        await wait_until(rig.clock, lambda: driver.state.link_state is LinkState.LOST, 3.0, "LOST")
        lost = [event for event in rig.recorder.events_of(LinkChanged) if event.new is LinkState.LOST]
        assert len(lost) == 1 and 1.5 - 1.0 <= lost[0].time_s - silent_s <= 1.5 + 0.1, "within the timeout of the last heartbeat"
        assert driver.state.age_s(rig.clock.now_s()) > 0.45, "the last position keeps its age"
        with pytest.raises(LinkLost):
            await driver.set_velocity(np.array([0.3, 0.0, 0.0]))
        await driver.hold()
        assert rig.recorder.events_of(CommandEvent)[-1].outcome == "queued"
        rig.fleet.resume_link(0)
        await wait_until(rig.clock, lambda: driver.state.link_state is LinkState.CONNECTED, 2.0, "CONNECTED again")
        restored = [event for event in rig.recorder.events_of(LinkChanged) if event.old is LinkState.LOST]
        assert len(restored) == 1 and restored[0].new is LinkState.CONNECTED
        await wait_until(rig.clock, lambda: rig.fleet.mode_name(0) == "OFFBOARD", 3.0, "the vehicle back under the driver")
        await run_for(rig.clock, 3.0)
        assert driver.state.flight_state is FlightState.HOLDING
        await driver.set_velocity(np.array([0.0, 0.3, 0.0]))
        await run_for(rig.clock, 1.0)
        assert rig.world.velocity_mps(0)[1] == pytest.approx(0.3, abs=0.05)


async def test_low_battery_landing_is_the_vehicles_failsafe() -> None:
    async with sitl_rig(Autopilot.ARDUPILOT, world_options={"battery_capacity_s": 25.0}) as rig:
        driver = rig.driver(0)
        await fly(driver)
        await wait_until(rig.clock, lambda: rig.recorder.events_of(FailsafeTriggered), 30.0, "the battery failsafe")
        event = rig.recorder.events_of(FailsafeTriggered)[0]
        assert event.action == "land" and "LAND" in event.reason
        assert driver.state.flight_state is FlightState.LANDING
        await wait_until(rig.clock, lambda: driver.state.flight_state is FlightState.LANDED, 10.0, "landed")


async def test_close_in_flight_leaves_the_vehicle_holding_in_its_own_mode() -> None:
    async with sitl_rig(Autopilot.ARDUPILOT) as rig:
        driver = rig.driver(0)
        await fly(driver)
        await driver.set_velocity(np.array([0.3, 0.0, 0.0]))
        await run_for(rig.clock, 0.5)
        await driver.close()
        assert rig.fleet.mode_name(0) == "BRAKE"
        assert rig.recorder.events_of(FailsafeTriggered)[-1].action == "hold"
        await run_for(rig.clock, 2.0)
        assert float(np.linalg.norm(rig.world.velocity_mps(0))) < 0.05 and rig.fleet.position_m(0)[2] > 0.8


# -------------------------------------------------------- signing, tlog, input


async def test_signed_links_and_wrong_keys() -> None:
    key = bytes(range(32))
    async with sitl_rig(Autopilot.PX4, signing_key=key) as rig:
        signed = rig.driver(0, signing_key=key.hex())
        await fly(signed)
        assert signed.state.flight_state is FlightState.HOLDING
        await signed.land()
    async with sitl_rig(Autopilot.PX4, signing_key=key) as rig:
        wrong = rig.driver(0, signing_key="not the key")
        with pytest.raises(CommandTimeout):
            await wrong.connect(timeout_s=1.5)
        assert rig.resources[POOL_RESOURCE].links() == []
    async with sitl_rig(Autopilot.PX4, signing_key=key) as rig:
        unsigned = rig.driver(0, ack_timeout_s=0.2, command_retries=1)
        await unsigned.connect()  # it hears the signed vehicle; its requests go unanswered
        with pytest.raises(CommandTimeout):
            await unsigned.arm()
        assert rig.fleet.endpoint_of(0).stats.bad_signature >= 3, "its frames are dropped by the vehicle"
        assert not rig.fleet.armed(0)


async def test_all_traffic_goes_to_a_tlog_that_pymavlink_reads(tmp_path) -> None:
    flight_log = tmp_path / "flight-20240101T000000Z.mcap"
    async with sitl_rig(Autopilot.PX4) as rig:
        rig.resources[FLIGHT_LOG_RESOURCE] = str(flight_log)
        vehicle_port = rig.fleet.ports[0]
        driver = rig.driver(0)
        await fly(driver, 0.5)
        await stream_velocity_driver(driver, rig.clock)
        await driver.land()
        await driver.close()
    tlogs = list(tmp_path.glob("*.tlog"))
    assert [path.name for path in tlogs] == [f"flight-20240101T000000Z-udpout_127.0.0.1_{vehicle_port}.tlog"]
    reader = mavutil.mavlink_connection(str(tlogs[0]), dialect="ardupilotmega")
    kinds: dict[tuple[str, int], int] = {}
    stamps = []
    while (message := reader.recv_match()) is not None:
        kinds[(message.get_type(), message.get_srcSystem())] = kinds.get((message.get_type(), message.get_srcSystem()), 0) + 1
        stamps.append(message._timestamp)
    assert kinds[("HEARTBEAT", 255)] >= 2 and kinds[("HEARTBEAT", 1)] >= 2
    assert kinds[("SET_POSITION_TARGET_LOCAL_NED", 255)] > 20 and kinds[("COMMAND_LONG", 255)] >= 3
    assert kinds[("LOCAL_POSITION_NED", 1)] > 50 and kinds[("COMMAND_ACK", 1)] >= 3
    assert stamps == sorted(stamps)


async def stream_velocity_driver(driver: MavlinkDriver, clock) -> None:
    for _ in range(10):
        await driver.set_velocity(np.array([0.2, 0.0, 0.0]))
        await run_for(clock, 0.1)


async def test_malformed_input_to_the_driver_is_counted_and_dropped() -> None:
    clock = SimClock()
    async with (
        listening_gcs(clock) as (resources, gcs_port),
        sitl_rig(Autopilot.PX4, clock=clock, resources=resources, ports=[(0, gcs_port)]) as rig,
    ):
        driver = rig.driver(0, address=GCS_ANY_PORT)
        await driver.connect()
        assert driver.local_port == gcs_port
        import socket

        attacker = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            rng = np.random.default_rng(11)
            good = mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(mavlink.MAVLink(None, 1, 1))
            bad_crc = bytearray(good)
            bad_crc[-2] ^= 0x55
            datagrams = [rng.integers(0, 256, int(rng.integers(1, 400)), dtype=np.uint8).tobytes() for _ in range(30)]
            datagrams += [bytes(bad_crc), good[:7], b"\xfd\x09\x00\x00\x00\x01\x01\x00\x00\x00" + bytes(3), b"\xfe\xff" + bytes(20)]
            for data in datagrams:
                attacker.sendto(data, ("127.0.0.1", gcs_port))
            await run_for(rig.clock, 0.5)
        finally:
            attacker.close()
        stats = driver.link.stats
        assert stats.malformed + stats.truncated >= 4
        counted = driver.telemetry.counts["LOCAL_POSITION_NED"]
        await run_for(rig.clock, 0.5)
        assert driver.telemetry.counts["LOCAL_POSITION_NED"] > counted, "telemetry still flows"
        await driver.arm()


async def test_long_statustext_is_reassembled() -> None:
    async with sitl_rig(Autopilot.PX4) as rig:
        driver = rig.driver(0)
        await driver.connect()
        text = "Preflight Fail: " + "a very long explanation of what is wrong " * 3
        rig.fleet.say(0, mavlink.MAV_SEVERITY_WARNING, text)
        await run_for(rig.clock, 0.2)
        assert rig.recorder.events_of(VehicleMessage)[-1].reason == text


async def test_mocap_poses_as_att_pos_mocap_in_the_vehicles_frame_and_thinned() -> None:
    async with sitl_rig(Autopilot.PX4, origin="spawn") as rig:
        spawn = rig.fleet.position_m(0)
        driver = rig.driver(0, external_pose="att_pos_mocap", external_pose_rate_hz=10.0, local_origin_m=tuple(spawn))
        await driver.connect()
        quarter_turn = (np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4))  # ENU yaw 90 degrees: facing north
        for _ in range(20):
            await driver.send_external_pose(Pose(spawn + np.array([0.5, 0.2, 1.0]), quarter_turn))
            await run_for(rig.clock, 0.02)
        assert rig.fleet.state.vision_ned_m[0] == pytest.approx([0.2, 0.5, -1.0])
        assert 3 <= driver.external_poses_sent <= 5 and driver.external_poses_dropped >= 15


async def test_tlog_at_a_named_path(tmp_path) -> None:
    async with sitl_rig(Autopilot.ARDUPILOT) as rig:
        driver = rig.driver(0, tlog=str(tmp_path / "{vehicle}.tlog"))
        await driver.connect()
        await run_for(rig.clock, 0.5)
        await driver.close()
    reader = mavutil.mavlink_connection(str(tmp_path / "mav1.tlog"), dialect="ardupilotmega")
    assert reader.recv_match(type="HEARTBEAT") is not None
