"""The SITL vehicles behave as PX4 / ArduCopter do for a plain MAVLink client (pymavlink, not our driver)."""

from __future__ import annotations

import contextlib
import math
import re
import struct

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.errors import SimConfigError
from sim.kernel.clock import SimClock
from sim.sitl.mavlink import Autopilot, SitlFleet
from sim.sitl.mavlink.modes import px4_custom_mode
from tests.mavlink.harness import RawClient, make_world, run_for, sitl_rig

ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
SET_MODE = mavlink.MAV_CMD_DO_SET_MODE
CUSTOM = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
PX4_OFFBOARD = (CUSTOM, 6, 0)
PX4_HOLD = (CUSTOM, 4, 3)


@contextlib.asynccontextmanager
async def client_rig(autopilot: Autopilot = Autopilot.PX4, count: int = 1, **options):
    async with sitl_rig(autopilot, count, **options) as rig:
        client = RawClient(rig.clock, rig.fleet.ports[0], signing_key=options.get("signing_key"))
        client.heartbeat()
        await client.wait(lambda: client.last("HEARTBEAT") is not None, 2.0, "the first heartbeat")
        try:
            yield rig, client
        finally:
            client.close()


def spawn_ned(rig, index: int = 0) -> tuple[float, float]:
    east, north, _ = rig.fleet.position_m(index)
    return float(north), float(east)


async def px4_hover(rig, client: RawClient, height_m: float = 1.0) -> tuple[float, float]:
    """Arm, stream a position above the spawn point, switch to Offboard and climb there."""
    north, east = spawn_ned(rig)
    assert (await client.ack(ARM, 1)).result == ACCEPTED
    await client.stream_position(north, east, -height_m, 1.3)
    assert (await client.ack(SET_MODE, *PX4_OFFBOARD)).result == ACCEPTED
    await client.stream_position(north, east, -height_m, 3.5)
    assert rig.fleet.position_m(0)[2] == pytest.approx(height_m, abs=0.1)
    return north, east


# ------------------------------------------------------------------ heartbeat


async def test_px4_heartbeat_encodes_type_autopilot_and_modes() -> None:
    async with client_rig(Autopilot.PX4) as (rig, client):
        heartbeat = client.last("HEARTBEAT")
        assert (heartbeat.type, heartbeat.autopilot) == (mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4)
        assert heartbeat.custom_mode == px4_custom_mode(4, 3) == (4 << 16 | 3 << 24)
        assert heartbeat.base_mode & CUSTOM and not heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        assert heartbeat.system_status == mavlink.MAV_STATE_STANDBY
        assert mavutil.mode_string_v10(heartbeat) == "LOITER"  # pymavlink's own decoding of PX4 Hold
        await px4_hover(rig, client)
        await client.wait(lambda: client.last("HEARTBEAT").custom_mode == 6 << 16, 1.5, "an Offboard heartbeat")
        heartbeat = client.last("HEARTBEAT")
        auto_flags = mavlink.MAV_MODE_FLAG_AUTO_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        assert heartbeat.base_mode & auto_flags == auto_flags and heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        assert heartbeat.system_status == mavlink.MAV_STATE_ACTIVE
        assert mavutil.mode_string_v10(heartbeat) == "OFFBOARD"


