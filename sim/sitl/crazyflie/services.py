"""The CRTP services of a SITL Crazyflie: one handler per port, as the firmware answers them.

:class:`CrtpServices` takes every packet a vehicle receives and answers or
acts on it: the link service (echo, the "Bitcraze Crazyflie" source string,
the null packet of a scan), the platform service (protocol and firmware
version, the arming request), memory (no memories), parameters and log
(:mod:`~sim.sitl.crazyflie.params`, :mod:`~sim.sitl.crazyflie.log_blocks`),
the setpoint ports, the high-level commander, localization and, from CRTP
protocol 12 on, the supervisor port. Unknown ports and commands are counted
and dropped; a packet too short for its command is malformed.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from sim.sitl.crazyflie import params as param_table
from sim.sitl.crazyflie.crtp import MAX_DATA_BYTES, MalformedPacket, Packet, Port, need
from sim.sitl.crazyflie.firmware import FleetFirmware, Plan, Setpoint
from sim.sitl.crazyflie.log_blocks import SETTINGS_CHANNEL, LogBlocks
from sim.sitl.crazyflie.log_toc import LOG_TOC
from sim.sitl.crazyflie.params import PARAM_TOC
from sim.sitl.crazyflie.profiles import SUPERVISOR_PORT_PROTOCOL

LINK_ECHO, LINK_SOURCE, LINK_SINK, LINK_NULL = 0, 1, 2, 3
SOURCE_TEXT = b"Bitcraze Crazyflie"

PLATFORM_COMMAND, VERSION_COMMAND, APP_CHANNEL = 0, 1, 2
PLATFORM_SET_CONT_WAVE, PLATFORM_REQUEST_ARMING, PLATFORM_REQUEST_CRASH_RECOVERY, PLATFORM_USER_NOTIFICATION = 0, 1, 2, 3
VERSION_GET_PROTOCOL, VERSION_GET_FIRMWARE, VERSION_GET_DEVICE_TYPE = 0, 1, 2

MEM_INFO_CHANNEL = 0
MEM_CMD_INFO_NBR = 1

GENERIC_SETPOINT_CHANNEL, GENERIC_META_CHANNEL = 0, 1
META_NOTIFY_SETPOINT_STOP = 0

LOC_POSITION_CHANNEL, LOC_GENERIC_CHANNEL = 0, 1
LOC_EMERGENCY_STOP, LOC_EMERGENCY_STOP_WATCHDOG, LOC_EXT_POSE, LOC_EXT_POSE_PACKED = 3, 4, 8, 9
LOC_IGNORED = (0, 1, 2, 6, 7, 10, 11, 12)  # ranging, LPP, GNSS, lighthouse: accepted, not simulated

HL_SET_GROUP_MASK, HL_TAKEOFF, HL_LAND, HL_STOP, HL_GO_TO = 0, 1, 2, 3, 4
HL_START_TRAJECTORY, HL_DEFINE_TRAJECTORY, HL_TAKEOFF_2, HL_LAND_2 = 5, 6, 7, 8
HL_TAKEOFF_WITH_VELOCITY, HL_LAND_WITH_VELOCITY, HL_SPIRAL, HL_GO_TO_2, HL_START_TRAJECTORY_2 = 9, 10, 11, 12, 13

SUPERVISOR_INFO_CHANNEL, SUPERVISOR_COMMAND_CHANNEL = 0, 1
SUP_CMD_ARM, SUP_CMD_RECOVER, SUP_CMD_EMERGENCY_STOP, SUP_CMD_EMERGENCY_STOP_WATCHDOG, SUP_CMD_GET_BITFIELD = 0x01, 0x02, 0x03, 0x04, 0x0C
SUP_RESPONSE = 0x80

# generic setpoint types (crtp_commander_generic.c); the legacy ones negate the yaw rate
_VELOCITY_WORLD_LEGACY, _ZDISTANCE_LEGACY, _CPPM, _ALT_HOLD, _HOVER_LEGACY, _FULL_STATE, _POSITION = 1, 2, 3, 4, 5, 6, 7
_VELOCITY_WORLD, _ZDISTANCE, _HOVER, _MANUAL, _STOP = 8, 9, 10, 11, 0

Reply = Callable[[int, Packet], None]


@dataclass
class ServiceCounts:
    """What one vehicle's services did with their packets."""

    unknown_port: int = 0
    unknown_command: int = 0
    null_packets: int = 0
    echoes: int = 0
    param_reads: int = 0
    param_writes: int = 0
    log_commands: int = 0
    arming_requests: int = 0
    platform_arming_requests: int = 0  # of them, on the platform port (protocol < 12 clients)
    external_poses: int = 0


