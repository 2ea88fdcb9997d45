"""MAVLink over byte streams: SITL vehicles as TCP servers and on pseudo-terminals, and the driver on both.

Everything is real: TCP sockets on 127.0.0.1 and pseudo-terminals opened as
serial ports (pymavlink's ``mavserial``, pyserial). Loopback TCP and ptys put
written bytes in the reader's buffer at once, so these run on the fast
SimClock like the UDP tests (the conformance suite checks timings with it).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import AsyncIterator
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

import tests.mavlink.test_conformance as udp_conformance
from drivers.events import LinkChanged
from drivers.mavlink.link import RECONNECT_PERIOD_S, LinkSettings, MavlinkLink
from drivers.state import FlightState, LinkState
from gcs.cli_sim import add_sim_commands
from sim.errors import SimConfigError
from sim.kernel.clock import SimClock
from sim.sitl.mavlink import Autopilot, tcp_ports
from sim.sitl.mavlink.placement import free_tcp_base_port
from sim.sitl.mavlink.stream_transport import (
    MAX_PENDING_BYTES,
    PtyEndpoint,
    TcpServerEndpoint,
)
from tests.drivers.conformance import wait_until
from tests.mavlink.harness import RawStreamClient, run_for, sitl_rig

ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
REPO = Path(__file__).resolve().parents[2]


def frame(message, seq: int = 0) -> bytes:
    """``message`` packed as a GCS (255, 190) would send it."""
    encoder = mavlink.MAVLink(None, 255, 190)
    encoder.seq = seq
    return bytes(message.pack(encoder))


def arm_frame(seq: int = 0) -> bytes:
    return frame(mavlink.MAVLink_command_long_message(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0), seq)


@contextlib.asynccontextmanager
async def stream_client_rig(transport: str, autopilot: Autopilot = Autopilot.PX4, **options) -> AsyncIterator[tuple]:
    async with sitl_rig(autopilot, transport=transport, **options) as rig:
        client = RawStreamClient(rig.clock, rig.fleet.gcs_address(0))
        try:
            await client.wait(lambda: client.last("HEARTBEAT") is not None, 2.0, "the first heartbeat")
            yield rig, client
        finally:
            client.close()


async def fly(driver) -> None:
    await driver.connect()
    await driver.arm()
    await driver.takeoff(1.0, 2.0)


# ------------------------------------------------------- the conformance suite


class TestArduPilotTcpConformance(udp_conformance.TestArduPilotConformance):
    """ArduPilot's SITL layout: the vehicle serves TCP, the driver connects with ``tcp:127.0.0.1:PORT``."""

    fleet_options: ClassVar[dict] = {"transport": "tcp"}


class TestArduPilotSerialConformance(udp_conformance.TestArduPilotConformance):
    """A flight controller on a serial port: the vehicle on a pty, the driver opens ``/dev/pts/N``."""

    fleet_options: ClassVar[dict] = {"transport": "serial"}


class TestPx4TcpConformance(udp_conformance.TestPx4Conformance):
    fleet_options: ClassVar[dict] = {"transport": "tcp"}


# ------------------------------------------------------------ the SITL side


async def test_addresses_name_the_transport() -> None:
    async with sitl_rig(Autopilot.ARDUPILOT, 2, transport="tcp") as rig:
        assert [rig.fleet.gcs_address(i) for i in range(2)] == [f"tcp:127.0.0.1:{port}" for port in rig.fleet.ports]
    async with sitl_rig(Autopilot.PX4, 2, transport="serial") as rig:
        paths = [rig.fleet.gcs_address(i) for i in range(2)]
        assert all(path.startswith("/dev/") and os.path.exists(path) for path in paths) and paths[0] != paths[1]
        assert rig.fleet.ports == [0, 0]


