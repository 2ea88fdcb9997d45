"""What one search tick did, pushed to listeners (a UI) at the end of the tick.

Events say what happened to whom; :class:`MissionProgress` says where the
mission stands: the step, the goal being searched, the swarm's best fitness,
the closest approach so far and what the supervisor changed this tick,
counted per rule (an operator wants "accel_limit: 12 vehicles", not twelve
lines).
"""

from __future__ import annotations

import logging
from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

from drivers.events import Event
from gcs.safety.events import SafetyIntervention

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class MissionProgress:
    """The state of the search after one tick."""

    time_s: float
    step: int
    max_steps: int
    goal_index: int  # the goal being searched (== goals_total once all are found)
    goals_total: int
    global_best_fitness: float
    min_separation_m: float  # closest approach of any two vehicles so far
    tick_duration_s: float
    interventions: Mapping[str, int] = field(default_factory=dict)  # this tick, per rule

    @property
    def goals_found(self) -> int:
        return min(self.goal_index, self.goals_total)


ProgressListener = Callable[[MissionProgress], None]


def interventions_by_rule(events: Iterable[Event]) -> dict[str, int]:
    """How many setpoints each supervisor rule changed among ``events``."""
    return dict(Counter(event.rule for event in events if isinstance(event, SafetyIntervention)))


class ProgressFanout:
    """Listeners of :class:`MissionProgress`; one that raises is logged and kept out of the loop's way."""

    def __init__(self) -> None:
        self._listeners: list[ProgressListener] = []

    def subscribe(self, listener: ProgressListener) -> Callable[[], None]:
        self._listeners.append(listener)
        return lambda: self._listeners.remove(listener) if listener in self._listeners else None

    def publish(self, progress: MissionProgress) -> None:
        for listener in tuple(self._listeners):
            try:
                listener(progress)
            except Exception:  # a broken UI must not stop the mission loop
                log.exception("progress listener %r failed", listener)
