"""What a console reads a mission through: :class:`ConsoleLink`.

The operator UI (:class:`gcs.tui.app.OperatorApp`) talks to a link, never to
a mission: the same screen serves a mission flying in this process
(:class:`gcs.console.local.MissionLink`), one flying elsewhere (over Zenoh)
and a flight log played back (read-only). A link gives

- the mission's static :class:`MissionDescription` (name, algorithm, arena
  and fence, goals, vehicles, the health thresholds the screen colours by);
- its streams, pushed into listeners (:meth:`ConsoleLink.subscribe`): vehicle
  states, events (the operator's own ``operator`` events included, so a goal
  moved in flight reaches every console) and per-tick progress;
- whether commands are allowed (:attr:`ConsoleLink.commands_allowed`; a
  read-only link refuses every command with a reason), and one entry point
  for them, :meth:`ConsoleLink.submit`;
- the end of the mission (:meth:`ConsoleLink.on_end`) and :meth:`ConsoleLink.close`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from gcs.bus import EventListener, StateListener, Unsubscribe
from gcs.config.models import BatteryConfig, MissionConfig
from gcs.config.obstacles import obstacle_set, shape_of_record, shape_record
from gcs.console.commands import CommandError, CommandKind, CommandResult, OperatorCommand
from gcs.mission.progress import ProgressListener
from gcs.mission.summary import RunSummary
from gcs.obstacles import ObstacleSet, Shape
from gcs.safety.geofence import Geofence
from gcs.tui.health import HealthThresholds

__all__ = [
    "CommandError",
    "CommandKind",
    "CommandResult",
    "ConsoleLink",
    "EndListener",
    "MissionDescription",
    "MissionEnd",
    "OperatorCommand",
]

Vector3 = tuple[float, float, float]


def _vector(values: Any) -> Vector3:
    x, y, z = (float(value) for value in values)
    return (x, y, z)


@dataclass(frozen=True)
class MissionDescription:
    """What a console needs to know of a mission before any data comes (it does not change in flight;
    goals moved in flight come as ``operator`` events).

    ``fence_min_m`` / ``fence_max_m`` are the geofence box (the arena less its
    margins, floor and ceiling): a goal must lie inside it, and outside every
    one of ``obstacles`` (the map draws them too).
    """

    name: str
    algorithm: str
    vehicle_ids: tuple[str, ...]
    arena_min_m: Vector3
    arena_max_m: Vector3
    fence_min_m: Vector3
    fence_max_m: Vector3
    goals_m: tuple[Vector3, ...]
    max_steps: int
    separation_m: float
    thresholds: HealthThresholds = field(default_factory=HealthThresholds)
    obstacles: tuple[Shape, ...] = ()

    @property
    def obstacle_set(self) -> ObstacleSet:
        return ObstacleSet.of(self.obstacles)

    @classmethod
    def of_config(cls, config: MissionConfig) -> MissionDescription:
        fence = Geofence.from_config(config.arena, config.safety)
        return cls(
            name=config.name,
            algorithm=config.algorithm.name.value,
            vehicle_ids=tuple(vehicle.id for vehicle in config.vehicles),
            arena_min_m=_vector(config.arena.min_m),
            arena_max_m=_vector(config.arena.max_m),
            fence_min_m=_vector(fence.low_m),
            fence_max_m=_vector(fence.high_m),
            goals_m=tuple(_vector(goal) for goal in config.goals.positions_m),
            max_steps=config.loop.max_steps,
            separation_m=config.separation_m,
            thresholds=HealthThresholds.of_mission(config),
            obstacles=obstacle_set(config.obstacles).shapes,
        )

    def to_record(self) -> dict[str, Any]:
        """A JSON-ready mapping (for the wire and the log)."""
        thresholds = self.thresholds
        return {
            "name": self.name,
            "algorithm": self.algorithm,
            "vehicle_ids": list(self.vehicle_ids),
            "arena_min_m": list(self.arena_min_m),
            "arena_max_m": list(self.arena_max_m),
            "fence_min_m": list(self.fence_min_m),
            "fence_max_m": list(self.fence_max_m),
            "goals_m": [list(goal) for goal in self.goals_m],
            "max_steps": self.max_steps,
            "separation_m": self.separation_m,
            "thresholds": {
                "battery": thresholds.battery.model_dump(),
                "cells_by_vehicle": dict(thresholds.cells_by_vehicle),
                "link_degraded_quality": thresholds.link_degraded_quality,
                "link_good_quality": thresholds.link_good_quality,
            },
            "obstacles": [shape_record(shape) for shape in self.obstacles],
        }

    @classmethod
    def from_record(cls, record: dict[str, Any]) -> MissionDescription:
        """The inverse of :meth:`to_record`."""
        thresholds = record.get("thresholds", {})
        return cls(
            name=str(record["name"]),
            algorithm=str(record["algorithm"]),
            vehicle_ids=tuple(str(vehicle_id) for vehicle_id in record["vehicle_ids"]),
            arena_min_m=_vector(record["arena_min_m"]),
            arena_max_m=_vector(record["arena_max_m"]),
            fence_min_m=_vector(record["fence_min_m"]),
            fence_max_m=_vector(record["fence_max_m"]),
            goals_m=tuple(_vector(goal) for goal in record["goals_m"]),
            max_steps=int(record["max_steps"]),
            separation_m=float(record["separation_m"]),
            thresholds=HealthThresholds(
                battery=BatteryConfig.model_validate(thresholds.get("battery", {})),
                cells_by_vehicle={str(key): int(value) for key, value in thresholds.get("cells_by_vehicle", {}).items()},
                link_degraded_quality=float(thresholds.get("link_degraded_quality", 0.5)),
                link_good_quality=float(thresholds.get("link_good_quality", 0.8)),
            ),
            obstacles=tuple(shape_of_record(item, index) for index, item in enumerate(record.get("obstacles", []))),
        )

    def goal_problem(self, position_m: Vector3) -> str | None:
        """Why a goal at ``position_m`` is refused (outside the fence, below the floor margin), or ``None``."""
        fence = Geofence(np.array(self.fence_min_m), np.array(self.fence_max_m))
        outside = fence.why_outside(position_m)
        if outside is not None:
            return outside
        inside = self.obstacle_set.containing(position_m)
        return f"inside the obstacle {self.obstacles[inside[0]].name}" if inside else None


@dataclass(frozen=True)
class MissionEnd:
    """How the mission ended: its summary, or ``None`` with ``error`` when it stopped without one."""

    summary: RunSummary | None
    error: str = ""


EndListener = Callable[[MissionEnd], None]


@runtime_checkable
class ConsoleLink(Protocol):
    """A console's view of one mission and its way to command it. All calls on the asyncio loop's thread."""

    @property
    def description(self) -> MissionDescription:
        """The mission's static description."""
        ...

    @property
    def commands_allowed(self) -> bool:
        """Whether :meth:`submit` may be accepted at all (``False``: a read-only link)."""
        ...

    @property
    def owns_mission(self) -> bool:
        """Whether the mission flies in this process: closing the console mid-flight lands it."""
        ...

    @property
    def ended(self) -> bool:
        """Whether the mission is over (its :class:`MissionEnd` has come)."""
        ...

    def now_s(self) -> float:
        """The mission's clock (the time of its states and events)."""
        ...

    def subscribe(self, on_state: StateListener, on_event: EventListener, on_progress: ProgressListener) -> Unsubscribe:
        """Push every vehicle state, event and tick progress into the listeners from now on."""
        ...

    def on_end(self, listener: EndListener) -> Unsubscribe:
        """Call ``listener`` once when the mission ends (at once if it has)."""
        ...

    async def submit(self, command: OperatorCommand) -> CommandResult:
        """Hand one operator command to the mission; the result says whether it was accepted and why not."""
        ...

    async def close(self) -> RunSummary | None:
        """After the console has closed: release the link; an owned mission still flying is landed and awaited."""
        ...
