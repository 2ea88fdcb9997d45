"""Per-body tracking state as arrays: the hub's vectorised core.

One row per rigid body (a *slot*); row 0 is a sentinel that never holds a
pose (NaN position, never received), used for vehicles without a body yet.
:meth:`BodyTable.accept` applies the ordering and jump checks to a batch of
decoded poses and updates state and statistics with numpy, O(1) memory per
body however long the run.

A batch may hold several poses of one body (a backlog); they are taken in
arrival order, in *rounds*: round r holds every body's r-th pose, so within
a round each body appears once and the checks compare with the state left
by the previous round.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mocap.schema import SEQUENCE_MODULUS

_HALF_SEQUENCE = SEQUENCE_MODULUS // 2

#: Outcome codes of :meth:`BodyTable.accept`.
ACCEPTED, OUT_OF_ORDER, JUMP = 0, 1, 2


@dataclass(frozen=True)
class _Column:
    """How one per-body array is laid out: trailing shape, dtype and the value of an empty row."""

    shape: tuple[int, ...]
    dtype: type
    fill: float | int | bool

    def filled(self, capacity: int) -> np.ndarray:
        return np.full((capacity, *self.shape), self.fill, dtype=self.dtype)


_COLUMNS: dict[str, _Column] = {
    "has_pose": _Column((), bool, False),
    "stamp_ns": _Column((), np.int64, 0),
    "position_m": _Column((3,), np.float64, np.nan),
    "orientation_wxyz": _Column((4,), np.float64, np.nan),
    "quality": _Column((), np.float64, np.nan),
    "seq": _Column((), np.int64, 0),
    "receive_s": _Column((), np.float64, -np.inf),
    "accepted": _Column((), np.int64, 0),
    "rejected": _Column((), np.int64, 0),
    "lost": _Column((), np.int64, 0),
    "interval_count": _Column((), np.int64, 0),
    "interval_mean_s": _Column((), np.float64, np.nan),
    "interval_var_s2": _Column((), np.float64, 0.0),
    "latency_count": _Column((), np.int64, 0),
    "latency_sum_s": _Column((), np.float64, 0.0),
    "latency_max_s": _Column((), np.float64, -np.inf),
}


@dataclass
class BodyColumns:
    """One array per tracked quantity, one row per slot (see :data:`_COLUMNS` for shapes and fills)."""

    has_pose: np.ndarray
    stamp_ns: np.ndarray
    position_m: np.ndarray
    orientation_wxyz: np.ndarray
    quality: np.ndarray
    seq: np.ndarray
    receive_s: np.ndarray
    accepted: np.ndarray
    rejected: np.ndarray
    lost: np.ndarray
    interval_count: np.ndarray
    interval_mean_s: np.ndarray
    interval_var_s2: np.ndarray
    latency_count: np.ndarray
    latency_sum_s: np.ndarray
    latency_max_s: np.ndarray

    @classmethod
    def filled(cls, capacity: int) -> BodyColumns:
        """Every row empty (no pose, statistics at their starting values)."""
        return cls(**{name: column.filled(capacity) for name, column in _COLUMNS.items()})

    def grown(self, capacity: int) -> BodyColumns:
        """A copy with ``capacity`` rows: the existing rows kept, the new ones empty."""
        grown = BodyColumns.filled(capacity)
        for name in _COLUMNS:
            old: np.ndarray = getattr(self, name)
            getattr(grown, name)[: old.shape[0]] = old
        return grown


class BodyTable:
    """State and running statistics of every tracked body, one row per slot."""

    def __init__(self, *, max_speed_mps: float, jump_tolerance_m: float, rate_alpha: float, capacity: int = 8) -> None:
        self.max_speed_mps = max_speed_mps
        self.jump_tolerance_m = jump_tolerance_m
        self.rate_alpha = rate_alpha
        self.size = 1  # the sentinel
        self.capacity = max(capacity, 2)
        self.columns = BodyColumns.filled(self.capacity)

    def add(self) -> int:
        """A new slot for a body; arrays grow by doubling."""
        if self.size == self.capacity:
            self.capacity *= 2
            self.columns = self.columns.grown(self.capacity)
        slot = self.size
        self.size += 1
        return slot

    def accept(
        self,
        slots: np.ndarray,
        stamp_ns: np.ndarray,
        positions_m: np.ndarray,
        orientations_wxyz: np.ndarray,
        quality: np.ndarray,
        seq: np.ndarray,
        receive_s: np.ndarray,
    ) -> np.ndarray:
        """Check and take a batch of poses (arrival order); returns outcome codes (M,)."""
        count = slots.shape[0]
        outcome = np.zeros(count, dtype=np.int8)
        if count == 0:
            return outcome
        if count == 1 or len(set(slots.tolist())) == count:
            rounds = [np.arange(count)]
        else:
            order = np.argsort(slots, kind="stable")
            ordered = slots[order]
            first = np.ones(count, dtype=bool)
            first[1:] = ordered[1:] != ordered[:-1]
            group_start = np.maximum.accumulate(np.where(first, np.arange(count), 0))
            occurrence = np.empty(count, dtype=np.intp)
            occurrence[order] = np.arange(count) - group_start
            top = int(occurrence.max())
            rounds = [np.arange(count)] if top == 0 else [np.flatnonzero(occurrence == r) for r in range(top + 1)]
        for index in rounds:
            outcome[index] = self._accept_round(
                slots[index], stamp_ns[index], positions_m[index], orientations_wxyz[index], quality[index], seq[index], receive_s[index]
            )
        return outcome

    def _accept_round(
        self,
        s: np.ndarray,
        stamp_ns: np.ndarray,
        positions_m: np.ndarray,
        orientations_wxyz: np.ndarray,
        quality: np.ndarray,
        seq: np.ndarray,
        receive_s: np.ndarray,
    ) -> np.ndarray:
        """One round: every slot in ``s`` is distinct."""
        c = self.columns
        has = c.has_pose[s]
        dt_s = (stamp_ns - c.stamp_ns[s]) * 1e-9
        out_of_order = has & (dt_s <= 0.0)
        step_m = positions_m - c.position_m[s]
        distance_m = np.sqrt(np.einsum("ij,ij->i", step_m, step_m))
        jump = has & ~out_of_order & (distance_m > self.max_speed_mps * dt_s + self.jump_tolerance_m)
        outcome = np.where(out_of_order, OUT_OF_ORDER, np.where(jump, JUMP, ACCEPTED)).astype(np.int8)
        ok = outcome == ACCEPTED
        if not ok.all():
            c.rejected[s[~ok]] += 1
        a = s[ok]
        if a.size == 0:
            return outcome
        had = has[ok]
        seq_a = seq[ok]
        gap = (seq_a - c.seq[a]) % SEQUENCE_MODULUS
        c.lost[a] += np.where(had & (gap > 1) & (gap < _HALF_SEQUENCE), gap - 1, 0)
        self._add_intervals(a[had], receive_s[ok][had] - c.receive_s[a[had]])
        c.has_pose[a] = True
        c.stamp_ns[a] = stamp_ns[ok]
        c.position_m[a] = positions_m[ok]
        c.orientation_wxyz[a] = orientations_wxyz[ok]
        c.quality[a] = quality[ok]
        c.seq[a] = seq_a
        c.receive_s[a] = receive_s[ok]
        c.accepted[a] += 1
        return outcome

    def _add_intervals(self, s: np.ndarray, interval_s: np.ndarray) -> None:
        """Exponentially weighted mean and variance of arrival intervals (distinct slots)."""
        c = self.columns
        if s.size == 0:
            return
        alpha = self.rate_alpha
        first = c.interval_count[s] == 0
        mean = c.interval_mean_s[s]
        diff = interval_s - mean
        increment = alpha * diff
        c.interval_mean_s[s] = np.where(first, interval_s, mean + increment)
        c.interval_var_s2[s] = np.where(first, 0.0, (1.0 - alpha) * (c.interval_var_s2[s] + diff * increment))
        c.interval_count[s] += 1

    def record_latency(self, slots: np.ndarray, latency_s: np.ndarray) -> None:
        """Per-body latency sums and maxima (slots may repeat)."""
        c = self.columns
        np.add.at(c.latency_count, slots, 1)
        np.add.at(c.latency_sum_s, slots, latency_s)
        np.maximum.at(c.latency_max_s, slots, latency_s)