def test_tcp_ports_follow_ardupilots_instance_numbering() -> None:
    assert tcp_ports(3) == [(5760, None), (5770, None), (5780, None)]
    assert tcp_ports(2, 6000) == [(6000, None), (6010, None)]
    with pytest.raises(SimConfigError, match=r"within 1024\.\.65535"):
        tcp_ports(2, 65530)


async def test_bad_transport_options_are_refused() -> None:
    async with sitl_rig(Autopilot.PX4) as rig:
        with pytest.raises(SimConfigError, match="only a TCP server has clients to drop"):
            rig.fleet.drop_clients(0)
    with pytest.raises(SimConfigError, match="transport must be one of udp, tcp, serial"):
        async with sitl_rig(Autopilot.PX4, transport="can"):
            pass
    with pytest.raises(SimConfigError, match="no GCS port"):
        async with sitl_rig(Autopilot.PX4, transport="tcp", ports=[(0, 14540)]):
            pass
    with pytest.raises(SimConfigError, match="has no ports"):
        async with sitl_rig(Autopilot.PX4, transport="serial", ports=[(5760, None)]):
            pass


@pytest.mark.parametrize("transport", ["tcp", "serial"])
@pytest.mark.parametrize("cuts", [[1], [6], [20], "every byte"], ids=["after-magic", "in-header", "in-payload", "byte-by-byte"])
async def test_a_frame_split_across_writes_is_put_together(transport: str, cuts) -> None:
    async with stream_client_rig(transport) as (rig, client):
        data = arm_frame()
        cuts = list(range(1, len(data))) if cuts == "every byte" else cuts
        pieces = [data[start:end] for start, end in zip([0, *cuts], [*cuts, len(data)], strict=False)]
        for piece in pieces[:-1]:
            client.send_raw(piece)
            await run_for(rig.clock, 0.05)
        assert not client.acks(ARM) and not rig.fleet.armed(0), "nothing happens on part of a frame"
        since_s = rig.clock.now_s()
        client.send_raw(pieces[-1])
        await client.wait(lambda: client.acks(ARM, since_s), 1.0, "the ARM acknowledgement")
        assert client.acks(ARM)[-1].result == ACCEPTED and rig.fleet.armed(0)
        stats = rig.fleet.endpoint_of(0).stats
        assert (stats.malformed, stats.truncated) == (0, 0)


@pytest.mark.parametrize("transport", ["tcp", "serial"])
async def test_garbage_in_the_stream_is_counted_and_dropped_and_frames_after_it_arrive(transport: str) -> None:
    async with stream_client_rig(transport) as (rig, client):
        rng = np.random.default_rng(11)
        garbage = bytes(byte for byte in rng.integers(0, 256, 400, dtype=np.uint8).tobytes() if byte not in (0xFD, 0xFE))
        bad_crc = bytearray(frame(mavlink.MAVLink_command_long_message(1, 1, ARM, 0, 0, 0, 0, 0, 0, 0, 0), seq=1))
        bad_crc[-1] ^= 0xFF
        request = frame(
            mavlink.MAVLink_command_long_message(
                1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0
            ),
            seq=2,
        )
        client.send_raw(garbage + arm_frame() + bytes(bad_crc) + request + garbage[:37])
        await client.wait(lambda: client.last("AUTOPILOT_VERSION") is not None, 1.0, "AUTOPILOT_VERSION")
        assert client.acks(ARM)[-1].result == ACCEPTED and rig.fleet.armed(0), "the frame after the garbage arrived"
        assert len(client.acks(ARM)) == 1, "the disarm with the bad CRC was dropped"
        stats = rig.fleet.endpoint_of(0).stats
        assert stats.malformed >= 2, "the garbage and the bad CRC are counted"
        assert stats.messages == 2, "the two good frames, nothing else"
        client.heartbeat()
        await run_for(rig.clock, 0.1)
        assert rig.fleet.state.last_gcs_heartbeat_s[0] == pytest.approx(rig.clock.now_s(), abs=0.11), (
            "frames still arrive after the garbage's tail"
        )


