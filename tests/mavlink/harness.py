"""SITL fleets and MAVLink drivers wired together for the tests (all on 127.0.0.1).

By default the world and the drivers share one fast :class:`SimClock`: the
UDP traffic is real, read by the loop between clock steps, so a minute of
flight takes a second or two.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import socket
import time
from collections.abc import AsyncIterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from drivers.base import DriverContext, VehicleSpec
from drivers.mavlink.driver import MavlinkDriver
from drivers.mavlink.link import POOL_RESOURCE, LinkPool, LinkSettings
from sim.kernel.clock import Clock, SimClock
from sim.placement import grid_positions
from sim.sitl.mavlink import Autopilot, SitlFleet
from sim.world import SimWorld
from tests.drivers.conformance import Recorder

ARENA_MIN_M = (0.0, 0.0, 0.0)
ARENA_MAX_M = (10.0, 10.0, 5.0)


@dataclass
class Rig:
    """A world, its SITL fleet, and drivers for some of its vehicles."""

    clock: Clock
    world: SimWorld
    fleet: SitlFleet
    recorder: Recorder
    resources: dict = field(default_factory=dict)
    drivers: list[MavlinkDriver] = field(default_factory=list)

    def context(self) -> DriverContext:
        return DriverContext(clock=self.clock, on_state=self.recorder.on_state, on_event=self.recorder.on_event, resources=self.resources)

    def driver(self, index: int = 0, address: str | None = None, **options: object) -> MavlinkDriver:
        options.setdefault("system_id", int(self.fleet.system_ids[index]))
        spec = VehicleSpec(self.fleet.vehicle_ids[index], "mavlink", address or self.fleet.gcs_address(index), options)
        driver = MavlinkDriver(spec, self.context())
        self.drivers.append(driver)
        return driver


#: A listening GCS address on a port the system picks (:attr:`MavlinkLink.local_port` tells which).
GCS_ANY_PORT = "udpin:127.0.0.1:0"


@contextlib.asynccontextmanager
async def listening_gcs(clock: Clock) -> AsyncIterator[tuple[dict[str, Any], int]]:
    """A GCS link on :data:`GCS_ANY_PORT`, open before any SITL exists: (driver resources, its port).

    Drivers given these resources and the address ``GCS_ANY_PORT`` share the
    link, and SITL vehicles told the port send to it: no port number is ever
    handed out unbound.
    """
    pool = LinkPool()
    link = await pool.acquire(LinkSettings(GCS_ANY_PORT), clock)
    port = link.local_port
    assert port is not None
    try:
        yield {POOL_RESOURCE: pool}, port
    finally:
        await pool.release(link)


def make_world(clock: Clock, seed: int = 5, **world_options: object) -> SimWorld:
    return SimWorld(clock, ARENA_MIN_M, ARENA_MAX_M, rng=np.random.default_rng(seed), **world_options)


@contextlib.asynccontextmanager
async def sitl_rig(
    autopilot: Autopilot = Autopilot.PX4,
    count: int = 1,
    *,
    clock: Clock | None = None,
    positions_m: np.ndarray | None = None,
    world_options: Mapping[str, object] | None = None,
    resources: dict[str, Any] | None = None,
    **fleet_options: object,
) -> AsyncIterator[Rig]:
    clock = clock or SimClock()
    world = make_world(clock, **(world_options or {}))
    positions = grid_positions(count, world.arena_min_m, world.arena_max_m, 1.5) if positions_m is None else positions_m
    fleet = SitlFleet(world, autopilot, positions, **fleet_options)
    fleet.start()
    rig = Rig(clock, world, fleet, Recorder(), resources if resources is not None else {})
    try:
        yield rig
    finally:
        for driver in rig.drivers:
            await driver.close()
        fleet.close()
        world.close()


async def run_for(clock: Clock, duration_s: float, step_s: float = 0.02) -> None:
    """Let ``duration_s`` of clock time pass in small steps, so datagrams are read as time goes
    (one long sleep on a fast SimClock would deliver everything sent meanwhile at its end)."""
    end_s = clock.now_s() + duration_s
    while clock.now_s() < end_s - 1e-9:
        await clock.sleep(min(step_s, end_s - clock.now_s()))


class RawClient:
    """A bare MAVLink GCS (pymavlink only, not our driver) on 127.0.0.1, read from the loop."""

    def __init__(
        self, clock: Clock, vehicle_port: int, system_id: int = 255, component_id: int = 190, signing_key: bytes | None = None
    ) -> None:
        from pymavlink.dialects.v20 import ardupilotmega as mavlink

        self.mavlink = mavlink
        self.clock = clock
        self.vehicle = ("127.0.0.1", vehicle_port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        client = self

        class _Writer:
            def write(self, frame: bytes) -> None:
                client.sock.sendto(frame, client.vehicle)

        self.encoder = mavlink.MAVLink(_Writer(), system_id, component_id)
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        if signing_key is not None:
            for encoder in (self.encoder, self.parser):
                encoder.signing.secret_key = signing_key
                encoder.signing.sign_outgoing = encoder is self.encoder
                encoder.signing.timestamp = int((time.time() - 1_420_070_400) * 100_000)
        self.messages: list[tuple[float, object]] = []
        self._loop = asyncio.get_running_loop()
        self._loop.add_reader(self.sock.fileno(), self._readable)

    def _readable(self) -> None:
        while True:
            try:
                data, _ = self.sock.recvfrom(65535)
            except BlockingIOError:
                return
            for message in self.parser.parse_buffer(data) or []:
                self.messages.append((self.clock.now_s(), message))

    def send(self, message) -> None:
        self.encoder.send(message)

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.vehicle)

    def heartbeat(self) -> None:
        m = self.mavlink
        self.send(m.MAVLink_heartbeat_message(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, m.MAV_STATE_ACTIVE, 3))

    def command(self, command: int, *params: float, target_system: int = 1, target_component: int = 1, confirmation: int = 0) -> None:
        values = list(params) + [0.0] * (7 - len(params))
        self.send(self.mavlink.MAVLink_command_long_message(target_system, target_component, command, confirmation, *values))

    def setpoint_position(self, north_m: float, east_m: float, down_m: float, target_system: int = 1) -> None:
        m = self.mavlink
        self.send(
            m.MAVLink_set_position_target_local_ned_message(
                0, target_system, 1, m.MAV_FRAME_LOCAL_NED, 0b1101_1111_1000, north_m, east_m, down_m, 0, 0, 0, 0, 0, 0, 0, 0
            )
        )

    def setpoint_velocity(self, vn: float, ve: float, vd: float, target_system: int = 1) -> None:
        m = self.mavlink
        self.send(
            m.MAVLink_set_position_target_local_ned_message(
                0, target_system, 1, m.MAV_FRAME_LOCAL_NED, 0b1101_1100_0111, 0, 0, 0, vn, ve, vd, 0, 0, 0, 0, 0
            )
        )

    def of_type(self, kind: str, since_s: float = -1.0) -> list:
        return [message for time_s, message in self.messages if time_s >= since_s and message.get_type() == kind]

    def last(self, kind: str):
        found = self.of_type(kind)
        return found[-1] if found else None

    def acks(self, command: int, since_s: float = -1.0) -> list:
        return [ack for ack in self.of_type("COMMAND_ACK", since_s) if ack.command == command]

    def texts(self, since_s: float = -1.0) -> list[str]:
        return [message.text for message in self.of_type("STATUSTEXT", since_s)]

    async def wait_text(self, fragment: str, timeout_s: float = 0.5, since_s: float = -1.0) -> str:
        """The first STATUSTEXT containing ``fragment`` (waiting for it to arrive)."""
        await self.wait(lambda: any(fragment in text for text in self.texts(since_s)), timeout_s, f"a STATUSTEXT with {fragment!r}")
        return next(text for text in self.texts(since_s) if fragment in text)

    async def wait(self, condition, timeout_s: float, what: str, poll_s: float = 0.02) -> None:
        deadline_s = self.clock.now_s() + timeout_s
        while not condition():
            if self.clock.now_s() >= deadline_s:
                raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
            await self.clock.sleep(poll_s)

    async def ack(self, command: int, *params: float, timeout_s: float = 1.0, **kwargs) -> object:
        """Send a command and return its COMMAND_ACK."""
        since_s = self.clock.now_s()
        self.command(command, *params, **kwargs)
        await self.wait(lambda: self.acks(command, since_s), timeout_s, f"COMMAND_ACK of {command}")
        return self.acks(command, since_s)[-1]

    async def stream_position(
        self,
        north_m: float,
        east_m: float,
        down_m: float,
        duration_s: float,
        rate_hz: float = 20.0,
        target_system: int = 1,
        heartbeats: bool = True,
    ) -> None:
        """Stream a position setpoint (and, like a GCS, a heartbeat every second)."""
        end_s = self.clock.now_s() + duration_s
        next_heartbeat_s = self.clock.now_s()
        while self.clock.now_s() < end_s:
            if heartbeats and self.clock.now_s() >= next_heartbeat_s:
                self.heartbeat()
                next_heartbeat_s += 1.0
            self.setpoint_position(north_m, east_m, down_m, target_system)
            await self.clock.sleep(1.0 / rate_hz)

    def close(self) -> None:
        self._loop.remove_reader(self.sock.fileno())
        self.sock.close()


class RawStreamClient(RawClient):
    """A bare MAVLink GCS on one byte stream: a TCP connection (``tcp:HOST:PORT``) or a
    serial device (a pty's path), read from the loop. Same helpers as :class:`RawClient`."""

    def __init__(self, clock: Clock, address: str, system_id: int = 255, component_id: int = 190) -> None:
        from pymavlink.dialects.v20 import ardupilotmega as mavlink

        self.mavlink = mavlink
        self.clock = clock
        self.sock: socket.socket | None = None
        if address.startswith("tcp:"):
            host, port = address[4:].rsplit(":", 1)
            self.sock = socket.create_connection((host, int(port)), timeout=2.0)
            self.sock.setblocking(False)
            self.fd = self.sock.fileno()
        else:
            self.fd = os.open(address, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        client = self

        class _Writer:
            def write(self, frame: bytes) -> None:
                client.send_raw(frame)

        self.encoder = mavlink.MAVLink(_Writer(), system_id, component_id)
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.messages: list[tuple[float, object]] = []
        self.hung_up = False
        self._loop = asyncio.get_running_loop()
        self._loop.add_reader(self.fd, self._readable)

    def _readable(self) -> None:
        while True:
            try:
                data = os.read(self.fd, 65536)
            except BlockingIOError:
                return
            except OSError:
                data = b""
            if not data:
                self.hung_up = True
                self._loop.remove_reader(self.fd)
                return
            for message in self.parser.parse_buffer(data) or []:
                self.messages.append((self.clock.now_s(), message))

    def send_raw(self, data: bytes) -> None:
        view = memoryview(bytes(data))
        while view:
            view = view[os.write(self.fd, view) :]

    def close(self) -> None:
        if not self.hung_up:
            self._loop.remove_reader(self.fd)
        if self.sock is not None:
            self.sock.close()
        else:
            os.close(self.fd)
