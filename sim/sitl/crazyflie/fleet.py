"""A fleet of SITL Crazyflies: real CRTP over UDP on 127.0.0.1, on the simulator's physics.

Each vehicle of the shared :class:`~sim.world.SimWorld` gets the firmware of
:mod:`sim.sitl.crazyflie.firmware` and one UDP port (19850 + i by default,
the ports cflib's UDP scan probes), and answers cflib as a Crazyflie does:
its whole connection sequence (protocol version, log TOC, memories,
parameter TOC and values, cached TOCs by CRC), log blocks at their periods,
parameter writes, setpoints, the high-level commander, localization,
emergency stops and console text. Its firmware build is a
:class:`~sim.sitl.crazyflie.profiles.FirmwareProfile` (default: the current
release, CRTP protocol 12, arming on the supervisor port); its position
estimate follows :mod:`sim.sitl.crazyflie.estimator` (truth, or drifting
without external poses); ``pm.vbat`` and ``pm.batteryLevel`` follow the
world's battery (a 1S LiPo that drains with the motors' load, from
``battery_fraction``); ``downlink_loss`` drops that fraction of the log
packets the vehicle sends (seeded), so a client sees packet loss as gaps in
the log blocks' timestamps. Nothing has a task of its own: the
world's telemetry tick runs the firmware and the log blocks, and sockets are
read when the loop finds them readable.

Usage (inside a running asyncio loop)::

    world = SimWorld(clock, (0, 0, 0), (4, 4, 2.5), rng=np.random.default_rng(1))
    fleet = CrazyflieSitlFleet(world, grid_positions(3, world.arena_min_m, world.arena_max_m, 0.6))
    fleet.start()
    ...  # cflib connects to fleet.uri(i), e.g. udp://127.0.0.1:19850
    fleet.close()
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence

import numpy as np

from sim.errors import SimConfigError
from sim.ports import LOOPBACK
from sim.sitl.crazyflie import params as param_table
from sim.sitl.crazyflie.crtp import Packet, Port, console_packets
from sim.sitl.crazyflie.estimator import FleetEstimator
from sim.sitl.crazyflie.firmware import FleetFirmware, Source, SupervisorState
from sim.sitl.crazyflie.log_blocks import DATA_CHANNEL, LogBlocks
from sim.sitl.crazyflie.log_toc import log_values
from sim.sitl.crazyflie.profiles import CURRENT, FirmwareProfile
from sim.sitl.crazyflie.services import CrtpServices
from sim.sitl.crazyflie.stats import CrazyflieFleetStats, CrazyflieStats
from sim.sitl.crazyflie.udp import CrtpEndpoint
from sim.sitl.sitl_fleet import SitlFleetLifecycle
from sim.sitl.stream_gaps import GapRecorder
from sim.sitl.udp_socket import Address
from sim.telemetry import TelemetryFrame
from sim.world import FailsafeRecord, SimWorld

log = logging.getLogger(__name__)

CRAZYFLIE_BASE_PORT = 19850
"""cflib's UDP scan probes 19850..19859."""


def crazyflie_ports(count: int, base_port: int = CRAZYFLIE_BASE_PORT) -> list[int]:
    """The UDP port of each vehicle: ``base_port + i``."""
    if count < 1:
        raise SimConfigError(f"count must be at least 1, got {count}")
    if base_port < 1024 or base_port + count - 1 > 65535:
        raise SimConfigError(f"ports {base_port}..{base_port + count - 1} must lie within 1024..65535")
    return [base_port + index for index in range(count)]


