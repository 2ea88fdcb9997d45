"""The operator's view of a mission, kept up to date by pushes; no Textual in here.

:class:`OperatorView` subscribes to a mission's telemetry bus (vehicle
states, events) and to its per-tick :class:`~gcs.mission.progress.MissionProgress`.
It never polls a driver. The screen reads it at its own pace and redraws
only what changed (:attr:`OperatorView.version`).

The log is written for a person watching a swarm: one line per event that
needs attention, and the supervisor's routine work folded. Setpoint shaping
(``speed_limit``, ``accel_limit``) is only counted; the protective rules
(separation guard, geofence, downdraft) make at most one line per rule and
tick, naming the first few vehicles; any other kind writes at most
:data:`LINES_PER_KIND` lines a tick (or a phase, before the search) and then
one line saying how many more there were. Battery and link-health alarms
(:data:`UNFOLDED_KINDS`) are never folded: each writes its own line.

The view also sums every vehicle's link error counters over the swarm
(:attr:`OperatorView.link_totals`), in O(1) per state.
"""

from __future__ import annotations

import collections
import enum
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Protocol

from drivers.events import (
    CommandEvent,
    Event,
    FailsafeTriggered,
    LinkChanged,
    Severity,
    VehicleMessage,
)
from drivers.state import LinkCounter, LinkState, VehicleState
from gcs.events import Collision, DriverFault, GoalFound, MissionEnded, PhaseChanged
from gcs.mission.progress import MissionProgress
from gcs.outcome import Outcome, Phase
from gcs.safety.events import (
    GeofenceBreach,
    LinkLostEvent,
    MalformedInput,
    OperatorAction,
    PoseStale,
    SafetyIntervention,
    SeparationWarning,
)
from gcs.safety.rules import SHAPING_RULES, Rule


class Subscribable(Protocol):
    """What :meth:`OperatorView.attach` needs of a link."""

    def subscribe(
        self,
        on_state: Callable[[VehicleState], None],
        on_event: Callable[[Event], None],
        on_progress: Callable[[MissionProgress], None],
    ) -> Callable[[], None]: ...


NAMED_VEHICLES_PER_LINE = 4
LINES_PER_KIND = 5
"""Lines one event kind may write per tick (or per phase before the search); the rest are
counted and folded into one line, so a big swarm cannot flood the log."""


class Level(enum.IntEnum):
    """How much a log line asks of the operator."""

    INFO = 0
    GOOD = 1
    WARNING = 2
    ERROR = 3


UNFOLDED_KINDS = {
    "battery_low": Level.WARNING,
    "battery_critical": Level.ERROR,
    "link_degraded": Level.WARNING,
    "link_recovered": Level.GOOD,
}
"""Event kinds (matched by ``kind``) that always write their line, at this level."""
ALARM_KINDS = frozenset({"battery_low", "battery_critical", "link_degraded"})
"""Kinds whose lines are marked as alarms."""


@dataclass(frozen=True)
class LogLine:
    """One line of the operator's log; ``number`` counts every line ever written."""

    number: int
    time_s: float
    level: Level
    vehicle_id: str | None
    text: str
    alarm: bool = False


_ERRORS = (Collision, DriverFault, LinkLostEvent)
_WARNINGS = (FailsafeTriggered, GeofenceBreach, SeparationWarning, PoseStale, MalformedInput, OperatorAction)


def level_of(event: Event) -> Level:
    """The log level of an event (what it asks of the operator)."""
    if event.kind in UNFOLDED_KINDS:
        return UNFOLDED_KINDS[event.kind]
    if isinstance(event, _ERRORS):
        return Level.ERROR
    if isinstance(event, _WARNINGS):
        return Level.WARNING
    if isinstance(event, GoalFound):
        return Level.GOOD
    if isinstance(event, MissionEnded):
        return Level.GOOD if event.outcome is Outcome.SUCCESS else Level.WARNING
    if isinstance(event, LinkChanged):
        return Level.ERROR if event.new is LinkState.LOST else Level.INFO
    if isinstance(event, CommandEvent):
        return Level.INFO if event.outcome in ("ok", "accepted", "reached") else Level.WARNING
    if isinstance(event, VehicleMessage):
        if event.severity <= Severity.ERROR:
            return Level.ERROR
        return Level.WARNING if event.severity <= Severity.WARNING else Level.INFO
    return Level.INFO


def folded_vehicles(vehicle_ids: Iterable[str]) -> str:
    """``cf1, cf2, cf3, cf4 +5`` for a long list of vehicles."""
    ids = list(dict.fromkeys(vehicle_ids))
    shown = ", ".join(ids[:NAMED_VEHICLES_PER_LINE])
    more = len(ids) - NAMED_VEHICLES_PER_LINE
    return f"{shown} +{more}" if more > 0 else shown


