"""Staggered takeoff and landing: which vehicles may climb or descend together.

Two vehicles *conflict* when their horizontal distance is at most
``conflict_distance_m = max(column_radius_m, separation_m)``. Why that
distance: a takeoff or a landing is a vertical manoeuvre, which leaves the
horizontal distance of a pair as it is, while their heights pass each other
(two vehicles climbing or descending together never do so at exactly the same
rate). Horizontally closer than the downdraft column's radius, one of them flies
through the other's column; closer than the separation distance, they are
closer than ``separation_m`` when their heights meet. Farther apart than both,
nothing a vertical manoeuvre does brings the pair into conflict, so only the
vertical gap has to protect conflicting pairs, and it does when they never
climb or descend in the same wave. The test is inclusive (``<=``), the safe
side.

* Takeoff (:func:`takeoff_waves`): each wave is a *maximal* set of mutually
  non-conflicting vehicles among those left, lowest index first: every vehicle
  of a later wave conflicts with some vehicle of each earlier wave, so none
  could have gone sooner. With the mission's start spacing (1.5 times the
  larger of the two distances) there is no conflict and one wave.
* Landing (:func:`landing_waves`): the lower vehicle of a conflicting pair
  lands first (strictly lower; at equal heights, neither has to wait for the
  other, and they are simply kept apart). Each wave is a maximal set of
  mutually non-conflicting vehicles among those left with no conflicting
  vehicle left below them.

How: the conflicting pairs come from one neighbour search on the horizontal
positions (:func:`gcs.safety.pairs.pairs_within`, no ``(N, N)`` array); each
wave is built in rounds, each vectorised over the pairs: a candidate with no
open conflicting candidate of a lower index joins the wave, and its
neighbours are closed for this wave. The loops are over waves and rounds,
never over vehicles or pairs.
"""

from __future__ import annotations

import numpy as np

from gcs.safety.errors import SafetyInputError, SafetySetupError
from gcs.safety.pairs import pairs_within


def conflict_distance_m(column_radius_m: float, separation_m: float) -> float:
    """The horizontal distance at or below which two vehicles never climb or descend together."""
    for name, value in (("column_radius_m", column_radius_m), ("separation_m", separation_m)):
        if not (np.isfinite(value) and value > 0.0):
            raise SafetySetupError(f"{name} must be a positive finite number, got {value!r}")
    return float(max(column_radius_m, separation_m))


def conflicting_pairs(positions_m: np.ndarray, column_radius_m: float, separation_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Index arrays ``(first, second)``, ``first < second``, of the conflicting pairs of ``positions_m`` ``(N, 3)``."""
    positions = _checked_positions(positions_m)
    flat = positions.copy()
    flat[:, 2] = 0.0
    pairs = pairs_within(flat, conflict_distance_m(column_radius_m, separation_m))
    return pairs.first, pairs.second


def _checked_positions(positions_m: np.ndarray) -> np.ndarray:
    try:
        positions = np.array(positions_m, dtype=float)
    except (TypeError, ValueError) as error:
        raise SafetyInputError(f"positions_m cannot be read as numbers: {error}") from error
    if positions.ndim != 2 or positions.shape[1] != 3:
        raise SafetyInputError(f"positions_m must have shape (N, 3), got {positions.shape}")
    bad = np.flatnonzero(~np.all(np.isfinite(positions), axis=1))
    if bad.size:
        raise SafetyInputError(f"positions_m must be finite: vehicle rows {bad.tolist()} are not (a wave needs every vehicle's position)")
    return positions


def maximal_independent(candidates: np.ndarray, first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """A maximal set of ``candidates`` with no pair ``(first, second)`` inside, lowest index first.

    The same set as taking the candidates one by one in index order and keeping
    each that has no kept neighbour (so a candidate with no candidate
    neighbour of a lower index is always kept).
    """
    chosen = np.zeros_like(candidates)
    open_ = candidates.copy()
    while open_.any():
        both = open_[first] & open_[second]
        has_lower = np.zeros_like(open_)
        has_lower[second[both]] = True  # first < second: the lower index goes first
        pick = open_ & ~has_lower
        chosen |= pick
        closed = np.zeros_like(open_)
        closed[second[pick[first]]] = True
        closed[first[pick[second]]] = True
        open_ &= ~pick & ~closed
    return chosen


def plan_waves(positions_m: np.ndarray, column_radius_m: float, separation_m: float, *, lower_first: bool = False) -> list[np.ndarray]:
    """The waves (ascending vehicle indices each) in which the vehicles at ``positions_m`` ``(N, 3)`` climb or descend.

    No two conflicting vehicles share a wave and every vehicle is in exactly
    one. ``lower_first`` (landing): of a conflicting pair, the strictly lower
    vehicle is in an earlier wave.
    """
    positions = _checked_positions(positions_m)
    first, second = conflicting_pairs(positions, column_radius_m, separation_m)
    heights_m = positions[:, 2]
    remaining = np.ones(positions.shape[0], dtype=bool)
    waves: list[np.ndarray] = []
    while remaining.any():
        live = remaining[first] & remaining[second]
        first, second = first[live], second[live]
        candidates = remaining.copy()
        if lower_first:
            candidates[second[heights_m[first] < heights_m[second]]] = False
            candidates[first[heights_m[second] < heights_m[first]]] = False
        chosen = maximal_independent(candidates, first, second)
        waves.append(np.flatnonzero(chosen).astype(np.int64))
        remaining &= ~chosen
    return waves


def takeoff_waves(positions_m: np.ndarray, column_radius_m: float, separation_m: float) -> list[np.ndarray]:
    """:func:`plan_waves` for a takeoff (no order between conflicting vehicles)."""
    return plan_waves(positions_m, column_radius_m, separation_m, lower_first=False)


def landing_waves(positions_m: np.ndarray, column_radius_m: float, separation_m: float) -> list[np.ndarray]:
    """:func:`plan_waves` for a landing: the lower of a conflicting pair lands first."""
    return plan_waves(positions_m, column_radius_m, separation_m, lower_first=True)
