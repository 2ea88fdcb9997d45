"""One GCS per vehicle, and one clear line when a vehicle cannot be reached."""

from __future__ import annotations

import contextlib
import logging
import socket

import pytest
from pymavlink import mavutil

from drivers.base import DriverContext, VehicleSpec
from drivers.errors import CommandTimeout, DriverError, LinkLost
from drivers.events import CommandEvent, VehicleMessage
from drivers.mavlink.driver import MavlinkDriver
from drivers.mavlink.errors import AddressInUse, AnotherGcs, NoHeartbeat
from drivers.mavlink.link import POOL_RESOURCE, RIVAL_FORGET_S
from drivers.preflight import CheckName
from drivers.state import LinkState
from sim.kernel.clock import SimClock
from sim.ports import free_udp_ports
from sim.sitl.mavlink import Autopilot
from tests.drivers.conformance import Recorder
from tests.mavlink.harness import GCS_ANY_PORT, RawClient, listening_gcs, run_for, sitl_rig


@contextlib.asynccontextmanager
async def listening_rig(count: int = 1, **options):
    """(the GCS's port, a rig whose vehicles send to it): the GCS link listens on a port the system picked."""
    clock = SimClock()
    async with (
        listening_gcs(clock) as (resources, gcs_port),
        sitl_rig(Autopilot.PX4, count, clock=clock, resources=resources, ports=[(0, gcs_port)] * count, **options) as rig,
    ):
        yield gcs_port, rig


async def test_a_second_gcs_on_the_same_address_is_refused_before_it_sends() -> None:
    async with listening_rig() as (gcs_port, rig):
        first = rig.driver(0, address=GCS_ANY_PORT)
        await first.connect()
        recorder = Recorder()
        second = MavlinkDriver(
            VehicleSpec("mav1", "mavlink", f"udpin:127.0.0.1:{gcs_port}", {"system_id": 1}),
            DriverContext(rig.clock, recorder.on_state, recorder.on_event),  # another GCS: its own link pool
        )
        with pytest.raises(AddressInUse) as refused:
            await second.connect(timeout_s=2.0)
        assert str(refused.value) == f"mav1: 127.0.0.1:{gcs_port} is already in use by another program (another GCS?)"
        assert isinstance(refused.value, LinkLost) and second.state.link_state is LinkState.DISCONNECTED
        assert second.link is None and second.context.resources[POOL_RESOURCE].links() == []
        counted = first.telemetry.counts["LOCAL_POSITION_NED"]
        await run_for(rig.clock, 0.5)
        assert first.telemetry.counts["LOCAL_POSITION_NED"] - counted >= 12, "the first GCS keeps all its telemetry"
        await second.close()


async def test_a_gcs_that_shares_the_port_with_so_reuseaddr_is_refused_too() -> None:
    other = mavutil.mavlink_connection("udpin:127.0.0.1:0")  # pymavlink binds with SO_REUSEADDR
    port = int(other.port.getsockname()[1])
    try:
        driver = MavlinkDriver(VehicleSpec("mav2", "mavlink", f"udpin:127.0.0.1:{port}", {}), DriverContext(clock=SimClock()))
        with pytest.raises(AddressInUse, match=rf"^mav2: 127.0.0.1:{port} is already in use by another program \(another GCS\?\)$"):
            await driver.connect(timeout_s=1.0)
    finally:
        other.close()
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.bind(("127.0.0.1", port))  # the refused driver left nothing bound
    finally:
        probe.close()


async def test_our_link_cannot_be_joined_by_a_program_using_so_reuseaddr() -> None:
    async with listening_rig() as (gcs_port, rig):
        driver = rig.driver(0, address=GCS_ANY_PORT)
        await driver.connect()
        with pytest.raises(OSError):
            mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}")