async def test_a_new_tcp_client_replaces_the_old_one_and_without_a_client_frames_are_dropped() -> None:
    async with sitl_rig(Autopilot.PX4, transport="tcp") as rig:
        endpoint = rig.fleet.endpoint_of(0)
        await run_for(rig.clock, 1.5)
        assert endpoint.stats.dropped_no_peer >= 10 and not endpoint.connected, "no client: frames dropped, counted"
        first = RawStreamClient(rig.clock, rig.fleet.gcs_address(0))
        await first.wait(lambda: first.last("HEARTBEAT") is not None, 2.0, "a heartbeat on the first client")
        second = RawStreamClient(rig.clock, rig.fleet.gcs_address(0))
        try:
            await second.wait(lambda: first.hung_up, 1.0, "the first client hung up")
            since_s = rig.clock.now_s()
            await second.wait(lambda: second.of_type("HEARTBEAT", since_s), 2.0, "heartbeats on the second client")
            assert (await second.ack(ARM, 1)).result == ACCEPTED
            assert endpoint.stats.connections == 2
        finally:
            first.close()
            second.close()


async def test_a_pty_with_no_client_drops_frames_and_each_client_that_opens_it_starts_clean() -> None:
    async with sitl_rig(Autopilot.PX4, transport="serial") as rig:
        endpoint = rig.fleet.endpoint_of(0)
        path = rig.fleet.gcs_address(0)
        await run_for(rig.clock, 1.0)
        assert endpoint.stats.dropped_no_peer >= 10 and not endpoint.connected, "nothing attached: frames dropped, counted"
        client = RawStreamClient(rig.clock, path)
        try:
            await client.wait(lambda: client.last("HEARTBEAT") is not None, 2.0, "a heartbeat")
            assert (await client.ack(ARM, 1)).result == ACCEPTED
        finally:
            client.close()
        await run_for(rig.clock, 0.3)
        assert not endpoint.connected, "the pty saw the client close the device"
        silent = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)  # opens, never reads, closes
        await run_for(rig.clock, 0.5)
        os.close(silent)
        await run_for(rig.clock, 0.3)
        assert not endpoint.connected
        client = RawStreamClient(rig.clock, path)
        opened_s = rig.clock.now_s()
        try:
            await client.wait(lambda: client.last("LOCAL_POSITION_NED") is not None, 1.0, "telemetry")
            first = client.of_type("LOCAL_POSITION_NED")[0]
            assert first.time_boot_ms / 1000.0 >= opened_s - 0.05, "nothing stale from the client before"
            assert (await client.ack(ARM, 0)).result == ACCEPTED and not rig.fleet.armed(0)
        finally:
            client.close()
        assert endpoint.stats.connections == 3


async def test_a_client_that_does_not_read_never_blocks_the_vehicle_and_gets_only_whole_frames() -> None:
    async with sitl_rig(Autopilot.PX4, transport="serial") as rig:
        endpoint = rig.fleet.endpoint_of(0)
        rig.fleet.pause_link(0, uplink=False)  # only the frames below go out
        reader = os.open(rig.fleet.gcs_address(0), os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        try:
            blob = frame(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_INFO, b"x" * 50, 0, 0))
            sent = 3000  # 200 kB: more than the pty and the queue hold
            for _ in range(sent):
                endpoint.send(blob)
            dropped = endpoint.stats.dropped_full
            assert dropped > 0 and len(endpoint._pending) <= MAX_PENDING_BYTES
            parser = mavlink.MAVLink(None)
            received = []
            idle_rounds = 0
            while idle_rounds < 3:
                try:
                    received += parser.parse_buffer(os.read(reader, 65536)) or []
                    idle_rounds = 0
                except BlockingIOError:
                    idle_rounds += 1
                await run_for(rig.clock, 0.01)  # the vehicle writes out its queue as the device drains
            assert all(message.get_type() == "STATUSTEXT" for message in received), "only whole frames on the wire"
            assert len(received) == sent - dropped, "every frame not counted as dropped arrived"
            assert endpoint.stats.dropped_full == dropped and not endpoint._pending
        finally:
            os.close(reader)