class CrtpServices:
    """Every port of every vehicle of a fleet."""

    def __init__(
        self,
        firmware: FleetFirmware,
        param_values: np.ndarray,
        log_blocks: list[LogBlocks],
        reply: Reply,
        now_s: Callable[[], float],
        *,
        protocol_version: int,
        device_type: str,
        release: str,
        on_setpoint: Callable[[int, float], None],
        on_param_written: Callable[[int, str, float], None],
        on_external_position: Callable[[int, tuple[float, float, float]], None],
    ) -> None:
        self.firmware = firmware
        self.param_values = param_values
        self.log_blocks = log_blocks
        self._reply = reply
        self._now_s = now_s
        self.protocol_version = protocol_version
        self.device_type = device_type
        self.release = release
        self._on_setpoint = on_setpoint
        self._on_external_position = on_external_position
        self._on_param_written = on_param_written
        self.counts = [ServiceCounts() for _ in log_blocks]
        self.group_masks = np.zeros(len(log_blocks), dtype=np.uint8)

    def handle(self, index: int, packet: Packet) -> None:
        """Act on and answer one packet of vehicle ``index`` (raises MalformedPacket)."""
        handler = self._ports.get(packet.port)
        if handler is None or (packet.port == Port.SUPERVISOR and self.protocol_version < SUPERVISOR_PORT_PROTOCOL):
            self.counts[index].unknown_port += 1
            return
        try:
            handler(self, index, packet)
        except (struct.error, IndexError) as error:
            raise MalformedPacket(f"port {packet.port} channel {packet.channel}: {error}") from None

    def _send(self, index: int, port: int, channel: int, data: bytes) -> None:
        self._reply(index, Packet(port, channel, data[:MAX_DATA_BYTES]))

    def _unknown(self, index: int) -> None:
        self.counts[index].unknown_command += 1

    # ------------------------------------------------------------- link

    def _link(self, index: int, packet: Packet) -> None:
        if packet.channel == LINK_NULL:
            self.counts[index].null_packets += 1
            self._send(index, Port.LINK, LINK_NULL, b"")
        elif packet.channel == LINK_ECHO:
            self.counts[index].echoes += 1
            self._send(index, Port.LINK, LINK_ECHO, packet.data)
        elif packet.channel == LINK_SOURCE:
            self._send(index, Port.LINK, LINK_SOURCE, SOURCE_TEXT.ljust(MAX_DATA_BYTES, b"\0"))
        # the sink channel takes anything and answers nothing

    # --------------------------------------------------------- platform

    def _platform(self, index: int, packet: Packet) -> None:
        data = packet.data
        if packet.channel == VERSION_COMMAND:
            need(data, 1, "platform version command")
            if data[0] == VERSION_GET_PROTOCOL:
                self._send(index, Port.PLATFORM, VERSION_COMMAND, struct.pack("<Bi", VERSION_GET_PROTOCOL, self.protocol_version))
            elif data[0] == VERSION_GET_FIRMWARE:
                self._send(index, Port.PLATFORM, VERSION_COMMAND, bytes((VERSION_GET_FIRMWARE,)) + self.release.encode("ascii"))
            elif data[0] == VERSION_GET_DEVICE_TYPE:
                self._send(index, Port.PLATFORM, VERSION_COMMAND, bytes((VERSION_GET_DEVICE_TYPE,)) + self.device_type.encode("ascii"))
            else:
                self._unknown(index)
        elif packet.channel == PLATFORM_COMMAND:
            need(data, 1, "platform command")
            command = data[0]
            if command == PLATFORM_REQUEST_ARMING:
                need(data, 2, "arming request")
                self.counts[index].platform_arming_requests += 1
                success, armed = self._arm(index, bool(data[1]))
                self._send(index, Port.PLATFORM, PLATFORM_COMMAND, bytes((command, success, armed)))
            elif command == PLATFORM_REQUEST_CRASH_RECOVERY:
                self._send(index, Port.PLATFORM, PLATFORM_COMMAND, bytes((command, 1, 1)))
            elif command in (PLATFORM_SET_CONT_WAVE, PLATFORM_USER_NOTIFICATION):
                self._send(index, Port.PLATFORM, PLATFORM_COMMAND, data)
            else:
                self._unknown(index)
        elif packet.channel != APP_CHANNEL:
            self._unknown(index)

    def _arm(self, index: int, do_arm: bool) -> tuple[int, int]:
        self.counts[index].arming_requests += 1
        success = self.firmware.request_arming(index, do_arm)
        return int(success), int(self.firmware.armed[index])

    # ------------------------------------------------------ memory, toc

    def _memory(self, index: int, packet: Packet) -> None:
        if packet.channel == MEM_INFO_CHANNEL and packet.data[:1] == bytes((MEM_CMD_INFO_NBR,)):
            self._send(index, Port.MEM, MEM_INFO_CHANNEL, bytes((MEM_CMD_INFO_NBR, 0)))  # no memories
        else:
            self._unknown(index)

    def _param(self, index: int, packet: Packet) -> None:
        values = self.param_values[index]
        if packet.channel == 0:
            answer = PARAM_TOC.answer(packet.data)
        elif packet.channel == param_table.READ_CHANNEL:
            self.counts[index].param_reads += 1
            answer = param_table.read_reply(values, packet.data)
        elif packet.channel == param_table.WRITE_CHANNEL:
            written = param_table.decode_write(packet.data)
            answer = None if written is None else self._write_param(index, *written, reply=True)
        else:
            written = param_table.decode_set_by_name(packet.data)
            if written is not None:
                self._write_param(index, *written, reply=False)
            return
        if answer is None:
            self._unknown(index)
        else:
            self._send(index, Port.PARAM, packet.channel, answer)

    def _write_param(self, index: int, ident: int, value: float, *, reply: bool) -> bytes | None:
        self.counts[index].param_writes += 1
        self.param_values[index, ident] = value
        echo = param_table.write_reply(self.param_values[index], ident)  # the value as written, before the firmware acts on it
        self._on_param_written(index, param_table.PARAM_SPECS[ident].full_name, value)
        return echo if reply else None

    def _log(self, index: int, packet: Packet) -> None:
        if packet.channel == 0:
            answer = LOG_TOC.answer(packet.data)
        elif packet.channel == SETTINGS_CHANNEL:
            self.counts[index].log_commands += 1
            answer = self.log_blocks[index].command(packet.data, self._now_s())
        else:
            answer = None
        if answer is None:
            self._unknown(index)
        else:
            self._send(index, Port.LOG, packet.channel, answer)

    # -------------------------------------------------------- setpoints

    def _setpoint(self, index: int, kind: Setpoint, values: tuple[float, float, float, float]) -> None:
        now_s = self._now_s()
        self._on_setpoint(index, now_s)
        self.firmware.low_level_setpoint(index, kind, values, now_s)

    def _commander_rpyt(self, index: int, packet: Packet) -> None:
        roll, pitch, yaw_rate, thrust = struct.unpack_from("<fffH", packet.data)
        if thrust == 0:
            self._setpoint(index, Setpoint.STOP, (0.0, 0.0, 0.0, 0.0))
        else:
            self._setpoint(index, Setpoint.ATTITUDE, (roll, pitch, yaw_rate, float(thrust)))

    def _commander_generic(self, index: int, packet: Packet) -> None:
        data = packet.data
        need(data, 1, "generic commander")
        kind = data[0]
        if packet.channel == GENERIC_META_CHANNEL:
            if kind == META_NOTIFY_SETPOINT_STOP:
                (remain_ms,) = struct.unpack_from("<I", data, 1)
                self.firmware.notify_setpoint_stop(index, remain_ms / 1000.0, self._now_s())
            else:
                self._unknown(index)
            return
        if packet.channel != GENERIC_SETPOINT_CHANNEL:
            self._unknown(index)
            return
        if kind == _STOP:
            self._setpoint(index, Setpoint.STOP, (0.0, 0.0, 0.0, 0.0))
        elif kind in (_VELOCITY_WORLD_LEGACY, _VELOCITY_WORLD):
            vx, vy, vz, yaw_rate = struct.unpack_from("<ffff", data, 1)
            self._setpoint(index, Setpoint.VELOCITY, (vx, vy, vz, -yaw_rate if kind == _VELOCITY_WORLD_LEGACY else yaw_rate))
        elif kind in (_HOVER_LEGACY, _HOVER):
            vx, vy, yaw_rate, z = struct.unpack_from("<ffff", data, 1)
            self._setpoint(index, Setpoint.HOVER, (vx, vy, -yaw_rate if kind == _HOVER_LEGACY else yaw_rate, z))
        elif kind in (_ZDISTANCE_LEGACY, _ZDISTANCE):
            _, _, yaw_rate, z = struct.unpack_from("<ffff", data, 1)
            self._setpoint(index, Setpoint.HOVER, (0.0, 0.0, yaw_rate, z))
        elif kind == _POSITION:
            x, y, z, yaw = struct.unpack_from("<ffff", data, 1)
            self._setpoint(index, Setpoint.POSITION, (x, y, z, yaw))
        elif kind == _FULL_STATE:
            x_mm, y_mm, z_mm = struct.unpack_from("<hhh", data, 1)
            self._setpoint(index, Setpoint.POSITION, (x_mm / 1000.0, y_mm / 1000.0, z_mm / 1000.0, 0.0))
        elif kind == _ALT_HOLD:
            _, _, yaw_rate, vz = struct.unpack_from("<ffff", data, 1)
            self._setpoint(index, Setpoint.VELOCITY, (0.0, 0.0, vz, yaw_rate))
        elif kind in (_CPPM, _MANUAL):
            self._setpoint(index, Setpoint.ATTITUDE, (0.0, 0.0, 0.0, 0.0))
        else:
            self._unknown(index)

    # ------------------------------------------------------- high level

    def _high_level(self, index: int, packet: Packet) -> None:
        data = packet.data
        need(data, 2, "high-level command")
        command, group_mask = data[0], data[1]
        if command == HL_SET_GROUP_MASK:
            self.group_masks[index] = group_mask
            return
        if group_mask and not group_mask & int(self.group_masks[index]):
            return  # for another group
        firmware = self.firmware
        position = firmware.world.position_m(int(firmware.rows[index]))
        if command in (HL_TAKEOFF, HL_TAKEOFF_2, HL_TAKEOFF_WITH_VELOCITY):
            height_m, duration_s = self._height_and_duration(command, data, HL_TAKEOFF)
            firmware.high_level(index, Plan.TAKEOFF, (position[0], position[1], height_m), duration_s)
        elif command in (HL_LAND, HL_LAND_2, HL_LAND_WITH_VELOCITY):
            height_m, duration_s = self._height_and_duration(command, data, HL_LAND)
            firmware.high_level(index, Plan.LAND, (position[0], position[1], height_m), duration_s)
        elif command == HL_STOP:
            firmware.high_level(index, Plan.STOP, tuple(position), 0.0)
        elif command in (HL_GO_TO, HL_GO_TO_2):
            if command == HL_GO_TO:
                relative, x, y, z, _, duration_s = struct.unpack_from("<Bfffff", data, 2)
            else:
                relative, _, x, y, z, _, duration_s = struct.unpack_from("<BBfffff", data, 2)
            target = np.array([x, y, z]) + (position if relative else 0.0)
            firmware.high_level(index, Plan.GO_TO, tuple(target), duration_s)
        elif command in (HL_START_TRAJECTORY, HL_DEFINE_TRAJECTORY, HL_SPIRAL, HL_START_TRAJECTORY_2):
            firmware.refused_commands[index] += 1  # trajectories are not simulated
        else:
            self._unknown(index)

    @staticmethod
    def _height_and_duration(command: int, data: bytes, v1_command: int) -> tuple[float, float]:
        if command == v1_command:
            height_m, duration_s = struct.unpack_from("<ff", data, 2)
        elif command in (HL_TAKEOFF_2, HL_LAND_2):
            height_m, _, _, duration_s = struct.unpack_from("<ff?f", data, 2)
        else:  # with velocity: height, yaw, use current yaw, velocity, relative
            height_m, _, _, velocity_mps = struct.unpack_from("<ff?f", data, 2)
            duration_s = 0.0 if velocity_mps <= 0 else abs(height_m) / velocity_mps
        return height_m, duration_s

    # ----------------------------------------------------- localization

    def _localization(self, index: int, packet: Packet) -> None:
        data = packet.data
        if packet.channel == LOC_POSITION_CHANNEL:
            self.counts[index].external_poses += 1
            self._on_external_position(index, struct.unpack_from("<fff", data))
            return
        if packet.channel != LOC_GENERIC_CHANNEL:
            self._unknown(index)
            return
        need(data, 1, "localization generic")
        kind = data[0]
        if kind == LOC_EMERGENCY_STOP:
            self.firmware.emergency_stop(index)
        elif kind == LOC_EMERGENCY_STOP_WATCHDOG:
            self.firmware.emergency_stop_watchdog(index, self._now_s())
        elif kind == LOC_EXT_POSE:
            x, y, z, *_quaternion = struct.unpack_from("<fffffff", data, 1)
            self.counts[index].external_poses += 1
            self._on_external_position(index, (x, y, z))
        elif kind == LOC_EXT_POSE_PACKED:
            need(data, 1 + 13, "packed external pose")
        elif kind not in LOC_IGNORED:
            self._unknown(index)

    # ------------------------------------------------------- supervisor

    def _supervisor(self, index: int, packet: Packet) -> None:
        data = packet.data
        need(data, 1, "supervisor command")
        command = data[0]
        if packet.channel == SUPERVISOR_INFO_CHANNEL and command == SUP_CMD_GET_BITFIELD:
            bits = int(self.firmware.info_bits()[index])
            self._send(index, Port.SUPERVISOR, SUPERVISOR_INFO_CHANNEL, struct.pack("<BH", SUP_RESPONSE | command, bits))
        elif packet.channel == SUPERVISOR_COMMAND_CHANNEL and command == SUP_CMD_ARM:
            need(data, 2, "supervisor arming request")
            success, armed = self._arm(index, bool(data[1]))
            self._send(index, Port.SUPERVISOR, SUPERVISOR_COMMAND_CHANNEL, bytes((SUP_RESPONSE | command, success, armed)))
        elif packet.channel == SUPERVISOR_COMMAND_CHANNEL and command == SUP_CMD_RECOVER:
            self._send(index, Port.SUPERVISOR, SUPERVISOR_COMMAND_CHANNEL, bytes((SUP_RESPONSE | command, 1, 1)))
        elif packet.channel == SUPERVISOR_COMMAND_CHANNEL and command == SUP_CMD_EMERGENCY_STOP:
            self.firmware.emergency_stop(index)
        elif packet.channel == SUPERVISOR_COMMAND_CHANNEL and command == SUP_CMD_EMERGENCY_STOP_WATCHDOG:
            self.firmware.emergency_stop_watchdog(index, self._now_s())
        else:
            self._unknown(index)

    def _console(self, index: int, packet: Packet) -> None:
        self._unknown(index)  # the console only talks

    _ports: ClassVar[dict[int, Callable[..., None]]] = {
        Port.CONSOLE: _console,
        Port.PARAM: _param,
        Port.COMMANDER: _commander_rpyt,
        Port.MEM: _memory,
        Port.LOG: _log,
        Port.LOCALIZATION: _localization,
        Port.COMMANDER_GENERIC: _commander_generic,
        Port.SETPOINT_HL: _high_level,
        Port.SUPERVISOR: _supervisor,
        Port.PLATFORM: _platform,
        Port.LINK: _link,
    }