async def test_ardupilot_heartbeat_carries_the_copter_mode_number() -> None:
    async with client_rig(Autopilot.ARDUPILOT) as (_rig, client):
        heartbeat = client.last("HEARTBEAT")
        assert (heartbeat.type, heartbeat.autopilot) == (mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
        assert mavutil.mode_string_v10(heartbeat) == "STABILIZE"
        copter_flags = CUSTOM | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        assert heartbeat.base_mode & copter_flags == copter_flags and not heartbeat.base_mode & mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        for number, name in ((4, "GUIDED"), (17, "BRAKE"), (9, "LAND")):
            assert (await client.ack(SET_MODE, CUSTOM, number)).result == ACCEPTED
            await client.wait(lambda number=number: client.last("HEARTBEAT").custom_mode == number, 1.5, f"mode {name}")
            heartbeat = client.last("HEARTBEAT")
            assert mavutil.mode_string_v10(heartbeat) == name
            assert heartbeat.base_mode & mavlink.MAV_MODE_FLAG_GUIDED_ENABLED


# ------------------------------------------------------------ streams, requests


async def test_default_rates_and_set_message_interval() -> None:
    async with client_rig(Autopilot.PX4) as (rig, client):
        start_s = rig.clock.now_s()
        await run_for(rig.clock, 2.0)
        assert 55 <= len(client.of_type("LOCAL_POSITION_NED", start_s)) <= 62
        assert 1 <= len(client.of_type("BATTERY_STATUS", start_s)) <= 3
        assert 1 <= len(client.of_type("HEARTBEAT", start_s)) <= 3
        ack = await client.ack(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 20_000)
        assert ack.result == ACCEPTED
        start_s = rig.clock.now_s()
        await run_for(rig.clock, 2.0)
        assert 95 <= len(client.of_type("LOCAL_POSITION_NED", start_s)) <= 102
        await client.ack(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_BATTERY_STATUS, -1)
        await client.ack(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED)
        await client.wait(lambda: client.last("MESSAGE_INTERVAL") is not None, 1.0, "MESSAGE_INTERVAL")
        assert client.last("MESSAGE_INTERVAL").interval_us == 20_000
        start_s = rig.clock.now_s()
        await run_for(rig.clock, 2.5)
        assert not client.of_type("BATTERY_STATUS", start_s)
        assert (await client.ack(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 10_000)).result == mavlink.MAV_RESULT_DENIED


async def test_ardupilot_streams_slowly_until_asked() -> None:
    async with client_rig(Autopilot.ARDUPILOT) as (rig, client):
        start_s = rig.clock.now_s()
        await run_for(rig.clock, 2.0)
        assert len(client.of_type("LOCAL_POSITION_NED", start_s)) <= 10
        await client.ack(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 1e6 / 30)
        start_s = rig.clock.now_s()
        await run_for(rig.clock, 2.0)
        assert len(client.of_type("LOCAL_POSITION_NED", start_s)) >= 55


async def test_request_message_home_and_autopilot_version() -> None:
    for autopilot, encoding in (
        (Autopilot.PX4, mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE),
        (Autopilot.ARDUPILOT, mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST),
    ):
        async with client_rig(autopilot) as (rig, client):
            since_s = rig.clock.now_s()
            assert (await client.ack(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION)).result == ACCEPTED
            assert (await client.ack(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)).result == ACCEPTED
            await client.wait(
                lambda since_s=since_s: client.of_type("HOME_POSITION", since_s) and client.of_type("AUTOPILOT_VERSION", since_s),
                1.0,
                "the requested messages",
            )
            home = client.of_type("HOME_POSITION", since_s)[-1]
            north, east = spawn_ned(rig)
            assert (home.x, home.y, home.z) == pytest.approx((north, east, 0.0), abs=1e-3)
            assert home.latitude == pytest.approx(473977420 + north / 6_378_137.0 * 180 / math.pi * 1e7, abs=2)
            version = client.of_type("AUTOPILOT_VERSION", since_s)[-1]
            assert version.capabilities & encoding and version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
            assert (await client.ack(mavlink.MAV_CMD_REQUEST_MESSAGE, 4242)).result == mavlink.MAV_RESULT_DENIED


async def test_every_command_is_acknowledged_including_unknown_ones_and_retries() -> None:
    async with client_rig() as (rig, client):
        assert (await client.ack(31999, 1, 2)).result == mavlink.MAV_RESULT_UNSUPPORTED
        since_s = rig.clock.now_s()
        for confirmation in range(3):
            client.command(ARM, 1, confirmation=confirmation)
        await client.wait(lambda: len(client.acks(ARM, since_s)) == 3, 1.0, "three ARM acks")
        assert {ack.result for ack in client.acks(ARM, since_s)} == {ACCEPTED}
        assert all((ack.target_system, ack.target_component) == (255, 190) for ack in client.acks(ARM, since_s))
        client.command(ARM, 0, target_system=7)
        await run_for(rig.clock, 0.3)
        assert len(client.acks(ARM, since_s)) == 3, "a command for another system is not answered"
        assert rig.fleet.stats().vehicles[0].not_for_this_vehicle >= 1


# ------------------------------------------------------------ arming, refusals


async def test_px4_refuses_to_arm_without_a_position_estimate_until_vision_arrives() -> None:
    async with client_rig(Autopilot.PX4, params={"EKF2_GPS_CTRL": 0, "EKF2_EV_CTRL": 15}) as (rig, client):
        start_s = rig.clock.now_s()
        await run_for(rig.clock, 0.5)
        assert not client.of_type("LOCAL_POSITION_NED", start_s), "no estimate, no local position"
        ack = await client.ack(ARM, 1)
        assert ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        await client.wait_text("position", since_s=start_s)
        north, east = spawn_ned(rig)
        for _ in range(10):
            client.send(mavlink.MAVLink_vision_position_estimate_message(0, north, east, 0.0, 0.0, 0.0, 0.0))
            await run_for(rig.clock, 0.03)
        assert (await client.ack(ARM, 1)).result == ACCEPTED
        assert rig.fleet.state.vision_count[0] == 10


async def test_ardupilot_refuses_to_arm_without_position_with_failed() -> None:
    async with client_rig(Autopilot.ARDUPILOT, params={"EK3_SRC1_POSXY": 6}) as (rig, client):
        since_s = rig.clock.now_s()
        assert (await client.ack(ARM, 1)).result == mavlink.MAV_RESULT_FAILED
        await client.wait_text("PreArm", since_s=since_s)
        assert (await client.ack(SET_MODE, CUSTOM, 4)).result == mavlink.MAV_RESULT_FAILED, "GUIDED needs a position"


async def test_px4_refuses_offboard_without_a_setpoint_stream() -> None:
    async with client_rig(Autopilot.PX4) as (rig, client):
        north, east = spawn_ned(rig)
        assert (await client.ack(ARM, 1)).result == ACCEPTED
        since_s = rig.clock.now_s()
        assert (await client.ack(SET_MODE, *PX4_OFFBOARD)).result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        await client.wait_text("Switching to Offboard is currently not available", since_s=since_s)
        await client.stream_position(north, east, -1.0, 0.5)
        assert (await client.ack(SET_MODE, *PX4_OFFBOARD)).result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED, (
            "half a second of setpoints is not enough"
        )
        await client.stream_position(north, east, -1.0, 0.7)
        assert (await client.ack(SET_MODE, *PX4_OFFBOARD)).result == ACCEPTED
        await client.stream_position(north, east, -1.0, 2.0)
        assert rig.fleet.position_m(0)[2] > 0.5, "armed on the ground in Offboard it lifts off towards the setpoint"


async def test_disarm_in_flight_needs_the_force_magic_and_then_falls() -> None:
    async with client_rig(Autopilot.PX4) as (rig, client):
        await px4_hover(rig, client)
        assert (await client.ack(ARM, 0)).result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        assert (await client.ack(ARM, 0, 21196)).result == ACCEPTED
        await run_for(rig.clock, 1.0)
        assert rig.fleet.position_m(0)[2] == pytest.approx(0.0, abs=1e-6)
        assert not rig.fleet.armed(0)


@pytest.mark.parametrize("autopilot", [Autopilot.PX4, Autopilot.ARDUPILOT])
async def test_a_vehicle_armed_right_after_boot_reports_itself_on_the_ground(autopilot: Autopilot) -> None:
    """The land detector boots landed: no IN_AIR report for a vehicle that never left the floor,
    however soon after boot it is armed."""
    async with client_rig(autopilot) as (rig, client):
        assert rig.clock.now_s() < 0.5, "armed before a land detector that starts unknown could decide"
        if autopilot is Autopilot.ARDUPILOT:
            assert (await client.ack(SET_MODE, CUSTOM, 4)).result == ACCEPTED  # GUIDED
        assert (await client.ack(ARM, 1)).result == ACCEPTED
        await run_for(rig.clock, 1.0)
        states = [message.landed_state for message in client.of_type("EXTENDED_SYS_STATE")]
        assert states and set(states) == {mavlink.MAV_LANDED_STATE_ON_GROUND}


# --------------------------------------------------------- landing, auto-disarm


async def test_px4_lands_and_disarms_after_com_disarm_land() -> None:
    async with client_rig(Autopilot.PX4) as (rig, client):
        await px4_hover(rig, client, 0.6)
        assert (await client.ack(mavlink.MAV_CMD_NAV_LAND)).result == ACCEPTED
        touchdown_s = None
        while rig.fleet.armed(0):
            if touchdown_s is None and rig.fleet.position_m(0)[2] <= 1e-6:
                touchdown_s = rig.clock.now_s()
            await run_for(rig.clock, 0.05)
        disarmed_s = rig.clock.now_s()
        assert touchdown_s is not None
        assert 2.0 <= disarmed_s - touchdown_s <= 2.0 + 0.5 + 0.2  # COM_DISARM_LAND after the land detector
        states = [message.landed_state for message in client.of_type("EXTENDED_SYS_STATE")]
        assert mavlink.MAV_LANDED_STATE_LANDING in states and states[-1] == mavlink.MAV_LANDED_STATE_ON_GROUND
        await client.wait_text("Disarmed by landing")


async def test_px4_disarms_when_it_does_not_take_off_after_arming() -> None:
    async with client_rig(Autopilot.PX4) as (rig, client):
        client.send(mavlink.MAVLink_param_set_message(1, 1, b"COM_DISARM_PRFLT", 3.0, mavlink.MAV_PARAM_TYPE_REAL32))
        await client.wait(lambda: client.last("PARAM_VALUE") is not None, 1.0, "PARAM_VALUE")
        armed_s = rig.clock.now_s()
        assert (await client.ack(ARM, 1)).result == ACCEPTED
        await client.wait(lambda: not rig.fleet.armed(0), 5.0, "auto preflight disarm")
        assert rig.clock.now_s() - armed_s == pytest.approx(3.0, abs=0.3)


async def test_ardupilot_takes_off_in_guided_and_stops_when_velocity_setpoints_stop() -> None:
    async with client_rig(Autopilot.ARDUPILOT) as (rig, client):
        takeoff = mavlink.MAV_CMD_NAV_TAKEOFF
        assert (await client.ack(takeoff, 0, 0, 0, 0, 0, 0, 1.0)).result == mavlink.MAV_RESULT_FAILED, "not armed"
        assert (await client.ack(SET_MODE, CUSTOM, 4)).result == ACCEPTED
        assert (await client.ack(ARM, 1)).result == ACCEPTED
        assert (await client.ack(takeoff, 0, 0, 0, 0, 0, 0, 1.0)).result == ACCEPTED
        await run_for(rig.clock, 3.0)
        assert rig.fleet.position_m(0)[2] == pytest.approx(1.0, abs=0.05)
        for _ in range(10):
            client.setpoint_velocity(0.0, 0.5, 0.0)
            await run_for(rig.clock, 0.1)
        assert rig.world.velocity_mps(0)[0] == pytest.approx(0.5, abs=0.1)
        await run_for(rig.clock, 3.0 + 1.5)  # GUID_TIMEOUT, then braking
        assert float(np.linalg.norm(rig.world.velocity_mps(0))) < 0.05
        assert rig.fleet.mode_name(0) == "GUIDED"


# ---------------------------------------------------------------- failsafes


async def test_px4_offboard_loss_holds_then_lands() -> None:
    async with client_rig(Autopilot.PX4) as (rig, client):
        await px4_hover(rig, client)
        stopped_s = float(rig.fleet.state.last_setpoint_s[0])
        await client.wait(lambda: rig.fleet.mode_name(0) == "HOLD", 2.0, "the offboard-loss hold")
        held_s = rig.clock.now_s()
        assert 1.0 <= held_s - stopped_s <= 1.05  # COM_OF_LOSS_T
        await client.wait_text("no offboard signal", since_s=stopped_s)
        await client.wait(lambda: rig.fleet.mode_name(0) == "LAND", 6.0, "the failsafe landing")
        assert rig.clock.now_s() - held_s == pytest.approx(5.0, abs=0.05)  # COM_FAIL_ACT_T, then COM_OBL_RC_ACT = Land
        await client.wait(lambda: not rig.fleet.armed(0), 10.0, "the landing and disarm")
        assert rig.fleet.position_m(0)[2] == pytest.approx(0.0, abs=1e-6)


async def test_px4_returns_to_offboard_when_setpoints_come_back() -> None:
    async with client_rig(Autopilot.PX4) as (rig, client):
        north, east = await px4_hover(rig, client)
        await client.wait(lambda: rig.fleet.mode_name(0) == "HOLD", 2.0, "the offboard-loss hold")
        await client.stream_position(north, east, -1.5, 2.0)
        assert rig.fleet.mode_name(0) == "OFFBOARD"
        await client.wait_text("Failsafe cleared: offboard signal regained")
        await client.stream_position(north, east, -1.5, 2.0)
        assert rig.fleet.position_m(0)[2] == pytest.approx(1.5, abs=0.1)


async def test_px4_gcs_link_loss_failsafe_when_enabled() -> None:
    async with client_rig(Autopilot.PX4, params={"NAV_DLL_ACT": 3, "COM_DL_LOSS_T": 5, "COM_FAIL_ACT_T": 1.0}) as (rig, client):
        north, east = await px4_hover(rig, client)
        last_heartbeat_s = float(rig.fleet.state.last_gcs_heartbeat_s[0])
        while rig.fleet.mode_name(0) == "OFFBOARD":  # setpoints flow, GCS heartbeats do not
            await client.stream_position(north, east, -1.0, 0.05, heartbeats=False)
        assert rig.clock.now_s() - last_heartbeat_s == pytest.approx(5.0, abs=0.06)  # COM_DL_LOSS_T
        assert rig.fleet.mode_name(0) == "HOLD"
        await client.wait_text("ground station", since_s=last_heartbeat_s)
        await client.stream_position(north, east, -1.0, 1.0, heartbeats=False)
        assert rig.fleet.mode_name(0) == "LAND"  # after COM_FAIL_ACT_T, NAV_DLL_ACT = Land


# ----------------------------------------------------------------- parameters


async def test_parameter_protocol_and_its_encodings() -> None:
    async with client_rig(Autopilot.PX4) as (rig, client):
        client.send(mavlink.MAVLink_param_request_list_message(1, 1))
        await client.wait(lambda: len(client.of_type("PARAM_VALUE")) >= len(rig.fleet.state.specs), 1.0, "every parameter")
        values = {message.param_id: message for message in client.of_type("PARAM_VALUE")}
        assert {message.param_count for message in values.values()} == {len(rig.fleet.state.specs)}
        action = values["COM_OBL_RC_ACT"]
        assert action.param_type == mavlink.MAV_PARAM_TYPE_INT32
        assert struct.unpack("<i", struct.pack("<f", action.param_value))[0] == 4, "PX4 sends integers bytewise"
        assert values["COM_OF_LOSS_T"].param_value == pytest.approx(1.0)
        assert struct.unpack("<i", struct.pack("<f", values["MAV_SYS_ID"].param_value))[0] == 1
        client.send(mavlink.MAVLink_param_set_message(1, 1, b"COM_OF_LOSS_T", 0.4, mavlink.MAV_PARAM_TYPE_REAL32))
        client.send(mavlink.MAVLink_param_set_message(1, 1, b"COM_FAIL_ACT_T", 99.0, mavlink.MAV_PARAM_TYPE_REAL32))
        await run_for(rig.clock, 0.2)
        assert rig.fleet.param(0, "COM_OF_LOSS_T") == pytest.approx(0.4)
        assert rig.fleet.param(0, "COM_FAIL_ACT_T") == 5.0, "out of range: kept"
        assert client.last("PARAM_VALUE").param_value == pytest.approx(5.0)
        await px4_hover(rig, client)
        stopped_s = rig.clock.now_s()
        await client.wait(lambda: rig.fleet.mode_name(0) == "HOLD", 2.0, "the offboard-loss hold")
        assert rig.clock.now_s() - stopped_s == pytest.approx(0.4, abs=0.06), "the new COM_OF_LOSS_T applies"


async def test_ardupilot_casts_integer_parameters() -> None:
    async with client_rig(Autopilot.ARDUPILOT) as (_rig, client):
        client.send(mavlink.MAVLink_param_request_read_message(1, 1, b"DISARM_DELAY", -1))
        await client.wait(lambda: client.last("PARAM_VALUE") is not None, 1.0, "PARAM_VALUE")
        message = client.last("PARAM_VALUE")
        assert (message.param_id, message.param_value, message.param_type) == ("DISARM_DELAY", 10.0, mavlink.MAV_PARAM_TYPE_INT8)


# --------------------------------------------------------------- bad input, ids


async def test_malformed_input_is_counted_and_dropped() -> None:
    async with client_rig(Autopilot.PX4) as (rig, client):
        rng = np.random.default_rng(3)
        good = client.mavlink.MAVLink_command_long_message(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0).pack(client.mavlink.MAVLink(None, 255, 190))
        bad_crc = bytearray(good)
        bad_crc[-1] ^= 0xFF
        for _ in range(20):
            client.send_raw(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8).tobytes())
        client.send_raw(bytes(bad_crc))
        client.send_raw(good[: len(good) // 2])
        client.send_raw(b"\xfd\xff" + bytes(10))
        await run_for(rig.clock, 0.2)
        stats = rig.fleet.endpoint_of(0).stats
        assert stats.malformed + stats.truncated >= 3
        assert not rig.fleet.armed(0)
        assert (await client.ack(ARM, 1)).result == ACCEPTED, "the vehicle still answers"


async def test_signed_vehicle_rejects_unsigned_and_wrongly_signed_frames() -> None:
    key = bytes(range(32))
    async with client_rig(Autopilot.PX4, signing_key=key) as (rig, client):
        assert (await client.ack(ARM, 1)).result == ACCEPTED
        intruder = RawClient(rig.clock, rig.fleet.ports[0], signing_key=bytes(32))
        plain = RawClient(rig.clock, rig.fleet.ports[0])
        try:
            intruder.command(ARM, 0)
            plain.command(ARM, 0)
            await run_for(rig.clock, 0.3)
            assert rig.fleet.armed(0)
            assert rig.fleet.endpoint_of(0).stats.bad_signature >= 2
        finally:
            intruder.close()
            plain.close()


async def test_shared_port_tells_vehicles_apart_by_target_system() -> None:
    async with client_rig(Autopilot.PX4, count=2, shared_port=True) as (rig, client):
        await client.wait(lambda: {message.get_srcSystem() for message in client.of_type("HEARTBEAT")} == {1, 2}, 2.0, "heartbeats of both")
        ack = await client.ack(ARM, 1, target_system=2)
        assert ack.result == ACCEPTED and ack.get_srcSystem() == 2
        assert (rig.fleet.armed(0), rig.fleet.armed(1)) == (False, True)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"drop_probability": 1.5}, "drop_probability must be within 0..1, got 1.5 (vehicle 0)"),
        ({"drop_probability": "often"}, "drop_probability must be a number or one number per vehicle (1)"),
        ({"battery_fraction": [1.0, 0.5]}, "battery_fraction must be a number or one number per vehicle (1)"),
        ({"battery_fraction": -0.1}, "battery_fraction must be within 0..1, got -0.1 (vehicle 0)"),
    ],
)
def test_bad_link_and_battery_options_are_refused(options: dict, message: str) -> None:
    world = make_world(SimClock())
    with pytest.raises(SimConfigError, match=re.escape(message)):
        SitlFleet(world, Autopilot.PX4, np.array([[1.0, 1.0, 0.0]]), **options)