async def test_another_gcs_with_our_system_id_is_detected_and_arming_refused() -> None:
    async with listening_rig() as (gcs_port, rig):
        driver = rig.driver(0, address=GCS_ANY_PORT)
        await driver.connect()
        rival = RawClient(rig.clock, gcs_port, system_id=255, component_id=191)  # e.g. a router forwarding another GCS
        try:
            rival.heartbeat()
            await run_for(rig.clock, 0.2)
        finally:
            rival.close()
        message = (
            f"mav1: another GCS with system id 255 is on this link ({GCS_ANY_PORT}); stop it or give one of them another gcs_system_id"
        )
        assert driver.link.rival == (255, 191)
        assert any(event.reason == message.removeprefix("mav1: ") for event in rig.recorder.events_of(VehicleMessage))
        commands = rig.fleet.stats().vehicles[0].commands
        with pytest.raises(AnotherGcs) as refused:
            await driver.arm()
        assert str(refused.value) == message and refused.value.system_id == 255
        assert rig.recorder.events_of(CommandEvent)[-1].outcome == "AnotherGcs"
        await run_for(rig.clock, 0.3)
        assert rig.fleet.stats().vehicles[0].commands == commands and not rig.fleet.armed(0), "nothing was sent to arm"
        (connected,) = [result for result in await driver.preflight() if result.check is CheckName.CONNECTED]
        assert not connected.passed and connected.detail == message.removeprefix("mav1: ")
        await run_for(rig.clock, RIVAL_FORGET_S + 0.5)  # the other GCS was stopped
        assert driver.link.rival is None
        assert CheckName.CONNECTED not in {result.check for result in await driver.preflight()}
        await driver.arm()
        assert driver.state.armed


async def test_a_gcs_with_another_system_id_is_no_rival() -> None:
    async with listening_rig() as (gcs_port, rig):
        driver = rig.driver(0, address=GCS_ANY_PORT)
        await driver.connect()
        observer = RawClient(rig.clock, gcs_port, system_id=254)
        try:
            observer.heartbeat()
            await run_for(rig.clock, 0.2)
        finally:
            observer.close()
        assert driver.link.rival is None
        await driver.arm()
        assert driver.state.armed


async def test_connect_refuses_when_the_rival_is_already_there() -> None:
    address = GCS_ANY_PORT
    async with listening_rig(2, shared_port=True) as (gcs_port, rig):
        first = rig.driver(0, address=address)
        await first.connect()
        rival = RawClient(rig.clock, gcs_port, system_id=255)
        try:
            rival.heartbeat()
            await run_for(rig.clock, 0.2)
        finally:
            rival.close()
        second = rig.driver(1, address=address)  # the mission's next vehicle, on the same link
        with pytest.raises(AnotherGcs, match="another GCS with system id 255"):
            await second.connect(timeout_s=2.0)
        assert second.state.link_state is LinkState.DISCONNECTED


def one_line_error(error: DriverError, vehicle_id: str) -> str:
    text = str(error)
    assert "\n" not in text and text.startswith(f"{vehicle_id}: ")
    return text


@pytest.mark.parametrize(
    ("address", "error_type", "fragment"),
    [
        ("udpin:127.0.0.1:{port}", NoHeartbeat, "no heartbeat from udpin:127.0.0.1:{port} within 1 s"),
        ("udpout:127.0.0.1:{port}", NoHeartbeat, "no heartbeat from udpout:127.0.0.1:{port} within 1 s"),
        ("udpout:localhost:{port}", NoHeartbeat, "no heartbeat from udpout:localhost:{port} within 1 s"),
        ("tcp:127.0.0.1:{port}", LinkLost, "cannot open 'tcp:127.0.0.1:{port}': [Errno 111] Connection refused"),
        ("/dev/flysafe-no-such-serial", LinkLost, "cannot open '/dev/flysafe-no-such-serial': "),
    ],
)
async def test_an_unreachable_vehicle_is_one_clear_line_and_no_traceback(address, error_type, fragment, capsys, caplog) -> None:
    # a number that must stay unbound: nothing may answer at the address (refused TCP, silent UDP peer), so it
    # cannot come from a socket the test keeps bound; free a moment ago is the best there is
    port = free_udp_ports(1)[0]
    address = address.format(port=port)
    caplog.set_level(logging.WARNING)
    driver = MavlinkDriver(VehicleSpec("mav3", "mavlink", address, {}), DriverContext(clock=SimClock()))
    with pytest.raises(error_type) as failed:
        await driver.connect(timeout_s=1.0)
    text = one_line_error(failed.value, "mav3")
    assert fragment.format(port=port) in text
    assert failed.value.__suppress_context__ or failed.value.__cause__ is None
    if error_type is NoHeartbeat:
        assert isinstance(failed.value, CommandTimeout) and failed.value.timeout_s == 1.0
    captured = capsys.readouterr()
    assert captured.out == "" and "Traceback" not in captured.err, "pymavlink printed nothing"
    assert not [record for record in caplog.records if record.exc_info], "nothing logged a traceback"
    assert driver.state.link_state is LinkState.DISCONNECTED
    await driver.close()
