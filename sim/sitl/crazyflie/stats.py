"""What a SITL Crazyflie fleet saw on its links: setpoint gaps, bad input, traffic."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field


@dataclass
class CrazyflieStats:
    """One SITL Crazyflie's view of its link and what its firmware did."""

    vehicle_id: str
    port: int
    datagrams: int = 0
    packets: int = 0
    malformed: int = 0
    unknown_port: int = 0
    unknown_command: int = 0
    dropped_paused: int = 0
    foreign_sender: int = 0
    handler_errors: int = 0
    sent: int = 0
    setpoints: int = 0
    setpoint_max_gap_s: float = 0.0  # within low-level streams
    setpoint_p99_gap_s: float = 0.0
    high_level_commands: int = 0
    refused_commands: int = 0
    arming_requests: int = 0
    external_poses: int = 0
    log_packets: int = 0
    log_packets_lost: int = 0  # dropped on purpose (downlink_loss)
    supervisor_state: str = ""
    lock_reason: str = ""


@dataclass
class CrazyflieFleetStats:
    firmware: str
    protocol_version: int
    collisions: int
    vehicles: list[CrazyflieStats] = field(default_factory=list)

    def to_record(self) -> dict:
        return asdict(self)