async def test_radio_status_and_drops_as_a_bare_client_sees_them() -> None:
    async with client_rig(Autopilot.ARDUPILOT, radio_status=True) as (rig, client):
        client.heartbeat()
        await run_for(rig.clock, 1.5)
        radio = client.last("RADIO_STATUS")
        assert (radio.get_srcSystem(), radio.get_srcComponent()) == (51, mavlink.MAV_COMP_ID_TELEMETRY_RADIO)
        assert (radio.rssi, radio.remrssi, radio.noise, radio.remnoise, radio.rxerrors) == (200, 200, 40, 40, 0)
        rig.fleet.set_radio(0, rssi=90, noise=50, remote_rssi=120)
        rig.fleet.set_link_drop(0, downlink=0.0, uplink=1.0)
        for _ in range(20):
            client.heartbeat()
        await run_for(rig.clock, 1.5)
        radio = client.last("RADIO_STATUS")
        assert (radio.rssi, radio.remrssi, radio.noise, radio.rxerrors) == (90, 120, 50, 20)
        assert rig.fleet.stats().vehicles[0].dropped_uplink == 20
        with pytest.raises(SimConfigError, match=r"within 0\.\.254"):
            rig.fleet.set_radio(0, rssi=300)
        with pytest.raises(SimConfigError, match=r"uplink drop probability must be within 0\.\.1"):
            rig.fleet.set_link_drop(0, 0.1, 2.0)