# ---------------------------------------------------------- the driver side


async def test_signing_works_on_a_stream_and_unsigned_frames_are_dropped() -> None:
    key = bytes(range(32))
    async with sitl_rig(Autopilot.PX4, transport="tcp", signing_key=key) as rig:
        driver = rig.driver(0, signing_key=key.hex())
        await driver.connect()
        await driver.arm()
        endpoint = rig.fleet.endpoint_of(0)
        assert rig.fleet.armed(0) and endpoint.stats.bad_signature == 0
        await driver.close()
        plain = RawStreamClient(rig.clock, rig.fleet.gcs_address(0))
        try:
            plain.command(ARM, 0)
            await run_for(rig.clock, 0.3)
            assert rig.fleet.armed(0) and not plain.acks(ARM), "the unsigned disarm was dropped"
            assert endpoint.stats.bad_signature >= 1
        finally:
            plain.close()


@pytest.mark.parametrize("transport", ["tcp", "serial"])
async def test_pause_link_cuts_a_stream_and_the_driver_finds_the_vehicle_again(transport: str) -> None:
    async with sitl_rig(Autopilot.ARDUPILOT, transport=transport) as rig:
        driver = rig.driver(0, link_timeout_s=1.5)
        await fly(driver)
        rig.fleet.pause_link(0)
        await wait_until(rig.clock, lambda: driver.state.link_state is LinkState.LOST, 3.0, "LOST")
        rig.fleet.resume_link(0)
        await wait_until(rig.clock, lambda: driver.state.link_state is LinkState.CONNECTED, 2.0, "CONNECTED again")
        assert driver.link.stats.reconnects == 0 and rig.fleet.endpoint_of(0).stats.connections == 1, "the stream itself never broke"


async def test_two_vehicles_share_one_tcp_server_and_are_told_apart() -> None:
    async with sitl_rig(Autopilot.PX4, 2, transport="tcp", shared_port=True) as rig:
        assert rig.fleet.gcs_address(0) == rig.fleet.gcs_address(1)
        one = rig.driver(0)
        two = rig.driver(1, address=rig.fleet.gcs_address(0))
        await one.connect()
        await two.connect()
        await two.arm()
        assert (rig.fleet.armed(0), rig.fleet.armed(1)) == (False, True)
        assert rig.fleet.endpoint_of(0).stats.connections == 1, "one connection carries both"


async def test_the_link_puts_split_frames_together_and_drops_garbage_from_the_vehicle() -> None:
    clock = SimClock()
    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    link = MavlinkLink(LinkSettings(f"tcp:127.0.0.1:{server.getsockname()[1]}"), clock)
    received = []
    try:
        await link.open()
        vehicle, _ = server.accept()
        link.subscribe(1, received.append)
        sender = mavlink.MAVLink(None, 1, 1)
        heartbeat = bytes(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 3, 3).pack(sender))
        vehicle.sendall(b"\x01\x02garbage" + heartbeat[:5])
        await run_for(clock, 0.1)
        assert not received and link.stats.malformed == 1
        vehicle.sendall(heartbeat[5:] + heartbeat)
        await wait_until(clock, lambda: len(received) == 2, 1.0, "two heartbeats")
        assert all(message.get_type() == "HEARTBEAT" for message in received) and link.stats.truncated == 0
        vehicle.setblocking(False)
        await run_for(clock, 1.1)
        sent = mavlink.MAVLink(None).parse_buffer(vehicle.recv(65536)) or []
        assert any(message.get_type() == "HEARTBEAT" and message.type == mavlink.MAV_TYPE_GCS for message in sent), (
            "the GCS heartbeat went out on the stream"
        )
        vehicle.close()
    finally:
        await link.close()
        server.close()


