"""Closest approach of pairs moving in straight lines between two samples.

Used to count crashes without missing a pair that passes through contact
between samples: the minimum centre distance over the step is checked, not
only the distances at its ends.
"""

from __future__ import annotations

import numpy as np

from sim.kernel.arrays import per_component
from sim.kernel.neighbours import squared_norm

CONTACT_END_MARGIN_M = 1e-9
"""Rounding allowance: a pair in contact at the end of a step has a closest approach below contact plus this."""


def closest_approach_m(offset_start_m: np.ndarray, offset_end_m: np.ndarray) -> np.ndarray:
    """Minimum of ``|d(s)|`` over ``s`` in [0, 1] for ``d(s) = d0 + s (d1 - d0)``.

    ``offset_start_m`` and ``offset_end_m`` are pair offsets ``(..., 3)`` at
    the start and end of the step; returns ``(...)``.
    """
    d0 = np.asarray(offset_start_m, dtype=float)
    d1 = np.asarray(offset_end_m, dtype=float)
    change = d1 - d0
    change_sq = squared_norm(change)
    along = d0[..., 0] * change[..., 0] + d0[..., 1] * change[..., 1] + d0[..., 2] * change[..., 2]
    s = np.minimum(np.maximum(-along / np.where(change_sq > 0, change_sq, 1.0), 0.0), 1.0)
    closest = np.where(per_component(s >= 1.0), d1, d0 + per_component(s) * change)
    return np.sqrt(squared_norm(closest))


def contact_onsets(
    offset_start_m: np.ndarray,
    offset_end_m: np.ndarray,
    contact_distance_m: np.ndarray | float,
    pair_keys: np.ndarray,
    previous_contact_keys: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One step of crash counting for pairs ``(P,)``: the definition used everywhere.

    A crash is a *contact onset*: over the step the pair's centres come
    closer than ``contact_distance_m`` (the sum of the radii), checked along
    straight-line motion, and the pair was not in contact at the start.
    ``previous_contact_keys`` is sorted (as returned).

    Returns ``(onset, closest_m, contact_keys)``: which pairs crashed this
    step, each pair's closest approach, and the sorted keys of the pairs in
    contact at the end of the step (the next call's ``previous_contact_keys``).
    """
    closest = closest_approach_m(offset_start_m, offset_end_m)
    contact = np.asarray(contact_distance_m, dtype=float)
    # Only pairs that came within contact can be in contact at the end (the closest approach is at most the end distance).
    near = np.flatnonzero(closest < contact + CONTACT_END_MARGIN_M)
    near_contact = contact if contact.ndim == 0 else contact[near]
    end = np.asarray(offset_end_m, dtype=float)[near]
    near_keys = np.asarray(pair_keys)[near]
    touched = closest[near] < near_contact
    onset = np.zeros(closest.shape, dtype=bool)
    onset[near[touched & ~_sorted_contains(previous_contact_keys, near_keys)]] = True
    return onset, closest, np.sort(near_keys[np.sqrt(squared_norm(end)) < near_contact])


def _sorted_contains(sorted_keys: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """Which of ``keys`` are in the sorted array ``sorted_keys`` (a binary search each)."""
    if not len(sorted_keys) or not len(keys):
        return np.zeros(len(keys), dtype=bool)
    index = np.minimum(np.searchsorted(sorted_keys, keys), len(sorted_keys) - 1)
    return np.asarray(sorted_keys)[index] == keys
