"""The setpoint stream: what SET_POSITION_TARGET_LOCAL_NED says, and when the next one is due.

The stream sends at ``rate_hz`` from the driver's beat; a new setpoint goes
out at once and restarts the period, so the stream never has a gap longer
than one period and a change never waits for the next beat. Late wake-ups
do not slow it: the next is due one period after the last was due.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from drivers.errors import LinkLost
from drivers.mavlink.dialect import mavlink

POSITION_MASK = 0b1101_1111_1000  # use x, y, z only
VELOCITY_MASK = 0b1101_1100_0111  # use vx, vy, vz only
POSITION_VELOCITY_MASK = 0b1101_1100_0000  # x, y, z with vx, vy, vz feed-forward


@dataclass
class Setpoint:
    """What the stream sends: a velocity, or a position (optionally a ramp between two)."""

    velocity_ned_mps: np.ndarray | None = None
    position_ned_m: np.ndarray | None = None
    ramp_from_ned_m: np.ndarray | None = None
    ramp_start_s: float = 0.0
    ramp_duration_s: float = 0.0

    def message_fields(self, now_s: float) -> tuple[int, np.ndarray, np.ndarray]:
        """(type mask, position, velocity) in local NED at ``now_s``."""
        if self.velocity_ned_mps is not None:
            return VELOCITY_MASK, np.zeros(3), self.velocity_ned_mps
        target = self.position_ned_m if self.position_ned_m is not None else np.zeros(3)
        if self.ramp_from_ned_m is not None and self.ramp_duration_s > 0:
            fraction = min(max((now_s - self.ramp_start_s) / self.ramp_duration_s, 0.0), 1.0)
            if fraction < 1.0:
                rate = (target - self.ramp_from_ned_m) / self.ramp_duration_s
                return POSITION_VELOCITY_MASK, self.ramp_from_ned_m + fraction * (target - self.ramp_from_ned_m), rate
        return POSITION_VELOCITY_MASK, target, np.zeros(3)


class SetpointStream:
    """The current setpoint of one vehicle and its timing; ``send`` hands each message to ``transmit``."""

    def __init__(self, rate_hz: float, system_id: Callable[[], int | None], component_id: int) -> None:
        self.period_s = 1.0 / rate_hz
        self._system_id = system_id
        self._component_id = component_id
        self.setpoint: Setpoint | None = None
        self.since_s = math.inf
        self.next_s = -math.inf
        self.sent = 0

    def start(self, setpoint: Setpoint, now_s: float) -> None:
        """Stream ``setpoint``; the stream's start time is kept if it already runs."""
        if self.setpoint is None or not math.isfinite(self.since_s):
            self.since_s = now_s
        self.setpoint = setpoint

    def stop(self) -> None:
        self.setpoint = None

    def send(self, now_s: float, boot_s: float, transmit: Callable[[object], None] | None, due_s: float | None = None) -> None:
        """Send the current setpoint (none, or no open link: nothing goes out); the next is due one
        period after this one was due, or, for a send out of turn, one period after now."""
        on_time = due_s is not None and now_s - due_s < self.period_s
        self.next_s = (due_s if on_time and due_s is not None else now_s) + self.period_s
        setpoint, system_id = self.setpoint, self._system_id()
        if setpoint is None or transmit is None or system_id is None:
            return
        mask, position, velocity = setpoint.message_fields(now_s)
        boot_ms = int(max(now_s - boot_s, 0.0) * 1000) & 0xFFFFFFFF
        x, y, z = (float(value) for value in position)
        vx, vy, vz = (float(value) for value in velocity)
        message = mavlink.MAVLink_set_position_target_local_ned_message(
            boot_ms, system_id, self._component_id, mavlink.MAV_FRAME_LOCAL_NED, mask, x, y, z, vx, vy, vz, 0.0, 0.0, 0.0, 0.0, 0.0
        )
        try:
            transmit(message)
        except LinkLost:
            return
        self.sent += 1
