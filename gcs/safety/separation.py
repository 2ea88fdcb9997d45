"""Separation monitor: warns when a pair comes closer than the separation distance.

Monitors every pair with at least one airborne vehicle (two vehicles parked
side by side are no concern). A pair enters the close state below
``separation_m`` and leaves it above ``separation_m + hysteresis_m``, so a
pair hovering at the threshold does not flood the log; a warning is emitted
on entry only.

Pairs: the monitor works on candidate pairs (:mod:`gcs.safety.pairs`) found
within at least :attr:`SeparationMonitor.reach_m` ``= separation_m +
hysteresis_m``. No pair is missed: a pair farther apart than that is not close
whatever its previous state (it would have to be within ``separation_m +
hysteresis_m`` to stay close, within ``separation_m`` to become close). The
close pairs are kept as sorted pair keys ``a * N + b`` (``a < b``).

The flight's closest approach counts every monitored pair, however far. When a
candidate pair is monitored, the closest one among them is the closest of all
(every other pair is farther than the reach). When none is and the record so
far is farther than the reach, a search with a doubling radius
(:func:`closest_monitored_m`) finds the exact closest distance below the record.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.safety.events import SeparationWarning
from gcs.safety.pairs import Pairs, cross_pairs


@dataclass(frozen=True)
class SeparationResult:
    close_pairs: np.ndarray  # (C,) int64 sorted pair keys a * N + b, a < b
    min_separation_m: float  # of the flight so far
    events: tuple[SeparationWarning, ...]


def pair_distances_m(positions_m: np.ndarray, pairs: Pairs) -> np.ndarray:
    """``(P,)`` centre distances of the pairs."""
    offsets = positions_m[pairs.first] - positions_m[pairs.second]
    return np.sqrt(np.sum(offsets * offsets, axis=-1))


def closest_monitored_m(positions_m: np.ndarray, airborne: np.ndarray, start_radius_m: float, below_m: float) -> float:
    """The smallest distance between an airborne vehicle and any other vehicle with a known position,
    if it is at most ``below_m``; ``inf`` otherwise.

    Doubles a search radius from ``start_radius_m`` until some pair is within
    it (the closest found is then the closest of all, every other pair being
    farther than the radius) or the radius reaches ``below_m`` or the extent of
    the swarm (then every pair is within it). At most ~60 doublings, each one
    vectorised search: :func:`gcs.safety.pairs.cross_pairs` from the airborne
    vehicles to all known ones.
    """
    known = np.all(np.isfinite(positions_m), axis=-1)
    targets = np.flatnonzero(known)
    sources = np.flatnonzero(known & airborne)
    if sources.size == 0 or targets.size < 2:
        return float("inf")
    points = positions_m[targets]
    diameter_m = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0)))
    limit_m = min(float(below_m), diameter_m)
    radius_m = max(float(start_radius_m), 1e-9)
    while True:
        radius_m = min(2.0 * radius_m, limit_m)
        source_index, target_index, distances_m = cross_pairs(positions_m[sources], points, radius_m)
        other = (sources[source_index] != targets[target_index]) & np.isfinite(distances_m)
        if other.any():
            return float(distances_m[other].min())
        if radius_m >= limit_m:
            return float("inf")


@dataclass(frozen=True)
class SeparationMonitor:
    separation_m: float
    hysteresis_m: float = 0.0

    @property
    def reach_m(self) -> float:
        """The candidate pairs must include every pair within this distance."""
        return self.separation_m + self.hysteresis_m

    def update(
        self,
        positions_m: np.ndarray,
        airborne: np.ndarray,
        pairs: Pairs,
        previous_close: np.ndarray,
        previous_min_m: float,
        vehicle_ids: tuple[str, ...],
        time_s: float,
    ) -> SeparationResult:
        """``pairs``: candidate pairs within at least :attr:`reach_m`; ``previous_close``: sorted keys."""
        if pairs.radius_m < self.reach_m:
            raise ValueError(f"candidate pairs within {pairs.radius_m} m do not cover the separation reach {self.reach_m} m")
        monitored = airborne[pairs.first] | airborne[pairs.second]
        pairs = pairs.select(monitored)
        distances = pair_distances_m(positions_m, pairs)
        keys = pairs.keys
        was_close = np.isin(keys, previous_close, assume_unique=True)
        close = np.where(was_close, distances <= self.reach_m, distances < self.separation_m)
        entering = np.flatnonzero(close & ~was_close)
        firsts, seconds = pairs.first[entering].tolist(), pairs.second[entering].tolist()
        entering_m = distances[entering].tolist()
        events = tuple(
            SeparationWarning(
                time_s,
                vehicle_ids[first],
                f"{vehicle_ids[first]} and {vehicle_ids[second]} are {distance_m:.3f} m apart, "
                f"closer than the separation distance {self.separation_m:.3f} m",
                other_id=vehicle_ids[second],
                distance_m=distance_m,
            )
            for first, second, distance_m in zip(firsts, seconds, entering_m, strict=True)
        )
        if distances.size:
            closest = float(distances.min())
        elif previous_min_m > pairs.radius_m:
            closest = closest_monitored_m(positions_m, airborne, pairs.radius_m, previous_min_m)
        else:
            closest = float("inf")  # every monitored pair is farther than the record
        return SeparationResult(keys[close], min(previous_min_m, closest), events)
