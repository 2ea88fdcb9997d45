"""Telemetry types: what a driver knows about its vehicle.

Frames and units: SI, world frame ENU (x east, y north, z up). Quaternions are
(w, x, y, z), rotating body to world.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from sim.kernel.validation import frozen_array


def _vector3(values: object, name: str) -> np.ndarray:
    """3 numbers (NaN allowed: unknown) as a read-only array."""
    return frozen_array(values, name, (3,))


IDENTITY_QUATERNION = (1.0, 0.0, 0.0, 0.0)


class FlightState(enum.Enum):
    """Where a vehicle is in its flight, as its driver sees it."""

    UNKNOWN = "unknown"
    LANDED = "landed"  # on the ground, disarmed
    ARMED = "armed"  # on the ground, motors armed
    TAKING_OFF = "taking_off"
    FLYING = "flying"  # tracking velocity setpoints
    HOLDING = "holding"  # hovering in place
    LANDING = "landing"
    FAILSAFE = "failsafe"  # the vehicle's own failsafe has taken over
    STOPPED = "stopped"  # emergency stop: motors off

    @property
    def airborne(self) -> bool:
        return self in (FlightState.TAKING_OFF, FlightState.FLYING, FlightState.HOLDING, FlightState.LANDING, FlightState.FAILSAFE)


class LinkCounter(str, enum.Enum):
    """What a driver counts on its link: bad input dropped, and input that never came."""

    MALFORMED = "malformed"  # failed to parse (bad checksum, bad field)
    TRUNCATED = "truncated"  # shorter than its type needs
    UNKNOWN = "unknown"  # well-formed but of a type, port or sender the driver does not know
    LOST = "lost"  # gaps in the sender's sequence numbers: packets that never arrived


class LinkState(enum.Enum):
    DISCONNECTED = "disconnected"
    CONNECTING = "connecting"
    CONNECTED = "connected"
    LOST = "lost"


@dataclass(frozen=True)
class Pose:
    """A rigid-body pose in the world frame at ``time_s`` (GCS clock)."""

    position_m: np.ndarray
    orientation_wxyz: tuple[float, float, float, float] = IDENTITY_QUATERNION
    time_s: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "position_m", _vector3(self.position_m, "position_m"))


@dataclass(frozen=True)
class VehicleState:
    """The latest telemetry of one vehicle.

    ``time_s`` is when the pose (position and velocity) was measured, on the
    GCS clock: a driver that republishes the state for another reason (a
    link change, a command's result, a battery reading) keeps the pose's
    time, so ``age_s`` always says how old the pose is. ``link_quality``
    and ``packet_loss`` come from the protocol (sequence gaps, radio
    statistics); ``link_counters`` are running totals per
    :class:`LinkCounter`.
    """

    vehicle_id: str
    time_s: float
    position_m: np.ndarray = field(default_factory=lambda: _vector3((math.nan,) * 3, "position_m"))
    velocity_mps: np.ndarray = field(default_factory=lambda: _vector3((0.0,) * 3, "velocity_mps"))
    orientation_wxyz: tuple[float, float, float, float] = IDENTITY_QUATERNION
    battery_v: float = math.nan
    battery_fraction: float = math.nan
    flight_state: FlightState = FlightState.UNKNOWN
    link_state: LinkState = LinkState.DISCONNECTED
    armed: bool = False
    mode: str = ""
    link_quality: float = math.nan  # 0 (nothing gets through) .. 1 (nothing lost), NaN unknown
    packet_loss: float = math.nan  # fraction of the vehicle's recent packets that were lost, NaN unknown
    link_counters: Mapping[LinkCounter, int] = field(default_factory=dict)  # totals since connect
    firmware: str = ""  # firmware / autopilot and version as the vehicle reported it ("" unknown)

    def __post_init__(self) -> None:
        object.__setattr__(self, "position_m", _vector3(self.position_m, "position_m"))
        object.__setattr__(self, "velocity_mps", _vector3(self.velocity_mps, "velocity_mps"))

    def age_s(self, now_s: float) -> float:
        return now_s - self.time_s

    @property
    def has_position(self) -> bool:
        return bool(np.all(np.isfinite(self.position_m)))

    def updated(self, **changes: Any) -> VehicleState:
        """A copy with ``changes`` applied."""
        return replace(self, **changes)
