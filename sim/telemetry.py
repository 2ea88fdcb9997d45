"""Telemetry ticks of the simulated world.

Listeners subscribe at a rate; listeners at the same rate form one group and
share one :class:`TelemetryFrame` per tick, so a thousand simulated vehicles
cost one noise draw and one set of array copies per tick, not a thousand. The
world fires due ticks from its physics step, so no listener needs a task or a
timer of its own. Ticks fall on whole multiples of the period.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sim.errors import SimConfigError
from sim.kernel.fanout import Fanout
from sim.modes import VehicleMode

_TIME_EPSILON_S = 1e-9


@dataclass(frozen=True)
class TelemetryFrame:
    """What the world's vehicles report at ``time_s``; rows follow world indices.

    ``positions_m`` are measured (with the world's pose noise), the rest true.
    """

    time_s: float
    vehicle_ids: tuple[str, ...]
    positions_m: np.ndarray
    velocities_mps: np.ndarray
    modes: np.ndarray
    armed: np.ndarray
    battery_fraction: np.ndarray
    battery_voltage_v: np.ndarray

    def vehicle(self, index: int) -> VehicleSnapshot:
        """The row of the vehicle at world index ``index``."""
        return VehicleSnapshot(
            time_s=self.time_s,
            vehicle_id=self.vehicle_ids[index],
            position_m=self.positions_m[index],
            velocity_mps=self.velocities_mps[index],
            mode=VehicleMode(int(self.modes[index])),
            armed=bool(self.armed[index]),
            battery_fraction=float(self.battery_fraction[index]),
            battery_voltage_v=float(self.battery_voltage_v[index]),
        )


@dataclass(frozen=True)
class VehicleSnapshot:
    """One vehicle's row of a :class:`TelemetryFrame`."""

    time_s: float
    vehicle_id: str
    position_m: np.ndarray
    velocity_mps: np.ndarray
    mode: VehicleMode
    armed: bool
    battery_fraction: float
    battery_voltage_v: float


FrameListener = Callable[[TelemetryFrame], None]


class _Group:
    def __init__(self, rate_hz: float, time_s: float) -> None:
        self.period_s = 1.0 / rate_hz
        self.listeners: Fanout[TelemetryFrame] = Fanout("telemetry")
        self.next_tick_s = self._tick_after(time_s)

    def _tick_after(self, time_s: float) -> float:
        return (math.floor(time_s / self.period_s + _TIME_EPSILON_S) + 1) * self.period_s

    def due(self, time_s: float) -> bool:
        return time_s >= self.next_tick_s - _TIME_EPSILON_S

    def advance(self, time_s: float) -> None:
        self.next_tick_s = self._tick_after(time_s)


class TelemetrySubscription:
    """A listener's place in a schedule; :meth:`cancel` removes it (idempotent)."""

    def __init__(self, schedule: TelemetrySchedule, rate_hz: float, listener: FrameListener) -> None:
        self._schedule = schedule
        self.rate_hz = rate_hz
        self.listener = listener
        self.active = True

    def cancel(self) -> None:
        if self.active:
            self.active = False
            self._schedule._remove(self)


class TelemetrySchedule:
    """Groups of listeners by rate; :meth:`fire_due` calls the groups whose tick came."""

    def __init__(self) -> None:
        self._groups: dict[float, _Group] = {}
        self.listener_errors = 0

    def add(self, rate_hz: float, listener: FrameListener, time_s: float) -> TelemetrySubscription:
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise SimConfigError(f"telemetry rate_hz must be a finite number > 0, got {rate_hz!r}")
        group = self._groups.get(rate_hz)
        if group is None:
            group = self._groups[rate_hz] = _Group(rate_hz, time_s)
        group.listeners.add(listener)
        return TelemetrySubscription(self, rate_hz, listener)

    def _remove(self, subscription: TelemetrySubscription) -> None:
        group = self._groups.get(subscription.rate_hz)
        if group is None:
            return
        group.listeners.remove(subscription.listener)
        if not group.listeners:
            del self._groups[subscription.rate_hz]

    @property
    def listener_count(self) -> int:
        return sum(len(group.listeners) for group in self._groups.values())

    def fire_due(self, time_s: float, make_frame: Callable[[], TelemetryFrame]) -> None:
        """Call every group due at ``time_s`` with one frame shared among them."""
        frame: TelemetryFrame | None = None
        for group in tuple(self._groups.values()):
            if not group.due(time_s):
                continue
            group.advance(time_s)
            if frame is None:
                frame = make_frame()
            errors_before = group.listeners.errors
            group.listeners.emit(frame)
            self.listener_errors += group.listeners.errors - errors_before
