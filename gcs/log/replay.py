"""A flight log played back as a read-only :class:`~gcs.console.link.ConsoleLink`: any speed, pause, seek.

:class:`ReplayLink` pushes what the log holds in mission-time order, as the
mission pushed it live: each tick's events (typed again,
:mod:`gcs.log.event_records`), then one :class:`VehicleState` per vehicle
(position and velocity from the tick, link state from the logged link
changes, flight state from the mission phase: the log has no battery or
link quality, so those show as unknown) and the tick's
:class:`MissionProgress`. Of the ticks one advance or seek passes, every
progress goes out but only the last tick's states (a console keeps the
latest state per vehicle), so a seek across a long flight of a big swarm
stays quick. Time moves only when :meth:`ReplayLink.advance`
is called (a console's timer, a test's loop): the replay position moves by
``speed`` times the wall time since the last call, unless paused.

Seeking forward pushes everything in between at once; seeking back starts
again from the beginning: every reset listener (:meth:`ReplayLink.on_reset`)
is told first, so a console can clear what it shows, then the log up to the
new position is pushed at once. Commands are refused: a replay is read-only.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from drivers.events import Event, LinkChanged
from drivers.state import FlightState, LinkState, VehicleState
from gcs.bus import EventListener, StateListener, Unsubscribe
from gcs.console.commands import CommandResult, OperatorCommand
from gcs.console.link import EndListener, MissionDescription
from gcs.log.event_records import event_from_record
from gcs.log.reader import FlightLog
from gcs.log.series import nearest_neighbour_distances
from gcs.mission.progress import MissionProgress, ProgressListener
from gcs.mission.summary import RunSummary
from gcs.outcome import Phase
from gcs.safety.events import SafetyIntervention
from gcs.safety.rules import Rule

MIN_SPEED = 1.0 / 64
MAX_SPEED = 1024.0
READ_ONLY_REASON = "a replay is read-only"

FLIGHT_STATE_OF_PHASE: dict[str, FlightState] = {
    Phase.IDLE.value: FlightState.LANDED,
    Phase.CONNECT.value: FlightState.LANDED,
    Phase.PREFLIGHT.value: FlightState.LANDED,
    Phase.ARM.value: FlightState.ARMED,
    Phase.TAKEOFF.value: FlightState.TAKING_OFF,
    Phase.SEARCH.value: FlightState.FLYING,
    Phase.LAND.value: FlightState.LANDING,
    Phase.DONE.value: FlightState.LANDED,
}
"""What the map and table show for every vehicle in each logged phase (the log holds no per-vehicle flight state)."""

ResetListener = Callable[[], None]


class ReplayError(ValueError):
    """A bad replay request (speed, position); the message says what is wrong."""


def check_speed(speed: float) -> float:
    """``speed`` if it is a playback factor within :data:`MIN_SPEED` .. :data:`MAX_SPEED`."""
    if not (isinstance(speed, (int, float)) and math.isfinite(speed) and MIN_SPEED <= speed <= MAX_SPEED):
        raise ReplayError(f"speed {speed!r}: must be a number within {MIN_SPEED:g} .. {MAX_SPEED:g} (1: real time)")
    return float(speed)


@dataclass
class _Listeners:
    on_state: StateListener
    on_event: EventListener
    on_progress: ProgressListener


def _running_min_separation(positions_m: np.ndarray) -> np.ndarray:
    """(T,) the closest approach of any two vehicles up to each tick (NaN until two positions are known)."""
    if positions_m.shape[1] < 2 or positions_m.shape[0] == 0:
        return np.full(positions_m.shape[0], np.nan)
    nearest = nearest_neighbour_distances(positions_m)
    per_tick = np.where(np.isnan(nearest), np.inf, nearest).min(axis=1)
    running = np.minimum.accumulate(per_tick)
    return np.where(np.isfinite(running), running, np.nan)


class ReplayLink:
    """A read-only console link over a :class:`FlightLog` (see the module docstring).

    Args:
        flight_log: the log to play.
        speed: playback factor (1: as flown, 4: four times faster).
        paused: start paused.
        wall_clock: seconds, monotonic (tests pass their own).
    """

    def __init__(
        self, flight_log: FlightLog, *, speed: float = 1.0, paused: bool = False, wall_clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.flight_log = flight_log
        config = flight_log.mission_config()
        self._description = MissionDescription.of_config(config)
        self._max_steps = config.loop.max_steps
        self._goals_total = len(config.goals.positions_m)
        self._vehicle_ids = flight_log.vehicle_ids
        self._times_s = flight_log.times_s()
        self._positions_m = flight_log.positions_array()
        self._velocities_mps = flight_log.velocities_array()
        self._min_separation_m = _running_min_separation(self._positions_m)
        self._events: list[Event] = sorted((event_from_record(record) for record in flight_log.events), key=_event_time)
        self._event_times_s = np.array([_event_time(event) for event in self._events], dtype=float)
        known = np.concatenate([self._times_s, self._event_times_s])
        known = known[np.isfinite(known)]
        self.start_s = float(known.min()) if known.size else 0.0
        self.end_s = max(float(self._times_s[-1]) if self._times_s.size else 0.0, flight_log.last_time_s, self.start_s)
        self._speed = check_speed(speed)
        self._paused = paused
        self._wall_clock = wall_clock
        self._last_wall_s = wall_clock()
        self._listeners: list[_Listeners] = []
        self._reset_listeners: list[ResetListener] = []
        self._rewind()

    # -- ConsoleLink ------------------------------------------------------------

    @property
    def description(self) -> MissionDescription:
        return self._description

    @property
    def commands_allowed(self) -> bool:
        return False

    @property
    def owns_mission(self) -> bool:
        return False

    @property
    def ended(self) -> bool:
        return False  # a replay can always be sought back; it ends when its console closes

    def now_s(self) -> float:
        return self.position_s

    def subscribe(self, on_state: StateListener, on_event: EventListener, on_progress: ProgressListener) -> Unsubscribe:
        listeners = _Listeners(on_state, on_event, on_progress)
        self._listeners.append(listeners)

        def unsubscribe() -> None:
            if listeners in self._listeners:
                self._listeners.remove(listeners)

        return unsubscribe

    def on_end(self, listener: EndListener) -> Unsubscribe:
        return lambda: None  # never called: see :attr:`ended`

    async def submit(self, command: OperatorCommand) -> CommandResult:
        return CommandResult(command, False, READ_ONLY_REASON, self.position_s)

    async def close(self) -> RunSummary | None:
        self._listeners.clear()
        self._reset_listeners.clear()
        return None

    # -- playback -------------------------------------------------------------

    @property
    def speed(self) -> float:
        return self._speed

    @property
    def paused(self) -> bool:
        return self._paused

    @property
    def at_end(self) -> bool:
        return self.position_s >= self.end_s

    def on_reset(self, listener: ResetListener) -> Unsubscribe:
        """Call ``listener`` before the log is pushed again from its start (a seek back)."""
        self._reset_listeners.append(listener)
        return lambda: self._reset_listeners.remove(listener) if listener in self._reset_listeners else None

    def set_speed(self, speed: float) -> None:
        self.advance()
        self._speed = check_speed(speed)

    def set_paused(self, paused: bool) -> None:
        self.advance()
        self._paused = paused

    def toggle_pause(self) -> None:
        self.set_paused(not self._paused)

    def advance(self) -> None:
        """Move the position by ``speed`` times the wall time since the last call (unless paused) and push what it passed."""
        wall_s = self._wall_clock()
        elapsed_s = max(0.0, wall_s - self._last_wall_s)
        self._last_wall_s = wall_s
        if not self._paused:
            self._play_to(min(self.end_s, self.position_s + elapsed_s * self._speed))

    def seek(self, time_s: float) -> None:
        """Jump to mission time ``time_s`` (clamped to the log), pushing or re-pushing what lies before it."""
        if not math.isfinite(time_s):
            raise ReplayError(f"seek to {time_s!r}: must be a finite time in seconds")
        self.advance()
        target = min(max(time_s, self.start_s), self.end_s)
        if target < self.position_s:
            for listener in list(self._reset_listeners):
                listener()
            self._rewind()
        self._play_to(target)

    def seek_by(self, offset_s: float) -> None:
        self.seek(self.position_s + offset_s)

    # -- pushing --------------------------------------------------------------

    def _rewind(self) -> None:
        self.position_s = self.start_s
        self._next_tick = 0
        self._next_event = 0
        self._interventions: Counter[Rule] = Counter()
        self._link_states: dict[str, LinkState] = {}
        self._play_to(self.start_s)

    def _play_to(self, target_s: float) -> None:
        ticks = len(self._times_s)
        last_tick = int(np.searchsorted(self._times_s, target_s, side="right")) - 1  # the only tick whose states are pushed
        while True:
            tick_time = float(self._times_s[self._next_tick]) if self._next_tick < ticks else math.inf
            event_time = float(self._event_times_s[self._next_event]) if self._next_event < len(self._events) else math.inf
            if min(tick_time, event_time) > target_s:
                break
            if event_time <= tick_time:  # a tick's events go out before its states and progress, as live
                self._push_event(self._events[self._next_event])
                self._next_event += 1
            else:
                self._push_tick(self._next_tick, with_states=self._next_tick == last_tick)
                self._next_tick += 1
        self.position_s = max(self.position_s, target_s)

    def _push_event(self, event: Event) -> None:
        if isinstance(event, SafetyIntervention):
            self._interventions[event.rule] += 1
        elif isinstance(event, LinkChanged) and event.vehicle_id is not None:
            self._link_states[event.vehicle_id] = event.new
        for listeners in list(self._listeners):
            listeners.on_event(event)

    def _push_tick(self, index: int, *, with_states: bool) -> None:
        """The tick's progress, and with ``with_states`` its vehicle states (a console keeps only the
        latest state of each vehicle, so of the ticks one advance or seek passes only the last sends them)."""
        tick = self.flight_log.ticks[index]
        flight_state = FLIGHT_STATE_OF_PHASE.get(tick.phase, FlightState.UNKNOWN)
        time_s = float(self._times_s[index])
        states = (
            []
            if not with_states
            else [
                VehicleState(
                    vehicle_id=vehicle_id,
                    time_s=time_s,
                    position_m=self._positions_m[index, column],
                    velocity_mps=np.nan_to_num(self._velocities_mps[index, column]),
                    flight_state=flight_state,
                    link_state=self._link_states.get(vehicle_id, LinkState.CONNECTED),
                    armed=flight_state in (FlightState.ARMED, FlightState.TAKING_OFF, FlightState.FLYING, FlightState.LANDING),
                )
                for column, vehicle_id in enumerate(self._vehicle_ids)
            ]
        )
        progress = MissionProgress(
            time_s=time_s,
            step=tick.step,
            max_steps=self._max_steps,
            goal_index=tick.goal_index,
            goals_total=self._goals_total,
            global_best_fitness=tick.global_best_fitness,
            min_separation_m=float(self._min_separation_m[index]),
            tick_duration_s=tick.tick_duration_s,
            interventions=dict(self._interventions),
        )
        self._interventions = Counter()
        for listeners in list(self._listeners):
            for state in states:
                listeners.on_state(state)
            listeners.on_progress(progress)


def _event_time(event: Event) -> float:
    return event.time_s if math.isfinite(event.time_s) else -math.inf
