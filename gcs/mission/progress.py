"""What one search tick did, pushed to listeners (a UI) at the end of the tick.

Events say what happened to whom; :class:`MissionProgress` says where the
mission stands: the step, the goal being searched, the swarm's best fitness,
the closest approach so far and what the supervisor changed this tick,
counted per rule (an operator wants "accel_limit: 12 vehicles", not twelve
lines).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

from drivers.events import Event
from gcs.safety.events import SafetyIntervention
from gcs.safety.rules import Rule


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
    interventions: Mapping[Rule, int] = field(default_factory=dict)  # this tick, per rule


ProgressListener = Callable[[MissionProgress], None]


def interventions_by_rule(events: Iterable[Event]) -> dict[Rule, int]:
    """How many setpoints each supervisor rule changed among ``events``."""
    return dict(Counter(event.rule for event in events if isinstance(event, SafetyIntervention)))
