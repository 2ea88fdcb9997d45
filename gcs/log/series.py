"""Series derived from a flight log for plotting: pairwise distances, distance to the goal, interventions per second.

Pure numpy over the log's arrays: ``positions_m`` is ``(T, N, 3)`` (T ticks,
N vehicles), NaN where a position was not known; results keep NaN there.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

_MAX_CHUNK_ENTRIES = 4_000_000
"""Largest T x N x N block computed at once (32 MB of float64)."""


def pair_indices(count: int) -> tuple[np.ndarray, np.ndarray]:
    """The ``(i, j)`` index arrays of every pair ``i < j`` of ``count`` vehicles, in row order."""
    first, second = np.triu_indices(count, k=1)
    return first, second


def pairwise_distances(positions_m: np.ndarray) -> np.ndarray:
    """(T, P) the distance of every pair ``i < j`` (:func:`pair_indices` order) at every tick, metres."""
    first, second = pair_indices(positions_m.shape[1])
    return np.linalg.norm(positions_m[:, first, :] - positions_m[:, second, :], axis=-1)


def nearest_neighbour_distances(positions_m: np.ndarray) -> np.ndarray:
    """(T, N) each vehicle's distance to its nearest other vehicle, metres (NaN with fewer than 2 known).

    Squared distances come from one matrix product per block of ticks
    (``|a|^2 + |b|^2 - 2 a.b``), so 1,000 vehicles over a long flight take
    seconds, not minutes, and fit in memory.
    """
    ticks, count, _ = positions_m.shape
    result = np.full((ticks, count), np.nan)
    if count < 2 or ticks == 0:
        return result
    block = max(1, _MAX_CHUNK_ENTRIES // (count * count))
    diagonal = np.eye(count, dtype=bool)
    for start in range(0, ticks, block):
        chunk = positions_m[start : start + block]
        known = np.isfinite(chunk).all(axis=-1)
        points = np.where(known[..., None], chunk, 0.0)
        squares = np.einsum("tni,tni->tn", points, points)
        gaps = squares[:, :, None] + squares[:, None, :] - 2.0 * np.matmul(points, points.transpose(0, 2, 1))
        gaps[:, diagonal] = np.inf
        gaps[~(known[:, :, None] & known[:, None, :])] = np.inf
        nearest = np.sqrt(np.maximum(gaps.min(axis=2), 0.0))
        nearest[~np.isfinite(nearest)] = np.nan
        result[start : start + block] = nearest
    return result


def goal_distances(positions_m: np.ndarray, goals_m: np.ndarray, goal_index: np.ndarray) -> np.ndarray:
    """(T, N) each vehicle's distance to the goal being searched for at each tick, metres.

    ``goals_m`` is (G, 3), ``goal_index`` (T,); an index outside 0..G-1 (all
    goals found) gives NaN for that tick.
    """
    goals = np.asarray(goals_m, dtype=float).reshape(-1, 3)
    index = np.asarray(goal_index, dtype=int)
    valid = (index >= 0) & (index < len(goals))
    current = np.full((len(index), 3), np.nan)
    current[valid] = goals[index[valid]]
    return np.linalg.norm(positions_m - current[:, None, :], axis=-1)


def events_per_bin(
    events: Iterable[Mapping[str, Any]], kind: str, key: str, end_s: float, bin_s: float = 1.0
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Bin edges and, per value of ``key`` (e.g. the rule), how many ``kind`` events fell in each bin.

    Events without a finite time are left out.
    """
    if not bin_s > 0:
        raise ValueError(f"bin_s must be > 0, got {bin_s}")
    edges = np.arange(0.0, max(end_s, bin_s) + bin_s, bin_s)
    times: dict[str, list[float]] = {}
    for event in events:
        time_s = event.get("time_s")
        if event.get("kind") != kind or not isinstance(time_s, (int, float)) or not np.isfinite(time_s):
            continue
        times.setdefault(str(event.get(key, "?")), []).append(float(time_s))
    counts = {name: np.histogram(np.asarray(values), bins=edges)[0] for name, values in sorted(times.items())}
    return edges, counts


def event_times(events: Iterable[Mapping[str, Any]], kind: str) -> np.ndarray:
    """The finite times of every event of ``kind``, seconds."""
    values = [event.get("time_s") for event in events if event.get("kind") == kind]
    times = np.array([value for value in values if isinstance(value, (int, float))], dtype=float)
    return times[np.isfinite(times)]