async def test_health_messages_follow_the_estimate() -> None:
    async with client_rig(Autopilot.PX4, params={"EKF2_GPS_CTRL": 0, "EKF2_EV_CTRL": 15}) as (rig, client):
        client.heartbeat()
        await run_for(rig.clock, 2.5)
        status, estimator = client.last("SYS_STATUS"), client.last("ESTIMATOR_STATUS")
        assert status.onboard_control_sensors_present & mavlink.MAV_SYS_STATUS_AHRS
        assert not status.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_AHRS
        assert estimator.flags & mavlink.ESTIMATOR_CONST_POS_MODE and not estimator.flags & mavlink.ESTIMATOR_POS_HORIZ_REL
        rig.fleet.set_param(0, "EKF2_GPS_CTRL", 7)
        await run_for(rig.clock, 2.5)
        status, estimator = client.last("SYS_STATUS"), client.last("ESTIMATOR_STATUS")
        assert status.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_AHRS
        wanted = mavlink.ESTIMATOR_POS_HORIZ_REL | mavlink.ESTIMATOR_POS_HORIZ_ABS | mavlink.ESTIMATOR_VELOCITY_HORIZ
        assert estimator.flags & wanted == wanted and not estimator.flags & mavlink.ESTIMATOR_CONST_POS_MODE