class OperatorView:
    """Latest vehicle states, mission progress, counters and the operator's log.

    Args:
        vehicle_ids: the mission's vehicles, in their table order.
        log_lines: how many log lines to keep.
    """

    def __init__(self, vehicle_ids: Iterable[str], log_lines: int = 2000, goals_m: Iterable[tuple[float, float, float]] = ()) -> None:
        self.vehicle_ids: tuple[str, ...] = tuple(vehicle_ids)
        self.goals_m: list[tuple[float, float, float]] = list(goals_m)
        self.states: dict[str, VehicleState] = {}
        self.state_versions: dict[str, int] = dict.fromkeys(self.vehicle_ids, 0)
        self.phase = Phase.IDLE
        self.outcome: Outcome | None = None
        self.progress: MissionProgress | None = None
        self.goals_found = 0
        self.event_counts: collections.Counter[str] = collections.Counter()
        self.interventions: collections.Counter[Rule] = collections.Counter()
        self.link_totals: dict[LinkCounter, int] = dict.fromkeys(LinkCounter, 0)
        self.lines: collections.deque[LogLine] = collections.deque(maxlen=log_lines)
        self.version = 0
        self._line_count = 0
        self._tick_interventions: dict[Rule, list[str]] = {}
        self._lines_this_tick: collections.Counter[str] = collections.Counter()
        self._folded: collections.Counter[str] = collections.Counter()
        self._unsubscribe: list[Callable[[], None]] = []

    # -- wiring ---------------------------------------------------------------

    def attach(self, link: Subscribable) -> None:
        """Subscribe to a link's streams (a :class:`gcs.console.link.ConsoleLink`)."""
        self._unsubscribe.append(link.subscribe(self.on_state, self.on_event, self.on_progress))

    def detach(self) -> None:
        for unsubscribe in self._unsubscribe:
            unsubscribe()
        self._unsubscribe.clear()

    # -- pushes ---------------------------------------------------------------

    def on_state(self, state: VehicleState) -> None:
        """A vehicle's new state (called for every telemetry update: keep it O(1))."""
        vehicle_id = state.vehicle_id
        previous = self.states.get(vehicle_id)
        self.states[vehicle_id] = state
        if state.link_counters or (previous is not None and previous.link_counters):
            self._count_link_errors(previous.link_counters if previous is not None else {}, state.link_counters)
        versions = self.state_versions
        if vehicle_id in versions:
            versions[vehicle_id] += 1
        else:  # a vehicle the mission did not list
            versions[vehicle_id] = 1
            self.vehicle_ids += (vehicle_id,)
        self.version += 1

    def _count_link_errors(self, before: Mapping[LinkCounter, int], after: Mapping[LinkCounter, int]) -> None:
        """Add a vehicle's new link errors to the swarm's totals; a counter that went down restarted (a reconnect)."""
        totals = self.link_totals
        for counter, count in after.items():
            old = before.get(counter, 0)
            totals[counter] = totals.get(counter, 0) + (count - old if count >= old else count)

    def on_event(self, event: Event) -> None:
        self.event_counts[event.kind] += 1
        self.version += 1
        if event.kind in UNFOLDED_KINDS:  # battery and link health: never folded
            self._write(event.time_s, UNFOLDED_KINDS[event.kind], event.vehicle_id, event.reason, alarm=event.kind in ALARM_KINDS)
            return
        if isinstance(event, SafetyIntervention):
            self.interventions[event.rule] += 1
            if event.rule not in SHAPING_RULES and event.vehicle_id is not None:
                self._tick_interventions.setdefault(event.rule, []).append(event.vehicle_id)
            return
        if isinstance(event, PhaseChanged):
            self.phase = event.phase
            self._end_of_tick(event.time_s)
        elif isinstance(event, GoalFound):
            self.goals_found = max(self.goals_found, event.goal_index + 1)
        elif isinstance(event, MissionEnded):
            self.outcome = event.outcome
            self._end_of_tick(event.time_s)
        if self._lines_this_tick[event.kind] >= LINES_PER_KIND:
            self._folded[event.kind] += 1
            return
        self._lines_this_tick[event.kind] += 1
        self._write(event.time_s, level_of(event), event.vehicle_id, event.reason)

    def on_progress(self, progress: MissionProgress) -> None:
        self.progress = progress
        self.version += 1
        self._end_of_tick(progress.time_s)

    def _end_of_tick(self, time_s: float) -> None:
        """The folded lines of the tick (or phase) that has ended."""
        for rule, vehicles in self._tick_interventions.items():
            self._write(time_s, Level.WARNING if rule is Rule.GEOFENCE else Level.INFO, None, f"{rule}: {folded_vehicles(vehicles)}")
        self._tick_interventions.clear()
        for kind, count in self._folded.items():
            self._write(time_s, Level.INFO, None, f"{kind}: {count} more")
        self._folded.clear()
        self._lines_this_tick.clear()

    def note(self, time_s: float, level: Level, text: str) -> None:
        """A line from the operator's side (a key pressed, the summary)."""
        self.version += 1
        self._write(time_s, level, None, text)

    # -- reading --------------------------------------------------------------

    def lines_after(self, number: int) -> list[LogLine]:
        """Log lines newer than line ``number`` (those still kept)."""
        return [line for line in self.lines if line.number > number]

    @property
    def last_line_number(self) -> int:
        return self._line_count

    def _write(self, time_s: float, level: Level, vehicle_id: str | None, text: str, *, alarm: bool = False) -> None:
        self._line_count += 1
        self.lines.append(LogLine(self._line_count, time_s, level, vehicle_id, text, alarm))
