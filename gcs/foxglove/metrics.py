"""The per-tick plot message: minimum separation, best fitness and where the mission stands.

Plain JSON with a JSON Schema, so Foxglove's Plot panel plots
``/flysafe/metrics.min_separation_m`` and ``.global_best_fitness`` directly.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from gcs.foxglove.topics import METRICS_SCHEMA
from sim.kernel.neighbours import NEIGHBOUR_SEARCH_MIN_POINTS, neighbour_pairs

if TYPE_CHECKING:
    from gcs.log.records import TickRecord

_NUMBER_OR_NULL: dict[str, Any] = {"type": ["number", "null"]}

METRICS_JSON_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": METRICS_SCHEMA,
    "description": "One tick of the mission, reduced to the numbers worth plotting. null stands for not available.",
    "type": "object",
    "required": ["time_s", "step", "phase", "goal_index", "min_separation_m", "global_best_fitness", "fly_commands", "tick_duration_s"],
    "properties": {
        "time_s": {**_NUMBER_OR_NULL, "description": "mission clock time, seconds"},
        "step": {"type": "integer", "description": "the tick's step in its phase"},
        "phase": {"type": "string", "description": "mission phase"},
        "goal_index": {"type": "integer", "description": "index of the goal being searched for"},
        "min_separation_m": {**_NUMBER_OR_NULL, "description": "distance of the closest pair of vehicles this tick, metres"},
        "global_best_fitness": {**_NUMBER_OR_NULL, "description": "the swarm's best fitness (negative distance to the goal, metres)"},
        "fly_commands": {"type": "integer", "description": "vehicles whose supervisor command this tick is fly"},
        "tick_duration_s": {**_NUMBER_OR_NULL, "description": "computation time of the tick, seconds"},
    },
}


def min_separation_m(positions_m: np.ndarray, search_radius_m: float) -> float:
    """Distance of the closest pair among the known positions ``(N, 3)``; NaN for fewer than two.

    Small swarms measure every pair; from :data:`NEIGHBOUR_SEARCH_MIN_POINTS`
    vehicles on, only pairs within ``search_radius_m`` are measured (the grid
    search), and a swarm with no pair that close gives infinity.
    """
    positions_m = np.asarray(positions_m, dtype=float)
    known = positions_m[np.all(np.isfinite(positions_m), axis=-1)]
    count = len(known)
    if count < 2:
        return math.nan
    if count < NEIGHBOUR_SEARCH_MIN_POINTS:
        squared = np.zeros((count, count))
        for axis in range(3):  # three coordinates, not vehicles
            coordinate = known[:, axis]
            difference = coordinate[:, None] - coordinate[None, :]
            squared += difference * difference
        np.fill_diagonal(squared, np.inf)
        return float(np.sqrt(squared.min()))
    _, _, distances_m = neighbour_pairs(known, search_radius_m)
    return float(distances_m.min()) if distances_m.size else math.inf


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def tick_metrics(record: TickRecord, search_radius_m: float) -> dict[str, Any]:
    """The metrics message of one tick record (strict JSON values)."""
    return {
        "time_s": _finite(record.time_s),
        "step": record.step,
        "phase": record.phase,
        "goal_index": record.goal_index,
        "min_separation_m": _finite(min_separation_m(record.positions_m, search_radius_m)),
        "global_best_fitness": _finite(record.global_best_fitness),
        "fly_commands": int(np.count_nonzero(record.commands == 0)),
        "tick_duration_s": _finite(record.tick_duration_s),
    }
