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
:data:`LINES_PER_KIND` new lines a tick (or a phase, before the search) and then
one line saying how many more there were. Battery and link-health alarms
(:data:`UNFOLDED_KINDS`) are never folded: each writes its own line.

A condition that repeats (the same kind, vehicle and text, numbers with a
decimal point aside) keeps one line: its count goes up, its last time moves
on and the line moves to the end of the log. Alarms (:data:`ALARM_KINDS` and
every error an event reports) are also pinned (:attr:`OperatorView.alarms`)
until the operator acknowledges them (:meth:`OperatorView.acknowledge`).

The operator's own commands come back as ``operator`` events
(:class:`~gcs.events.OperatorEvent`); the view keeps what they changed: the
vehicles held or landed by the operator, whether the search is paused, and
the goals (moved or added in flight).

The view also sums every vehicle's link error counters over the swarm
(:attr:`OperatorView.link_totals`), in O(1) per state.
"""

from __future__ import annotations

import collections
import enum
import math
import re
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
from gcs.console.commands import CommandKind
from gcs.events import Collision, DriverFault, GoalFound, MissionEnded, OperatorEvent, PhaseChanged
from gcs.mission.progress import MissionProgress
from gcs.outcome import Outcome, Phase
from gcs.safety.events import (
    GeofenceBreach,
    LinkLostEvent,
    MalformedInput,
    ObstacleIntrusion,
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
    "left_search": Level.WARNING,
    "spare_launched": Level.INFO,
    "spare_failed": Level.ERROR,
    "hand_over": Level.GOOD,
    "rejoined_search": Level.GOOD,
    "landing_spot_moved": Level.WARNING,
}
"""Event kinds (matched by ``kind``) that always write their line, at this level."""
ALARM_KINDS = frozenset({"battery_low", "battery_critical", "link_degraded", "spare_failed"})
"""Kinds whose lines are marked as alarms."""


_DECIMALS = re.compile(r"[-+]?\d+\.\d+")


@dataclass(frozen=True)
class LogLine:
    """One line of the operator's log: a condition seen ``count`` times, first at ``first_time_s``,
    last at ``time_s`` (its text is the last one's). ``number`` is the serial of the line's last
    change (every write or repeat takes the next one)."""

    number: int
    time_s: float
    level: Level
    vehicle_id: str | None
    text: str
    alarm: bool = False
    count: int = 1
    first_time_s: float = math.nan
    key: str = ""


def condition_key(kind: str, vehicle_id: str | None, text: str) -> str:
    """What makes two lines the same condition: kind, vehicle and text, numbers with a decimal point aside."""
    return f"{kind}|{vehicle_id or ''}|{_DECIMALS.sub('#', text)}"


_ERRORS = (Collision, DriverFault, LinkLostEvent)
_WARNINGS = (FailsafeTriggered, GeofenceBreach, ObstacleIntrusion, SeparationWarning, PoseStale, MalformedInput, OperatorAction)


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
        self._log_lines = log_lines
        self._entries: collections.OrderedDict[str, LogLine] = collections.OrderedDict()
        self.alarms: collections.OrderedDict[str, LogLine] = collections.OrderedDict()
        """Alarm lines not acknowledged yet, oldest first."""
        self.acknowledged = 0
        self.held: set[str] = set()
        """Vehicles the operator holds (hold accepted, no resume since)."""
        self.landing: set[str] = set()
        """Vehicles the operator landed one by one."""
        self.paused = False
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
            self._write(
                event.time_s, UNFOLDED_KINDS[event.kind], event.vehicle_id, event.reason,
                alarm=event.kind in ALARM_KINDS, key=condition_key(event.kind, event.vehicle_id, event.reason),
            )  # fmt: skip
            return
        if isinstance(event, OperatorAction):  # the supervisor's side of a command: its operator event has the line
            return
        if isinstance(event, OperatorEvent):
            self._operator_event(event)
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
        key = condition_key(event.kind, event.vehicle_id, event.reason)
        if key not in self._entries:  # a repeat only counts on its line; a new line counts against the tick's share
            if self._lines_this_tick[event.kind] >= LINES_PER_KIND:
                self._folded[event.kind] += 1
                return
            self._lines_this_tick[event.kind] += 1
        level = level_of(event)
        self._write(event.time_s, level, event.vehicle_id, event.reason, alarm=level is Level.ERROR, key=key)

    def _operator_event(self, event: OperatorEvent) -> None:
        """An operator command's line, and what it changed."""
        if event.accepted:
            self._apply_operator(event)
        level = Level.ERROR if event.accepted and event.command == CommandKind.EMERGENCY_STOP.value else Level.WARNING
        self._write(event.time_s, level, None, event.reason, key=condition_key(event.kind, event.vehicle_id, event.reason))

    def _apply_operator(self, event: OperatorEvent) -> None:
        vehicle_id, command = event.vehicle_id, event.command
        if command == CommandKind.HOLD.value and vehicle_id:
            self.held.add(vehicle_id)
        elif command == CommandKind.RESUME.value and vehicle_id:
            self.held.discard(vehicle_id)
        elif command == CommandKind.LAND.value and vehicle_id:
            self.held.discard(vehicle_id)
            self.landing.add(vehicle_id)
        elif command in (CommandKind.PAUSE_SEARCH.value, CommandKind.RESUME_SEARCH.value):
            self.paused = command == CommandKind.PAUSE_SEARCH.value
        elif command in (CommandKind.LAND_ALL.value, CommandKind.EMERGENCY_STOP.value):
            self.paused = False
            self.held.clear()
        elif command == CommandKind.SET_GOAL.value and event.goal_index is not None and event.position_m is not None:
            position = (float(event.position_m[0]), float(event.position_m[1]), float(event.position_m[2]))
            if event.goal_index < len(self.goals_m):
                self.goals_m[event.goal_index] = position
            elif event.goal_index == len(self.goals_m):
                self.goals_m.append(position)

    def on_progress(self, progress: MissionProgress) -> None:
        self.progress = progress
        self.version += 1
        self._end_of_tick(progress.time_s)

    def _end_of_tick(self, time_s: float) -> None:
        """The folded lines of the tick (or phase) that has ended."""
        for rule, vehicles in self._tick_interventions.items():
            text = f"{rule}: {folded_vehicles(vehicles)}"
            self._write(time_s, Level.WARNING if rule is Rule.GEOFENCE else Level.INFO, None, text, key=f"{rule}|{text}")
        self._tick_interventions.clear()
        for kind, count in self._folded.items():
            self._write(time_s, Level.INFO, None, f"{kind}: {count} more", key=f"{kind}|more")
        self._folded.clear()
        self._lines_this_tick.clear()

    def note(self, time_s: float, level: Level, text: str) -> None:
        """A line from the operator's side (a key pressed, the summary)."""
        self.version += 1
        self._write(time_s, level, None, text)

    def acknowledge(self) -> int:
        """The operator has seen the pinned alarms: unpin them all; returns how many there were."""
        count = len(self.alarms)
        self.alarms.clear()
        self.acknowledged += count
        self.version += 1
        return count

    # -- reading --------------------------------------------------------------

    @property
    def lines(self) -> list[LogLine]:
        """The log's lines, the most recently changed last."""
        return list(self._entries.values())

    def tail(self, count: int) -> list[LogLine]:
        """The last ``count`` lines (cheap for a long log)."""
        if count <= 0:
            return []
        entries = self._entries
        if count >= len(entries):
            return list(entries.values())
        newest = []
        for key in reversed(entries):
            newest.append(entries[key])
            if len(newest) == count:
                break
        return newest[::-1]

    def lines_after(self, number: int) -> list[LogLine]:
        """Log lines written or changed after line serial ``number`` (those still kept)."""
        return [line for line in self._entries.values() if line.number > number]

    @property
    def last_line_number(self) -> int:
        return self._line_count

    def _write(self, time_s: float, level: Level, vehicle_id: str | None, text: str, *, alarm: bool = False, key: str = "") -> None:
        self._line_count += 1
        key = key or f"note|{vehicle_id or ''}|{text}"
        entries = self._entries
        previous = entries.pop(key, None)
        if previous is None:
            line = LogLine(self._line_count, time_s, level, vehicle_id, text, alarm, 1, time_s, key)
        else:
            line = LogLine(
                self._line_count, time_s, max(level, previous.level), vehicle_id, text, alarm or previous.alarm,
                previous.count + 1, previous.first_time_s, key,
            )  # fmt: skip
        entries[key] = line
        if len(entries) > self._log_lines:
            entries.popitem(last=False)
        if line.alarm:
            self.alarms.pop(key, None)
            self.alarms[key] = line