class CrazyflieSitlFleet(SitlFleetLifecycle[CrtpEndpoint]):
    """SITL Crazyflies speaking CRTP over UDP on 127.0.0.1.

    Args:
        world: the physics; the vehicles are added to it as ``f"{id_prefix}{i + 1}"``.
        positions_m: spawn positions, world ENU, one row per vehicle.
        ports: one UDP port per vehicle (0: the system picks); default 19850 + i.
        firmware: the firmware build imitated (default: the current release).
        require_arming: motors need an arming request (firmware built with
            ``CONFIG_MOTORS_REQUIRE_ARMING``); ``False`` auto-arms; ``None``:
            as the firmware profile says.
        protocol_version: the CRTP protocol version reported; ``None``: the profile's.
        external_positioning: the estimate needs external poses and drifts
            without them (:mod:`~sim.sitl.crazyflie.estimator`), whatever estimator is selected.
        battery_fraction: the charge every vehicle starts with (default: full).
        downlink_loss: fraction of log packets lost on the way to the client (0..0.9).
        seed: seeds the estimators' drift and the packet loss.
        params: parameter values at boot, by full name, for every vehicle.
        tick_rate_hz: rate of the firmware step and the log blocks (default:
            the physics rate; the firmware's supervisor runs at 100 Hz).
    """

    def __init__(
        self,
        world: SimWorld,
        positions_m: np.ndarray,
        *,
        ports: Sequence[int] | None = None,
        firmware: FirmwareProfile = CURRENT,
        require_arming: bool | None = None,
        protocol_version: int | None = None,
        params: Mapping[str, float] | None = None,
        id_prefix: str = "cf",
        tick_rate_hz: float | None = None,
        external_positioning: bool = False,
        battery_fraction: float | None = None,
        downlink_loss: float = 0.0,
        seed: int = 0,
    ) -> None:
        positions = np.asarray(positions_m, dtype=float).reshape(-1, 3)
        count = len(positions)
        if count < 1:
            raise SimConfigError("a SITL fleet needs at least one vehicle")
        ports = list(ports) if ports is not None else crazyflie_ports(count)
        if len(ports) != count:
            raise SimConfigError(f"{len(ports)} ports for {count} vehicles")
        require_arming = firmware.require_arming if require_arming is None else bool(require_arming)
        protocol_version = firmware.protocol_version if protocol_version is None else protocol_version
        if not 1 <= int(protocol_version) <= 255:
            raise SimConfigError(f"protocol_version must be within 1..255, got {protocol_version!r}")
        if not 0.0 <= float(downlink_loss) <= 0.9:
            raise SimConfigError(f"downlink_loss must be within 0..0.9, got {downlink_loss!r}")
        self.world = world
        self.count = count
        self.vehicle_ids = tuple(f"{id_prefix}{index + 1}" for index in range(count))
        self.world_indices = np.array(
            [world.add_vehicle(vehicle_id, position) for vehicle_id, position in zip(self.vehicle_ids, positions, strict=False)]
        )
        self.protocol_version = int(protocol_version)
        self.firmware_release = firmware.release
        self.device_type = (
            firmware.device_type
            if require_arming == firmware.require_arming
            else ("Crazyflie 2.1 Brushless" if require_arming else "Crazyflie 2.1")
        )
        if battery_fraction is not None:
            for row in self.world_indices.tolist():
                world.set_battery_fraction(row, battery_fraction)
        estimator_rng, self._loss_rng = np.random.default_rng(seed).spawn(2)
        self.estimator = FleetEstimator(count, estimator_rng, external_positioning=external_positioning)
        self.downlink_loss = float(downlink_loss)
        self.log_packets_lost = np.zeros(count, dtype=np.int64)
        self._clock = world.clock
        self._boot_s = self._clock.now_s()
        self.param_values = param_table.initial_values(count, dict(params or {}))
        self.firmware = FleetFirmware(world, self.world_indices, self.say, require_arming=require_arming)
        kalman_at_boot = self.param_values[:, param_table.column_of("stabilizer.estimator")] == 2
        for index in np.flatnonzero(kalman_at_boot).tolist():
            self.estimator.select_kalman(index, True)
        self.log_blocks = [LogBlocks() for _ in range(count)]
        self._endpoints = [CrtpEndpoint(port, self._packet_handler(index)) for index, port in enumerate(ports)]
        self._requesters: list[Address | None] = [None] * count
        self._gaps = [GapRecorder() for _ in range(count)]
        self.services = CrtpServices(
            self.firmware,
            self.param_values,
            self.log_blocks,
            self._send_reply,
            self._clock.now_s,
            protocol_version=self.protocol_version,
            device_type=self.device_type,
            release=self.firmware_release,
            on_setpoint=self._setpoint_arrived,
            on_param_written=self._param_written,
            on_external_position=self._external_position,
        )
        self._tick_rate_hz = tick_rate_hz or world.physics_rate_hz
        self.console_log: list[list[str]] = [[] for _ in range(count)]

    # ----------------------------------------------------------- lifecycle

    def _open_failed(self, error: OSError) -> str:
        return f"cannot bind the SITL Crazyflie ports on {LOOPBACK}: {error}"

    # ------------------------------------------------------------- queries

    @property
    def ports(self) -> list[int]:
        return [endpoint.port for endpoint in self._endpoints]

    def uri(self, index: int) -> str:
        """cflib's URI of vehicle ``index``: ``udp://127.0.0.1:<port>``."""
        return f"udp://{LOOPBACK}:{self._endpoints[index].port}"

    @property
    def collision_count(self) -> int:
        return self.world.collision_count

    def position_m(self, index: int) -> np.ndarray:
        """True world position of a vehicle."""
        return self.world.position_m(int(self.world_indices[index]))

    def supervisor_state(self, index: int) -> SupervisorState:
        return self.firmware.state_of(index)

    def armed(self, index: int) -> bool:
        return bool(self.firmware.armed[index])

    def param(self, index: int, name: str) -> float:
        return float(self.param_values[index, param_table.column_of(name)])

    def pause_link(self, index: int, *, uplink: bool = True, downlink: bool = True) -> None:
        """Cut vehicle ``index``'s radio: ``uplink`` (client to vehicle), ``downlink`` or both.
        The vehicle flies on alone, and its firmware's watchdogs act."""
        endpoint = self._endpoints[index]
        endpoint.uplink_paused |= uplink
        endpoint.downlink_paused |= downlink

    def resume_link(self, index: int) -> None:
        endpoint = self._endpoints[index]
        endpoint.uplink_paused = endpoint.downlink_paused = False

    def reboot(self, index: int) -> None:
        """Power-cycle a vehicle on the floor: unlocked, disarmed, no log blocks, boot parameters."""
        self.firmware.reboot(index)
        self.log_blocks[index].blocks.clear()
        self.param_values[index] = param_table.initial_values(1)[0]
        self.estimator.select_kalman(index, False)
        self.say(index, f"SYS: {self.device_type} is up and running!\n")

    def stats(self) -> CrazyflieFleetStats:
        vehicles = []
        for index, vehicle_id in enumerate(self.vehicle_ids):
            endpoint = self._endpoints[index]
            link = endpoint.stats
            counts = self.services.counts[index]
            gaps = self._gaps[index]
            vehicles.append(
                CrazyflieStats(
                    vehicle_id=vehicle_id,
                    port=endpoint.port if endpoint.is_open else 0,
                    datagrams=link.datagrams,
                    packets=link.packets,
                    malformed=link.malformed,
                    unknown_port=counts.unknown_port,
                    unknown_command=counts.unknown_command,
                    dropped_paused=link.dropped_paused,
                    foreign_sender=link.foreign_sender,
                    handler_errors=link.handler_errors,
                    sent=link.sent,
                    setpoints=gaps.count,
                    setpoint_max_gap_s=gaps.max_gap_s,
                    setpoint_p99_gap_s=gaps.percentile_gap_s(99.0),
                    high_level_commands=int(self.firmware.high_level_commands[index]),
                    refused_commands=int(self.firmware.refused_commands[index]),
                    arming_requests=counts.arming_requests,
                    external_poses=int(self.firmware.external_poses[index]),
                    log_packets=self.log_blocks[index].sent,
                    log_packets_lost=int(self.log_packets_lost[index]),
                    supervisor_state=self.firmware.state_of(index).name.lower(),
                    lock_reason=self.firmware.lock_reasons[index],
                )
            )
        return CrazyflieFleetStats(self.firmware_release, self.protocol_version, self.collision_count, vehicles)

    # ------------------------------------------------------------- sending

    def say(self, index: int, text: str) -> None:
        """Console text from vehicle ``index`` (port 0), as the firmware's ``DEBUG_PRINT``."""
        self.console_log[index].append(text)
        log.info("%s console: %s", self.vehicle_ids[index], text.rstrip())
        for packet in console_packets(text):
            self._endpoints[index].send(packet)

    def inject(self, index: int, packet: Packet) -> None:
        """Fault injection: send ``packet`` to vehicle ``index``'s client as if the vehicle had."""
        self._endpoints[index].send(packet)

    def log_block_ids(self, index: int) -> list[int]:
        """The ids of vehicle ``index``'s log blocks, in the order they were created."""
        return list(self.log_blocks[index].blocks)

    def _send_reply(self, index: int, packet: Packet) -> None:
        self._endpoints[index].send(packet, self._requesters[index])

    # ------------------------------------------------------------ receiving

    def _packet_handler(self, index: int):
        def handle(packet: Packet, sender: Address) -> None:
            self._requesters[index] = sender
            self.services.handle(index, packet)

        return handle

    def _setpoint_arrived(self, index: int, now_s: float) -> None:
        streaming = self.firmware.source[index] == Source.LOW_LEVEL
        self._gaps[index].arrived(now_s, continuing=bool(streaming))

    def _param_written(self, index: int, name: str, value: float) -> None:
        if name == "stabilizer.stop" and value:
            self.firmware.emergency_stop(index, "Emergency stop (stabilizer.stop)")
        elif name == "kalman.resetEstimation" and value:
            self.param_values[index, param_table.column_of(name)] = 0.0  # the estimator resets and clears it
            initial = self.param_values[index, [param_table.column_of(f"kalman.initial{axis}") for axis in "XYZ"]]
            self.estimator.reset(index, self.position_m(index), initial)
        elif name == "stabilizer.estimator":
            self.estimator.select_kalman(index, int(value) == 2)
        elif name == "supervisor.infdmp" and value:
            self.param_values[index, param_table.column_of(name)] = 0.0
            firmware = self.firmware
            self.say(
                index,
                f"SUP: Supervisor info ---\nSUP: State: {firmware.state_of(index).name.lower()}\nSUP: Armed: {int(firmware.armed[index])}\n",
            )

    def _external_position(self, index: int, position_m: tuple[float, float, float]) -> None:
        """An ``extpos`` / ``extpose`` packet: stored for ``locSrv`` and fused into the estimate."""
        self.firmware.external_position(index, position_m)
        if all(np.isfinite(position_m)):
            std_dev_m = self.param_values[index, param_table.column_of("locSrv.extPosStdDev")]
            self.estimator.fuse(index, self.position_m(index), np.asarray(position_m, dtype=float), float(std_dev_m))

    def estimate_m(self, index: int) -> np.ndarray:
        """Vehicle ``index``'s position estimate (what ``stateEstimate.x/y/z`` report, less the pose noise)."""
        return self.position_m(index) + self.estimator.offset_m[index]

    # ---------------------------------------------------------------- tick

    def _tick(self, frame: TelemetryFrame) -> None:
        now_s = frame.time_s
        self.firmware.tick(now_s)
        self.estimator.predict(now_s)
        if not any(blocks.has_running for blocks in self.log_blocks):
            return
        rows = self.world_indices
        values = log_values(
            self.estimator.positions_m(frame.positions_m[rows]),
            self.estimator.velocities_mps(frame.velocities_mps[rows]),
            frame.battery_voltage_v[rows],
            frame.battery_fraction[rows],
            frame.battery_fraction[rows] <= self.world.battery_params.low_fraction,
            self.firmware.info_bits(),
            self.firmware.external_position_m,
            self.estimator.variance_m2,
        )
        for index, blocks in enumerate(self.log_blocks):
            endpoint = self._endpoints[index]
            packets = list(blocks.due(now_s, values[index], self._boot_s))
            lost = self._loss_rng.random(len(packets)) < self.downlink_loss if self.downlink_loss else np.zeros(len(packets), dtype=bool)
            self.log_packets_lost[index] += int(lost.sum())
            for data, dropped in zip(packets, lost.tolist(), strict=False):
                if not dropped:
                    endpoint.send(Packet(Port.LOG, DATA_CHANNEL, data))

    def _on_world_failsafe(self, record: FailsafeRecord) -> None:
        if record.vehicle_id in self.vehicle_ids:
            self.say(self.vehicle_ids.index(record.vehicle_id), f"PM: {record.reason}: {record.action}\n")
