"""Dense reference: ``gcs/safety/separation.py`` as it was with ``(N, N)`` pair arrays (commit 95c885d), frozen.

Separation monitor: warns when a pair comes closer than the separation distance.

Monitors every pair with at least one airborne vehicle (two vehicles parked
side by side are no concern). A pair enters the close state below
``separation_m`` and leaves it above ``separation_m + hysteresis_m``, so a
pair hovering at the threshold does not flood the log; a warning is emitted
on entry only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.safety.events import SeparationWarning


@dataclass(frozen=True)
class SeparationResult:
    close_pairs: np.ndarray  # (N, N) symmetric bool
    min_separation_m: float  # of the flight so far
    events: tuple[SeparationWarning, ...]


def pair_distances_m(positions_m: np.ndarray) -> np.ndarray:
    """``(N, N)`` distances; NaN where a position is unknown; +inf on the diagonal."""
    offsets = positions_m[:, None, :] - positions_m[None, :, :]
    distances = np.sqrt(np.sum(offsets * offsets, axis=-1))
    np.fill_diagonal(distances, np.inf)
    return distances


@dataclass(frozen=True)
class SeparationMonitor:
    separation_m: float
    hysteresis_m: float = 0.0

    def update(
        self,
        positions_m: np.ndarray,
        airborne: np.ndarray,
        previous_close: np.ndarray,
        previous_min_m: float,
        vehicle_ids: tuple[str, ...],
        time_s: float,
    ) -> SeparationResult:
        distances = pair_distances_m(positions_m)
        monitored = (airborne[:, None] | airborne[None, :]) & np.isfinite(distances)
        close = np.where(previous_close, distances <= self.separation_m + self.hysteresis_m, distances < self.separation_m)
        close &= monitored
        entering = np.triu(close & ~previous_close, k=1)
        firsts, seconds = np.nonzero(entering)
        events = tuple(
            SeparationWarning(
                time_s,
                vehicle_ids[first],
                f"{vehicle_ids[first]} and {vehicle_ids[second]} are {distances[first, second]:.3f} m apart, "
                f"closer than the separation distance {self.separation_m:.3f} m",
                other_id=vehicle_ids[second],
                distance_m=float(distances[first, second]),
            )
            for first, second in zip(firsts.tolist(), seconds.tolist(), strict=True)
        )
        closest = float(distances[monitored].min(initial=np.inf))
        return SeparationResult(close, min(previous_min_m, closest), events)
