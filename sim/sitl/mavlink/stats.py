"""What the SITL fleet measured: setpoint stream gaps, losses and rejected input."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field


class SequenceTracker:
    """Messages lost, from the MAVLink sequence number of each (system, component)."""

    def __init__(self) -> None:
        self._last: dict[tuple[int, int], int] = {}
        self.lost = 0
        self.received = 0

    def observe(self, system_id: int, component_id: int, seq: int) -> None:
        key = (system_id, component_id)
        last = self._last.get(key)
        if last is not None:
            self.lost += (seq - last - 1) % 256
        self._last[key] = seq
        self.received += 1


@dataclass
class VehicleStats:
    """One SITL vehicle's view of its link."""

    vehicle_id: str
    system_id: int
    port: int
    setpoints: int = 0
    setpoint_max_gap_s: float = 0.0
    setpoint_p99_gap_s: float = 0.0
    commands: int = 0
    messages_handled: int = 0
    not_for_this_vehicle: int = 0
    messages_lost: int = 0
    malformed: int = 0
    bad_signature: int = 0
    truncated: int = 0
    vision_poses: int = 0
    dropped_downlink: int = 0
    dropped_uplink: int = 0


@dataclass
class FleetStats:
    autopilot: str
    collisions: int
    vehicles: list[VehicleStats] = field(default_factory=list)

    def to_record(self) -> dict:
        return asdict(self)
