"""A fleet of SITL vehicles: real MAVLink 2 over UDP, TCP or a serial pty on 127.0.0.1, on the simulator's physics.

Each vehicle is one vehicle of a shared :class:`~sim.world.SimWorld` with an
autopilot (:mod:`sim.sitl.mavlink.autopilot`) that imitates PX4 or
ArduCopter for any MAVLink client: heartbeat, telemetry streams and
MAV_CMD_SET_MESSAGE_INTERVAL, MAV_CMD_REQUEST_MESSAGE (HOME_POSITION,
AUTOPILOT_VERSION and every streamed message), COMMAND_ACK for every
command, the parameter protocol, STATUSTEXT. Nothing has a task of its own:
the world's telemetry tick runs the timers and the streams, and sockets are
read when the loop finds them readable.

Each vehicle has its own endpoint (PX4 SITL style: ``ports`` gives each a
vehicle port and a GCS port), or all share one (``shared_port``): then
messages are told apart by their target system, as on a radio mesh. With
``transport="tcp"`` each endpoint is a TCP server (ArduPilot SITL style,
:func:`~sim.sitl.mavlink.placement.tcp_ports`), with ``"serial"`` a
pseudo-terminal a client opens as a serial port
(:mod:`sim.sitl.mavlink.stream_transport`); :meth:`SitlFleet.gcs_address`
says where a GCS connects.

A poor radio link, for tests: ``drop_probability`` drops each frame, both
ways, with that probability (per vehicle: :meth:`SitlFleet.set_link_drop`),
drawn from the fleet's seeded ``rng``; ``radio_status=True`` adds a SiK-style
telemetry radio on each vehicle that sends RADIO_STATUS at 1 Hz from system
51, component 68 (its rssi and noise set with :meth:`SitlFleet.set_radio`;
``rxerrors`` counts the uplink frames it lost). ``battery_fraction`` starts
the vehicles with part-used batteries (one number, or one per vehicle).

Usage (inside a running asyncio loop)::

    world = SimWorld(clock, (0, 0, 0), (10, 10, 5), rng=np.random.default_rng(1))
    fleet = SitlFleet(world, Autopilot.PX4, grid_positions(3, ...), ports=px4_ports(3))
    fleet.start()
    ...
    fleet.close()
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping, Sequence
from typing import ClassVar

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.errors import SimConfigError
from sim.modes import VehicleMode
from sim.sitl.mavlink.autopilot import ACCEPTED, DENIED, FleetAutopilot
from sim.sitl.mavlink.modes import BOOT_MODE, MODES, Autopilot
from sim.sitl.mavlink.params import from_wire, to_wire
from sim.sitl.mavlink.state import FleetState
from sim.sitl.mavlink.stats import FleetStats, SequenceTracker, VehicleStats
from sim.sitl.mavlink.stream_transport import (
    Endpoint,
    TcpServerEndpoint,
    check_endpoint_options,
    new_endpoint,
)
from sim.sitl.mavlink.streams import (
    REQUESTABLE,
    STREAMS,
    MessageFactory,
    StreamSchedule,
    landed_states,
    tick_data,
)
from sim.sitl.mavlink.transport import configure_signing
from sim.sitl.sitl_fleet import SitlFleetLifecycle
from sim.sitl.stream_gaps import GapRecorder
from sim.telemetry import TelemetryFrame
from sim.world import FailsafeRecord, SimWorld

log = logging.getLogger(__name__)

AUTOPILOT_COMPONENT = mavlink.MAV_COMP_ID_AUTOPILOT1
RADIO_SYSTEM_ID = 51
"""System id a SiK telemetry radio sends RADIO_STATUS from ('3')."""
RADIO_COMPONENT = mavlink.MAV_COMP_ID_TELEMETRY_RADIO
RADIO_PERIOD_S = 1.0
AUTOPILOT_TICK_HZ = 50.0
"""How often the autopilot's timers run and its streams fall due: the rate a flight controller sends
its fastest default stream at (PX4's 30 Hz LOCAL_POSITION_NED) and checks its failsafes, not every
physics step; a stream requested faster than this is sent at this rate."""
RADIO_RSSI = 200
RADIO_NOISE = 40
PerVehicle = float | Sequence[float]
STATUSTEXT_CHUNK = 50
_STREAM_COMMANDS = {
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
    mavlink.MAV_CMD_GET_MESSAGE_INTERVAL,
    mavlink.MAV_CMD_REQUEST_MESSAGE,
    mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
}


class _EndpointWriter:
    """The file a vehicle's MAVLink encoder writes to: its endpoint, unless its link is cut."""

    def __init__(self, fleet: SitlFleet, index: int) -> None:
        self._fleet = fleet
        self._index = index

    def write(self, frame: bytes) -> None:
        fleet = self._fleet
        if fleet.downlink_paused[self._index] or fleet._drops(self._index, fleet.drop_downlink):
            return
        fleet.endpoint_of(self._index).send(frame)


class SitlFleet(SitlFleetLifecycle[Endpoint]):
    """SITL vehicles speaking MAVLink 2 over UDP, TCP or a pseudo-terminal on 127.0.0.1.

    Args:
        world: the physics; the vehicles are added to it (ids ``vehicle_ids``).
        autopilot: PX4 or ArduPilot, for every vehicle of the fleet.
        positions_m: spawn positions, world ENU, one row per vehicle.
        ports: (vehicle port, GCS port or ``None``) per vehicle; port 0 lets
            the system pick one. Default: picked ports, no GCS port (the
            vehicle answers whoever talks to it first). Over TCP the vehicle
            port is the one it listens on and there is no GCS port; a serial
            pty has no ports.
        first_system_id: MAVLink system id of the first vehicle (then +1 each).
        signing_key: 32-byte MAVLink 2 signing key; unsigned input is then rejected.
        origin: ``"world"``: every vehicle's local NED origin is the world
            origin (a shared motion-capture frame); ``"spawn"``: each
            vehicle's origin is where it starts (an EKF started on the ground).
        params: parameter overrides, by name, for every vehicle.
        shared_port: one endpoint (the first of ``ports``) for every vehicle.
        id_prefix: world ids are ``f"{id_prefix}{system_id}"``.
        tick_rate_hz: rate of timers and streams (default: :data:`AUTOPILOT_TICK_HZ`, or the
            physics rate when that is lower). Streams keep their own rates up to this one.
        transport: ``"udp"`` (default), ``"tcp"`` (a TCP server per endpoint,
            one client at a time) or ``"serial"`` (a pseudo-terminal per endpoint).
        drop_probability: chance each frame is lost, both ways (0: none).
        rng: the generator of the drops (default: seeded with 0).
        radio_status: each vehicle has a telemetry radio sending RADIO_STATUS.
        battery_fraction: starting charge, 0..1 (default full).
    """

    def __init__(
        self,
        world: SimWorld,
        autopilot: Autopilot,
        positions_m: np.ndarray,
        *,
        ports: Sequence[tuple[int, int | None]] | None = None,
        first_system_id: int = 1,
        signing_key: bytes | None = None,
        origin: str = "world",
        params: Mapping[str, float] | None = None,
        shared_port: bool = False,
        id_prefix: str = "mav",
        tick_rate_hz: float | None = None,
        transport: str = "udp",
        drop_probability: PerVehicle = 0.0,
        rng: np.random.Generator | None = None,
        radio_status: bool = False,
        battery_fraction: PerVehicle | None = None,
    ) -> None:
        positions = np.asarray(positions_m, dtype=float).reshape(-1, 3)
        count = len(positions)
        if count < 1:
            raise SimConfigError("a SITL fleet needs at least one vehicle")
        if not 1 <= first_system_id <= 255 - count + 1:
            raise SimConfigError(f"system ids {first_system_id}..{first_system_id + count - 1} must lie in 1..255")
        if origin not in ("world", "spawn"):
            raise SimConfigError(f"origin must be 'world' or 'spawn', got {origin!r}")
        if signing_key is not None and len(signing_key) != 32:
            raise SimConfigError(f"signing_key must be 32 bytes, got {len(signing_key)}")
        ports = list(ports) if ports is not None else [(0, None)] * count
        if len(ports) != count:
            raise SimConfigError(f"{len(ports)} port pairs for {count} vehicles")
        check_endpoint_options(transport, ports)
        drops = _per_vehicle(drop_probability, count, "drop_probability")
        charges = _per_vehicle(1.0 if battery_fraction is None else battery_fraction, count, "battery_fraction")
        self.world = world
        self.autopilot = Autopilot(autopilot)
        self.count = count
        self.system_ids = np.arange(first_system_id, first_system_id + count)
        self.vehicle_ids = tuple(f"{id_prefix}{system_id}" for system_id in self.system_ids)
        self.world_indices = np.array(
            [world.add_vehicle(vehicle_id, position) for vehicle_id, position in zip(self.vehicle_ids, positions, strict=False)]
        )
        for world_index, charge in zip(self.world_indices.tolist(), charges.tolist(), strict=False):
            world.set_battery_fraction(world_index, charge)
        origins = world.positions_m[self.world_indices] if origin == "spawn" else np.zeros((count, 3))
        self.state = FleetState(self.autopilot, count, self.system_ids, origins, MODES[self.autopilot][BOOT_MODE[self.autopilot]])
        self.state.home_enu_m = world.positions_m[self.world_indices].copy()
        for name, value in (params or {}).items():
            self._set_param_everywhere(name, float(value))
        self.autopilot_logic = FleetAutopilot(world, self.state, self.world_indices, self.say, self._send_home)
        self._clock = world.clock
        self._boot_s = self._clock.now_s()
        self.schedule = StreamSchedule(self.autopilot, count, self._boot_s)
        self.messages = MessageFactory(self.autopilot, world.battery_params.cell_count)
        self.uplink_paused = np.zeros(count, dtype=bool)
        self.downlink_paused = np.zeros(count, dtype=bool)
        self.drop_downlink = drops.copy()
        self.drop_uplink = drops.copy()
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self.dropped_downlink = np.zeros(count, dtype=np.int64)
        self.dropped_uplink = np.zeros(count, dtype=np.int64)
        self.radio_status = bool(radio_status)
        self.radio_rssi = np.full((count, 2), RADIO_RSSI, dtype=int)  # local (vehicle) end, remote (GCS) end
        self.radio_noise = np.full((count, 2), RADIO_NOISE, dtype=int)
        self._signing_key = signing_key
        self.transport = transport
        self._endpoints: list[Endpoint]
        if shared_port:
            self._endpoints = [new_endpoint(transport, ports[0][0], ports[0][1], self._on_shared_message, signing_key)]
            self._endpoint_of = [0] * count
        else:
            self._endpoints = [
                new_endpoint(transport, local, remote, self._vehicle_handler(index), signing_key)
                for index, (local, remote) in enumerate(ports)
            ]
            self._endpoint_of = list(range(count))
        self._senders = []
        for index, system_id in enumerate(self.system_ids):
            sender = mavlink.MAVLink(_EndpointWriter(self, index), srcSystem=int(system_id), srcComponent=AUTOPILOT_COMPONENT)
            configure_signing(sender, signing_key, link_id=index % 256)
            self._senders.append(sender)
        self._radios = []
        if self.radio_status:
            for index in range(count):
                radio = mavlink.MAVLink(_EndpointWriter(self, index), srcSystem=RADIO_SYSTEM_ID, srcComponent=RADIO_COMPONENT)
                configure_signing(radio, signing_key, link_id=index % 256)
                self._radios.append(radio)
        self._sequences = [SequenceTracker() for _ in self._endpoints]
        self._gaps = [GapRecorder() for _ in range(count)]
        self._vehicle_counts = [
            VehicleStats(vehicle_id, int(system_id), 0) for vehicle_id, system_id in zip(self.vehicle_ids, self.system_ids, strict=False)
        ]
        self._statustext_id = 0
        self._tick_rate_hz = tick_rate_hz or min(AUTOPILOT_TICK_HZ, world.physics_rate_hz)
        self._next_radio_s = self._boot_s

    # ----------------------------------------------------------- lifecycle

    def _open_failed(self, error: OSError) -> str:
        if self.transport == "serial":
            return f"cannot open a pseudo-terminal for the SITL: {error}"
        return super()._open_failed(error)

    # ------------------------------------------------------------- queries

    @property
    def ports(self) -> list[int]:
        """The bound (UDP) or listening (TCP) vehicle port of each vehicle; 0 for a serial pty."""
        return [self._endpoints[endpoint].port for endpoint in self._endpoint_of]

    def endpoint_of(self, index: int) -> Endpoint:
        return self._endpoints[self._endpoint_of[index]]

    def gcs_address(self, index: int) -> str:
        """Where a GCS connects to vehicle ``index``: ``udpout:127.0.0.1:<port>`` (UDP, the GCS
        talks first), ``tcp:127.0.0.1:<port>`` or the pty's device path (``/dev/pts/N``)."""
        return self.endpoint_of(index).gcs_address

    def drop_clients(self, index: int) -> None:
        """Hang up on the GCS connected to vehicle ``index``'s TCP server; the server keeps
        listening, so a GCS can connect again at once."""
        endpoint = self.endpoint_of(index)
        if not isinstance(endpoint, TcpServerEndpoint):
            raise SimConfigError(f"vehicle {index} speaks {self.transport}: only a TCP server has clients to drop")
        endpoint.drop_client()

    @property
    def collision_count(self) -> int:
        return self.world.collision_count

    def mode_name(self, index: int) -> str:
        return self.state.modes[index].name

    def armed(self, index: int) -> bool:
        return bool(self.state.armed[index])

    def position_m(self, index: int) -> np.ndarray:
        """True world position of a vehicle."""
        return self.world.position_m(int(self.world_indices[index]))

    def param(self, index: int, name: str) -> float:
        return float(self.state.params[index, self.state.param_column[name]])

    def set_param(self, index: int, name: str, value: float) -> None:
        column = self._column(name)
        self.state.params[index, column] = float(value)

    def _column(self, name: str) -> int:
        try:
            return self.state.param_column[name]
        except KeyError:
            raise SimConfigError(
                f"{self.autopilot.value} SITL has no parameter {name!r}; it has {', '.join(self.state.param_column)}"
            ) from None

    def _set_param_everywhere(self, name: str, value: float) -> None:
        self.state.params[:, self._column(name)] = value

    def pause_link(self, index: int, *, uplink: bool = True, downlink: bool = True) -> None:
        """Cut vehicle ``index``'s radio: ``uplink`` (GCS to vehicle), ``downlink`` (vehicle to
        GCS) or both. The vehicle flies on, alone."""
        self.uplink_paused[index] |= uplink
        self.downlink_paused[index] |= downlink

    def resume_link(self, index: int) -> None:
        self.uplink_paused[index] = False
        self.downlink_paused[index] = False

    def set_link_drop(self, index: int, downlink: float, uplink: float | None = None) -> None:
        """Drop vehicle ``index``'s frames with probability ``downlink`` (vehicle to GCS) and
        ``uplink`` (GCS to vehicle; default the same)."""
        down = _probability(downlink, "downlink")
        up = down if uplink is None else _probability(uplink, "uplink")
        self.drop_downlink[index] = down
        self.drop_uplink[index] = up

    def set_radio(
        self, index: int, rssi: int, noise: int = RADIO_NOISE, remote_rssi: int | None = None, remote_noise: int | None = None
    ) -> None:
        """The signal (SiK units, 0..254) vehicle ``index``'s radio reports in RADIO_STATUS."""
        values = (rssi, noise, rssi if remote_rssi is None else remote_rssi, noise if remote_noise is None else remote_noise)
        for value in values:
            if not (isinstance(value, (int, np.integer)) and 0 <= value <= 254):
                raise SimConfigError(f"radio rssi and noise must be whole numbers within 0..254, got {value!r}")
        self.radio_rssi[index] = (values[0], values[2])
        self.radio_noise[index] = (values[1], values[3])

    def _drops(self, index: int, probabilities: np.ndarray) -> bool:
        """Whether the radio loses this frame of vehicle ``index`` (counted)."""
        probability = probabilities[index]
        if probability <= 0.0 or self._rng.random() >= probability:
            return False
        if probabilities is self.drop_downlink:
            self.dropped_downlink[index] += 1
        else:
            self.dropped_uplink[index] += 1
        return True

    def stats(self) -> FleetStats:
        vehicles = []
        for index, counts in enumerate(self._vehicle_counts):
            endpoint = self.endpoint_of(index)
            gaps = self._gaps[index]
            counts.port = endpoint.port if self._started else counts.port
            counts.setpoints = gaps.count
            counts.setpoint_max_gap_s = gaps.max_gap_s
            counts.setpoint_p99_gap_s = gaps.percentile_gap_s(99.0)
            counts.messages_lost = self._sequences[self._endpoint_of[index]].lost
            counts.malformed = endpoint.stats.malformed
            counts.bad_signature = endpoint.stats.bad_signature
            counts.truncated = endpoint.stats.truncated
            counts.vision_poses = int(self.state.vision_count[index])
            counts.dropped_downlink = int(self.dropped_downlink[index])
            counts.dropped_uplink = int(self.dropped_uplink[index])
            vehicles.append(VehicleStats(**vars(counts)))
        return FleetStats(self.autopilot.value, self.collision_count, vehicles)

    # ------------------------------------------------------------- sending

    def send(self, index: int, message) -> None:
        self._senders[index].send(message)

    def say(self, index: int, severity: int, text: str) -> None:
        """STATUSTEXT from vehicle ``index`` (chunked beyond 50 characters, MAVLink 2 style)."""
        data = text.encode("utf-8", "replace")
        if len(data) <= STATUSTEXT_CHUNK:
            self.send(index, mavlink.MAVLink_statustext_message(severity, data, 0, 0))
            return
        self._statustext_id = self._statustext_id % 65535 + 1
        chunks = [data[start : start + STATUSTEXT_CHUNK] for start in range(0, len(data), STATUSTEXT_CHUNK)]
        for sequence, chunk in enumerate(chunks):
            self.send(index, mavlink.MAVLink_statustext_message(severity, chunk, self._statustext_id, sequence))

    def _send_home(self, index: int) -> None:
        self._send_built(index, mavlink.MAVLINK_MSG_ID_HOME_POSITION)

    def _send_built(self, index: int, message_id: int) -> bool:
        message = self.messages.build(message_id, self.state, index, self._tick_data(self._clock.now_s()))
        if message is None:
            return False
        self.send(index, message)
        return True

    def _tick_data(self, now_s: float):
        world = self.world
        rows = self.world_indices
        autopilot = self.autopilot_logic
        state = self.state
        world_modes = world.modes[rows].astype(int)
        velocities = world.velocities_mps[rows]
        landed = landed_states(
            state.armed,
            autopilot.landed,
            state.behaviour,
            world_modes == int(VehicleMode.TAKING_OFF),
            world_modes == int(VehicleMode.LANDING),
        )
        return tick_data(
            now_s,
            self._boot_s,
            world.measured_positions()[rows],
            velocities,
            state,
            world.battery_fraction[rows],
            world.battery_voltage_v[rows],
            landed,
            autopilot.estimate_valid(now_s),
        )

    # ---------------------------------------------------------------- tick

    def _tick(self, frame: TelemetryFrame) -> None:
        now_s = frame.time_s
        self.autopilot_logic.tick(now_s)
        if self._radios and now_s >= self._next_radio_s:
            self._next_radio_s = max(self._next_radio_s + RADIO_PERIOD_S, now_s)
            self._send_radio_status()
        rows, columns = self.schedule.due(now_s, ~self.downlink_paused)
        if not rows.size:
            return
        tick = self._tick_data(now_s)
        for index, column in zip(rows.tolist(), columns.tolist(), strict=False):
            message = self.messages.build(STREAMS[column].message_id, self.state, index, tick)
            if message is not None:
                self.send(index, message)

    def _send_radio_status(self) -> None:
        for index, radio in enumerate(self._radios):
            local_rssi, remote_rssi = self.radio_rssi[index].tolist()
            local_noise, remote_noise = self.radio_noise[index].tolist()
            rxerrors = int(self.dropped_uplink[index]) & 0xFFFF
            radio.send(mavlink.MAVLink_radio_status_message(local_rssi, remote_rssi, 100, local_noise, remote_noise, rxerrors, 0))

    def _on_world_failsafe(self, record: FailsafeRecord) -> None:
        if record.vehicle_id in self.vehicle_ids:
            index = self.vehicle_ids.index(record.vehicle_id)
            self.say(index, mavlink.MAV_SEVERITY_CRITICAL, f"{record.reason}: {record.action}")

    # ------------------------------------------------------------ receiving

    def _vehicle_handler(self, index: int):
        def handle(message) -> None:
            if self._drops(index, self.drop_uplink):
                return
            self._track(self._endpoint_of[index], message)
            self._handle(index, message)

        return handle

    def _on_shared_message(self, message) -> None:
        if self._drops(0, self.drop_uplink):
            return
        self._track(0, message)
        target = getattr(message, "target_system", None)
        for index, system_id in enumerate(self.system_ids.tolist()):
            if target is None or target in (0, system_id):
                self._handle(index, message)

    def _track(self, endpoint: int, message) -> None:
        if message.get_msgId() < 0:
            return
        header = message.get_header()
        self._sequences[endpoint].observe(header.srcSystem, header.srcComponent, header.seq)

    def _handle(self, index: int, message) -> None:
        counts = self._vehicle_counts[index]
        if self.uplink_paused[index]:
            return
        system_id = int(self.system_ids[index])
        target_system = getattr(message, "target_system", None)
        target_component = getattr(message, "target_component", None)
        if (target_system is not None and target_system not in (0, system_id)) or (
            target_component is not None and target_component not in (0, AUTOPILOT_COMPONENT)
        ):
            counts.not_for_this_vehicle += 1
            return
        now_s = self._clock.now_s()
        kind = message.get_type()
        handler = self._handlers.get(kind)
        if handler is None:
            return
        counts.messages_handled += 1
        handler(self, index, message, now_s)

    def _on_heartbeat(self, index: int, message, now_s: float) -> None:
        if message.type == mavlink.MAV_TYPE_GCS:
            self.state.last_gcs_heartbeat_s[index] = now_s

    def _on_command_long(self, index: int, message, now_s: float) -> None:
        params = (message.param1, message.param2, message.param3, message.param4, message.param5, message.param6, message.param7)
        self._command(index, message, message.command, params, now_s)

    def _on_command_int(self, index: int, message, now_s: float) -> None:
        params = (message.param1, message.param2, message.param3, message.param4, float(message.x), float(message.y), message.z)
        self._command(index, message, message.command, params, now_s)

    def _command(self, index: int, message, command: int, params: tuple[float, ...], now_s: float) -> None:
        self._vehicle_counts[index].commands += 1
        follow_up = None
        if command in _STREAM_COMMANDS:
            result, follow_up = self._stream_command(index, command, params, now_s)
        else:
            result = self.autopilot_logic.command(index, command, params, now_s)
        self.send(index, mavlink.MAVLink_command_ack_message(command, result, 0, 0, message.get_srcSystem(), message.get_srcComponent()))
        if follow_up is not None:
            follow_up()

    def _stream_command(self, index: int, command: int, params: tuple[float, ...], now_s: float):
        message_id = params[0]
        if not math.isfinite(message_id):
            return DENIED, None
        message_id = int(message_id)
        if command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            ok = self.schedule.set_interval(index, message_id, params[1], now_s)
            return (ACCEPTED if ok else DENIED), None
        if command == mavlink.MAV_CMD_GET_MESSAGE_INTERVAL:
            interval_us = self.schedule.interval_us(index, message_id)
            if interval_us is None:
                return DENIED, None
            return ACCEPTED, lambda: self.send(index, mavlink.MAVLink_message_interval_message(message_id, interval_us))
        if command == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            message_id = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
        if message_id not in REQUESTABLE:
            return DENIED, None
        return ACCEPTED, lambda: self._send_built(index, message_id)

    def _on_set_mode(self, index: int, message, now_s: float) -> None:
        self.autopilot_logic.set_mode_message(index, message.base_mode, message.custom_mode, now_s)

    def _on_setpoint(self, index: int, message, now_s: float) -> None:
        self._gaps[index].arrived(now_s)
        self.autopilot_logic.setpoint(
            index,
            message.coordinate_frame,
            message.type_mask,
            np.array([message.x, message.y, message.z]),
            np.array([message.vx, message.vy, message.vz]),
            now_s,
        )

    def _on_vision(self, index: int, message, now_s: float) -> None:
        if len(self._endpoints) == 1 and self.count > 1:
            return  # no target field: on a shared link a pose cannot be told apart
        self.autopilot_logic.vision(index, np.array([message.x, message.y, message.z]), now_s)

    def _on_param_request_list(self, index: int, message, now_s: float) -> None:
        for param_index in range(len(self.state.specs)):
            self._send_param(index, param_index)

    def _on_param_request_read(self, index: int, message, now_s: float) -> None:
        if message.param_index >= 0:
            if message.param_index < len(self.state.specs):
                self._send_param(index, message.param_index)
            return
        name = _param_name(message.param_id)
        if name in self.state.param_column:
            self._send_param(index, self.state.param_column[name])

    def _on_param_set(self, index: int, message, now_s: float) -> None:
        name = _param_name(message.param_id)
        column = self.state.param_column.get(name)
        if column is None:
            return
        spec = self.state.specs[column]
        value = from_wire(self.autopilot, spec, message.param_value)
        if spec.accepts(value):
            self.state.params[index, column] = value
        else:
            self.say(index, mavlink.MAV_SEVERITY_WARNING, f"{name}: {value:g} out of range {spec.minimum:g}..{spec.maximum:g}")
        self._send_param(index, column)

    def _send_param(self, index: int, column: int) -> None:
        spec = self.state.specs[column]
        value = to_wire(self.autopilot, spec, float(self.state.params[index, column]))
        self.send(
            index, mavlink.MAVLink_param_value_message(spec.name.encode("ascii"), value, spec.param_type, len(self.state.specs), column)
        )

    _handlers: ClassVar[dict[str, Callable[..., None]]] = {
        "HEARTBEAT": _on_heartbeat,
        "COMMAND_LONG": _on_command_long,
        "COMMAND_INT": _on_command_int,
        "SET_MODE": _on_set_mode,
        "SET_POSITION_TARGET_LOCAL_NED": _on_setpoint,
        "VISION_POSITION_ESTIMATE": _on_vision,
        "ATT_POS_MOCAP": _on_vision,
        "PARAM_REQUEST_LIST": _on_param_request_list,
        "PARAM_REQUEST_READ": _on_param_request_read,
        "PARAM_SET": _on_param_set,
    }


def _param_name(raw: object) -> str:
    if isinstance(raw, bytes):
        return raw.split(b"\0", 1)[0].decode("ascii", "replace")
    return str(raw).split("\0", 1)[0]


def _probability(value: object, name: str) -> float:
    try:
        probability = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise SimConfigError(f"{name} drop probability must be a number within 0..1, got {value!r}") from None
    if not 0.0 <= probability <= 1.0:
        raise SimConfigError(f"{name} drop probability must be within 0..1, got {value!r}")
    return probability


def _per_vehicle(value: PerVehicle, count: int, name: str) -> np.ndarray:
    """One number for every vehicle, or one per vehicle, each within 0..1."""
    try:
        values = np.broadcast_to(np.asarray(value, dtype=float), (count,)).copy()
    except (TypeError, ValueError):
        raise SimConfigError(f"{name} must be a number or one number per vehicle ({count}), got {value!r}") from None
    bad = ~((values >= 0.0) & (values <= 1.0))
    if bad.any():
        raise SimConfigError(f"{name} must be within 0..1, got {float(values[bad][0]):g} (vehicle {int(np.flatnonzero(bad)[0])})")
    return values