async def test_a_dropped_tcp_client_connects_again_at_once_and_flies_on() -> None:
    async with sitl_rig(Autopilot.ARDUPILOT, transport="tcp") as rig:
        driver = rig.driver(0)
        await fly(driver)
        endpoint = rig.fleet.endpoint_of(0)
        rig.fleet.drop_clients(0)
        dropped_s = rig.clock.now_s()
        await wait_until(rig.clock, lambda: driver.link.stats.reconnects == 1 and endpoint.connected, 1.5, "the link connected again")
        assert rig.clock.now_s() - dropped_s < 0.5, "the first attempt goes at once"
        assert endpoint.stats.connections == 2 and driver.state.link_state is LinkState.CONNECTED
        start_m = rig.fleet.position_m(0)
        for _ in range(10):
            await driver.set_velocity(np.array([0.5, 0.0, 0.0]))
            await run_for(rig.clock, 0.1)
        assert rig.fleet.position_m(0)[0] - start_m[0] == pytest.approx(0.5, abs=0.15)
        assert not [event for event in rig.recorder.events_of(LinkChanged) if event.new is LinkState.LOST]


async def test_a_vehicle_that_stops_serving_tcp_is_lost_then_found_again_when_it_listens() -> None:
    async with sitl_rig(Autopilot.ARDUPILOT, transport="tcp") as rig:
        driver = rig.driver(0, link_timeout_s=1.5)
        await fly(driver)
        endpoint = rig.fleet.endpoint_of(0)
        assert isinstance(endpoint, TcpServerEndpoint)
        endpoint.close()  # the vehicle's link goes down: the connection closes and nothing listens
        down_s = rig.clock.now_s()
        await wait_until(rig.clock, lambda: driver.state.link_state is LinkState.LOST, 3.0, "LOST")
        (lost,) = [event for event in rig.recorder.events_of(LinkChanged) if event.new is LinkState.LOST]
        assert 1.5 - 1.0 <= lost.time_s - down_s <= 1.5 + 0.1, "LOST within link_timeout_s of the last heartbeat"
        await run_for(rig.clock, 2.5)
        assert driver.link.stats.reconnects == 0 and driver.link.stats.unsent > 0, "refused meanwhile, frames dropped"
        assert driver.link.is_open and not driver.link.connected
        endpoint.open()  # listening again, on the same port
        up_s = rig.clock.now_s()
        await wait_until(rig.clock, lambda: driver.state.link_state is LinkState.CONNECTED, RECONNECT_PERIOD_S + 1.5, "CONNECTED again")
        assert rig.clock.now_s() - up_s <= RECONNECT_PERIOD_S + 1.1, "an attempt every second finds it"
        (restored,) = [event for event in rig.recorder.events_of(LinkChanged) if event.old is LinkState.LOST]
        assert restored.new is LinkState.CONNECTED and driver.link.stats.reconnects == 1
        start_m = rig.fleet.position_m(0)
        for _ in range(10):
            await driver.set_velocity(np.array([0.0, 0.5, 0.0]))
            await run_for(rig.clock, 0.1)
        assert rig.fleet.position_m(0)[1] - start_m[1] == pytest.approx(0.5, abs=0.15), "the driver flies the vehicle again"
        assert driver.state.flight_state is FlightState.FLYING


async def test_a_serial_link_whose_device_goes_away_is_lost_without_spinning() -> None:
    async with sitl_rig(Autopilot.PX4, transport="serial") as rig:
        driver = rig.driver(0, link_timeout_s=1.0)
        await driver.connect()
        endpoint = rig.fleet.endpoint_of(0)
        assert isinstance(endpoint, PtyEndpoint)
        endpoint.close()  # the adapter is unplugged: the device hangs up
        await wait_until(rig.clock, lambda: driver.state.link_state is LinkState.LOST, 2.0, "LOST")
        assert not driver.link.connected and driver.link.is_open, "a hung-up device is no longer watched"
        with pytest.raises(Exception, match="nothing heard from the vehicle"):
            await driver.set_velocity(np.array([0.1, 0.0, 0.0]))


