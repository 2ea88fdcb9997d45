"""The telemetry bus: latest vehicle states and every event, pushed to subscribers.

Drivers publish into it (through their ``DriverContext``); the mission loop,
the flight log and the UI subscribe. Nobody polls a driver. All calls run on
the asyncio loop's thread (drivers hand over from their own threads first).
"""

from __future__ import annotations

import asyncio
import collections
import logging
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from drivers.base import DriverContext
from drivers.events import Event
from drivers.state import LinkState, VehicleState
from sim.kernel.clock import Clock
from sim.kernel.fanout import Fanout

log = logging.getLogger(__name__)

StateListener = Callable[[VehicleState], None]
EventListener = Callable[[Event], None]
Unsubscribe = Callable[[], None]


@dataclass(frozen=True)
class TelemetryArrays:
    """The latest states of some vehicles, stacked for vectorised use."""

    vehicle_ids: tuple[str, ...]
    positions_m: np.ndarray  # (N, 3); NaN where unknown
    velocities_mps: np.ndarray  # (N, 3)
    age_s: np.ndarray  # (N,); inf where never heard
    link_ok: np.ndarray  # (N,) bool
    airborne: np.ndarray  # (N,) bool
    battery_v: np.ndarray  # (N,); NaN where unknown
    battery_fraction: np.ndarray  # (N,); NaN where unknown
    link_quality: np.ndarray  # (N,) 0..1; NaN where unknown


class TelemetryBus:
    """Latest state per vehicle, event history, and fan-out to listeners."""

    def __init__(self, clock: Clock, event_history: int = 10_000) -> None:
        self.clock = clock
        self._latest: dict[str, VehicleState] = {}
        self._index: dict[str, int] = {}
        self._positions = np.full((0, 3), np.nan)
        self._velocities = np.zeros((0, 3))
        self._time_s = np.zeros(0)
        self._link_ok = np.zeros(0, dtype=bool)
        self._airborne = np.zeros(0, dtype=bool)
        self._battery_v = np.zeros(0)
        self._battery_fraction = np.zeros(0)
        self._link_quality = np.zeros(0)
        self._states: Fanout[VehicleState] = Fanout("state")
        self._events: Fanout[Event] = Fanout("event")
        self.events: collections.deque[Event] = collections.deque(maxlen=event_history)
        self.event_counts: collections.Counter[str] = collections.Counter()

    def driver_context(self, resources: dict[str, Any] | None = None) -> DriverContext:
        """A context whose sinks publish into this bus."""
        return DriverContext(clock=self.clock, on_state=self.publish_state, on_event=self.publish_event, resources=resources or {})

    def publish_state(self, state: VehicleState) -> None:
        self._latest[state.vehicle_id] = state
        self._store(state)
        self._states.emit(state)

    def publish_event(self, event: Event) -> None:
        self.events.append(event)
        self.event_counts[event.kind] += 1
        if log.isEnabledFor(logging.DEBUG):  # to_record() costs; a big swarm publishes thousands of events a second
            log.debug("event %s", event.to_record())
        self._events.emit(event)

    def publish_events(self, events: Iterable[Event]) -> None:
        for event in events:
            self.publish_event(event)

    def subscribe_states(self, listener: StateListener) -> Unsubscribe:
        return self._states.subscribe(listener)

    def subscribe_events(self, listener: EventListener) -> Unsubscribe:
        return self._events.subscribe(listener)

    def event_queue(self, maxsize: int = 1000) -> tuple[asyncio.Queue[Event], Unsubscribe]:
        """Events as an asyncio queue (oldest dropped when full), for UIs and scripts."""
        queue: asyncio.Queue[Event] = asyncio.Queue(maxsize=maxsize)

        def put(event: Event) -> None:
            if queue.full():
                queue.get_nowait()
            queue.put_nowait(event)

        return queue, self.subscribe_events(put)

    def latest(self, vehicle_id: str) -> VehicleState | None:
        return self._latest.get(vehicle_id)

    @property
    def vehicle_ids(self) -> tuple[str, ...]:
        return tuple(self._index)

    def _row(self, vehicle_id: str) -> int:
        row = self._index.get(vehicle_id)
        if row is None:
            row = len(self._index)
            self._index[vehicle_id] = row
            if row >= len(self._time_s):
                self._grow(max(16, 2 * len(self._time_s)))
        return row

    def _grow(self, capacity: int) -> None:
        def grown(array: np.ndarray, fill: object) -> np.ndarray:
            bigger = np.full((capacity, *array.shape[1:]), fill, dtype=array.dtype)
            bigger[: len(array)] = array
            return bigger

        self._positions = grown(self._positions, np.nan)
        self._velocities = grown(self._velocities, 0.0)
        self._time_s = grown(self._time_s, -np.inf)
        self._link_ok = grown(self._link_ok, False)
        self._airborne = grown(self._airborne, False)
        self._battery_v = grown(self._battery_v, np.nan)
        self._battery_fraction = grown(self._battery_fraction, np.nan)
        self._link_quality = grown(self._link_quality, np.nan)

    def _store(self, state: VehicleState) -> None:
        row = self._row(state.vehicle_id)
        self._positions[row] = state.position_m
        self._velocities[row] = state.velocity_mps
        self._time_s[row] = state.time_s
        self._link_ok[row] = state.link_state is LinkState.CONNECTED
        self._airborne[row] = state.flight_state.airborne
        self._battery_v[row] = state.battery_v
        self._battery_fraction[row] = state.battery_fraction
        self._link_quality[row] = state.link_quality

    def arrays(self, vehicle_ids: tuple[str, ...]) -> TelemetryArrays:
        """The latest states of ``vehicle_ids``, stacked (no per-vehicle work)."""
        rows = np.fromiter((self._row(vehicle_id) for vehicle_id in vehicle_ids), dtype=np.intp, count=len(vehicle_ids))
        return TelemetryArrays(
            vehicle_ids=vehicle_ids,
            positions_m=self._positions[rows],
            velocities_mps=self._velocities[rows],
            age_s=self.clock.now_s() - self._time_s[rows],
            link_ok=self._link_ok[rows],
            airborne=self._airborne[rows],
            battery_v=self._battery_v[rows],
            battery_fraction=self._battery_fraction[rows],
            link_quality=self._link_quality[rows],
        )
