"""Bad input to a SITL Crazyflie is counted and dropped; the vehicle answers on as before."""

from __future__ import annotations

import socket
import struct

import numpy as np

from sim.sitl.crazyflie import SupervisorState
from sim.sitl.crazyflie.crtp import Packet, Port, decode
from tests.crazyflie.harness import crazyflie_rig
from tests.drivers.conformance import wait_until


class RawCrtp:
    """A bare UDP socket speaking CRTP (no cflib), read without blocking."""

    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.vehicle = ("127.0.0.1", port)

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.vehicle)

    def send(self, port: int, channel: int, data: bytes) -> None:
        self.send_raw(Packet(port, channel, data).encode())

    def received(self) -> list[Packet]:
        packets = []
        while True:
            try:
                data, _ = self.sock.recvfrom(2048)
            except BlockingIOError:
                return packets
            packets.append(decode(data))

    def close(self) -> None:
        self.sock.close()


async def test_malformed_and_unknown_packets_are_counted_and_dropped() -> None:
    async with crazyflie_rig(protocol_version=7) as rig:  # before protocol 12 the supervisor port is unknown
        client = RawCrtp(rig.fleet.ports[0])
        try:
            malformed = [
                b"",  # no header
                bytes(40),  # longer than any CRTP packet
                Packet(Port.PARAM, 1, b"\x01").encode(),  # a read without its 16-bit id
                Packet(Port.PARAM, 2, b"\x00\x00\x01\x02\x03").encode(),  # a uint8 parameter written with 3 bytes
                Packet(Port.COMMANDER_GENERIC, 0, b"\x01\x00\x00").encode(),  # velocity setpoint cut short
                Packet(Port.COMMANDER, 0, b"\x00" * 5).encode(),  # RPYT cut short
                Packet(Port.SETPOINT_HL, 0, b"\x07\x00\x00").encode(),  # take-off cut short
                Packet(Port.LOG, 1, b"\x06\x01\x07\x00").encode(),  # log block with half a variable
                Packet(Port.LOCALIZATION, 0, b"\x00" * 7).encode(),  # external position cut short
                Packet(Port.PLATFORM, 1, b"").encode(),  # version request without a command
            ]
            unknown_ports = [Packet(port, 0, b"\x00").encode() for port in (0x1, 0xA, 0xB, 0xC, 0xE, Port.SUPERVISOR)]
            unknown_commands = [
                Packet(Port.LOG, 1, b"\x63").encode(),
                Packet(Port.PARAM, 0, b"\x09").encode(),
                Packet(Port.COMMANDER_GENERIC, 0, b"\x42").encode(),
                Packet(Port.SETPOINT_HL, 0, b"\x63\x00").encode(),
                Packet(Port.PLATFORM, 1, b"\x09").encode(),
                Packet(Port.LOCALIZATION, 2, b"\x00").encode(),
            ]
            for datagram in malformed + unknown_ports + unknown_commands:
                client.send_raw(datagram)
            client.send(Port.COMMANDER_GENERIC, 0, struct.pack("<Bffff", 1, float("nan"), 0.0, 0.0, 0.0))  # NaN setpoint
            client.send(Port.PARAM, 0, b"\x03")  # a good TOC info request, after all that
            await wait_until(
                rig.clock,
                lambda: rig.fleet.stats().vehicles[0].packets >= len(malformed) + len(unknown_ports) + len(unknown_commands),
                2.0,
                "every datagram",
                0.01,
            )
            await rig.clock.sleep(0.1)
            stats = rig.fleet.stats().vehicles[0]
            assert stats.malformed == len(malformed)
            assert stats.unknown_port == len(unknown_ports)
            assert stats.unknown_command == len(unknown_commands)
            assert stats.refused_commands == 1, "the NaN setpoint"
            assert stats.handler_errors == 0
            answers = [packet for packet in client.received() if packet.port == Port.PARAM and packet.channel == 0]
            assert answers and answers[-1].data[0] == 3, "the vehicle still answers"
            assert rig.fleet.supervisor_state(0) is SupervisorState.PRE_FLIGHT
            assert np.array_equal(rig.fleet.position_m(0), rig.world.position_m(0))
        finally:
            client.close()