# ------------------------------------------------------------------- the CLI


def cli_parser() -> argparse.ArgumentParser:
    root = argparse.ArgumentParser(prog="flysafe")
    add_sim_commands(root.add_subparsers(dest="command", required=True))
    return root


def test_cli_tcp_defaults_to_ardupilots_port_and_serial_refuses_a_port(capsys) -> None:
    args = cli_parser().parse_args(["sim", "mavlink", "--transport", "tcp"])
    assert args.transport == "tcp" and not args.base_port_given
    assert cli_parser().parse_args(["sim", "mavlink"]).transport == "udp"
    from gcs.cli_sim import main

    assert main(["sim", "mavlink", "--transport", "serial", "--base-port", "5760", "--duration-s", "0.1"]) == 2
    assert "--base-port: a serial (pseudo-terminal) vehicle has no port" in capsys.readouterr().err


def test_cli_serves_each_vehicle_on_its_own_tcp_port(capsys) -> None:
    base = free_tcp_base_port(2)
    args = cli_parser().parse_args(
        [
            "sim",
            "mavlink",
            "--transport",
            "tcp",
            "--count",
            "2",
            "--autopilot",
            "ardupilot",
            "--base-port",
            str(base),
            "--duration-s",
            "3.0",
        ]
    )
    results: list[int] = []
    runner = threading.Thread(target=lambda: results.append(args.func(args)))
    runner.start()
    heartbeats = []
    clients = []
    try:
        for index in range(2):
            deadline = time.monotonic() + 10.0
            while True:
                try:
                    clients.append(socket.create_connection(("127.0.0.1", base + 10 * index), timeout=5.0))
                    break
                except ConnectionRefusedError:
                    if time.monotonic() > deadline:
                        raise
                    time.sleep(0.02)
        for client in clients:
            parse = mavlink.MAVLink(None)
            found = None
            while found is None:
                for message in parse.parse_buffer(client.recv(65536)) or []:
                    if message.get_type() == "HEARTBEAT":
                        found = message
                        break
            heartbeats.append(found)
    finally:
        for client in clients:
            client.close()
        runner.join(timeout=15.0)
    assert results == [0]
    assert [heartbeat.get_srcSystem() for heartbeat in heartbeats] == [1, 2]
    assert all(heartbeat.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA for heartbeat in heartbeats)
    output = capsys.readouterr().out
    assert "2 ArduCopter SITL vehicle(s) on 127.0.0.1 over TCP" in output
    assert (
        f"mav1: system 1, connect to tcp:127.0.0.1:{base}," in output and f"mav2: system 2, connect to tcp:127.0.0.1:{base + 10}," in output
    )


def test_cli_serial_prints_a_device_that_pymavlink_opens(tmp_path) -> None:
    process = subprocess.Popen(
        [sys.executable, "-m", "gcs.cli_sim", "sim", "mavlink", "--transport", "serial", "--duration-s", "30"],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert process.stdout is not None
        header = process.stdout.readline()
        assert "1 PX4 SITL vehicle(s) on pseudo-terminals" in header, header + (process.stderr.read() if process.poll() is not None else "")
        line = process.stdout.readline()
        path = line.split("connect to ", 1)[1].split(",", 1)[0]
        assert path.startswith("/dev/"), line
        connection = mavutil.mavlink_connection(path, baud=57600, dialect="ardupilotmega")
        try:
            heartbeat = connection.recv_match(type="HEARTBEAT", blocking=True, timeout=10.0)
            assert heartbeat is not None and heartbeat.get_srcSystem() == 1 and heartbeat.autopilot == mavlink.MAV_AUTOPILOT_PX4
        finally:
            connection.close()
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=15.0)
        assert process.returncode == 0, err
        assert "collisions: 0" in out
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
