"""Downdraft exclusion: no vehicle may fly in the column under another.

A pair (a, b) is *in violation* when b is in a's column: horizontal distance
``< radius_m`` and ``0 < z_a - z_b < vertical_m``.

What :meth:`DowndraftFilter.apply` guarantees, predicting every vehicle with
constant velocity over one period (``x + v * period``): a pair not in
violation now is not in violation at the prediction, as far as the steered
vehicles' setpoints decide it (obstacles are predicted with their measured
velocity; one that moves into a steered vehicle's way can only be met by
stopping, which is best effort). A pair already in violation is separated
sideways: its steered members move horizontally away from each other's axis
at the escape speed, the upper one never descends and the lower one never
climbs. Every result stays within the geofence bounds it is given.

How: (1) escape setpoints for vehicles in violation; (2) rounds of: find
pairs the prediction would put into violation, add for each a linear
constraint that keeps it out, enforce all constraints together with the
geofence box; (3) last resort, bounded by N passes: zero the setpoints of
steered vehicles in any pair still predicted to enter violation (zero
velocity keeps an outside pair outside and a vehicle inside the fence).

The constraint for a pair keeps one of the conditions that make it safe now:
horizontal distance ``>= radius_m`` (the relative radial velocity may not
close the gap to the radius within the period; sufficient because
``|h + d| >= |h| + d . h/|h|``), or vertical distance ``>= vertical_m`` (the
vertical gap may not close below ``vertical_m``), or equal heights (no
relative vertical motion). When both hold, the one needing the smaller change
is kept. Between two steered vehicles the allowance (how much of the gap may
close) is shared in proportion to how fast each closes it; against an
obstacle the steered vehicle takes it all.

Pairs, and why none is missed. No ``(N, N)`` array is built: the work is on
lists of pairs (:mod:`gcs.safety.pairs`). A pair in violation is less than the
column's diagonal ``D = hypot(radius_m, vertical_m)`` apart. Two lists are used:

* *near pairs*, found by the supervisor at the current positions within at
  least ``D``: every pair in violation now is one of them.
* *reach pairs* (:meth:`DowndraftFilter.reach_pairs`): every pair with at
  least one steered vehicle that the prediction could put in violation. Let
  ``s`` be the larger of ``max_speed_mps`` and the fastest setpoint the filter
  is given: no steered setpoint it ever predicts with is faster, because
  escape setpoints are clipped to ``max_speed_mps``, projecting onto a
  constraint half-plane or clipping to the geofence box (convex sets that
  hold zero) never lengthens a setpoint, and the last resort only shortens or
  zeroes. When no obstacle moves faster than ``s`` either, each vehicle's
  prediction is within ``s period`` of its position, so a pair the prediction
  puts in violation (less than ``D`` apart there) is less than
  ``D + 2 s period`` apart now: the supervisor then asks for near pairs within
  that radius (:meth:`DowndraftFilter.near_radius_m`) and they hold the reach
  pairs too. Otherwise a second search runs on *anchors*: a steered vehicle's
  position, an obstacle's prediction ``x + v period``. A steered prediction is
  within ``s period`` of its anchor and an obstacle's is its anchor, so the
  anchors of a pair entering violation are less than ``D + 2 s period``
  apart, and one fast obstacle (say, a link-lost vehicle drifting) does not
  widen the search for everybody. Pairs of two obstacles are never
  constrained, so they are left out. Both radii are widened by a relative
  1e-9 against rounding.

Constraints live on *entries*: a directed pair ``(row, other)`` whose
constraint restricts the row vehicle because of the other one; a pair with
two steered vehicles has two entries. Entries are kept sorted by
``row * N + other`` and every per-vehicle reduction over them (the most
violated constraint, the tightest vertical bound) is a segment reduction, so
the results are the very numbers an all-pairs computation gives.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.safety.limits import clip_norm
from gcs.safety.pairs import Pairs, pair_keys, pairs_within

_DIRECTION_EPS_M = 1e-9
_GAP_EPS_M = 1e-9  # constraints aim this far inside the safe side, against rounding
_REACH_RELATIVE_MARGIN = 1e-9  # widens the reach against rounding in positions and predictions


@dataclass(frozen=True)
class Column:
    """The exclusion column under every vehicle."""

    radius_m: float
    vertical_m: float

    @property
    def diagonal_m(self) -> float:
        """No pair farther apart than this (3-D distance) is in violation."""
        return float(np.hypot(self.radius_m, self.vertical_m))


@dataclass(frozen=True)
class EntryGeometry:
    """Offsets of directed pairs ``(row, other)``, both positions known."""

    row: np.ndarray  # (E,) int64
    other: np.ndarray  # (E,) int64
    offset_xy_m: np.ndarray  # (E, 2): xy_row - xy_other
    horizontal_m: np.ndarray  # (E,)
    height_m: np.ndarray  # (E,): z_row - z_other


def entry_geometry(positions_m: np.ndarray, row: np.ndarray, other: np.ndarray) -> EntryGeometry:
    offset_xy = positions_m[row, :2] - positions_m[other, :2]
    horizontal = np.hypot(offset_xy[:, 0], offset_xy[:, 1])
    height = positions_m[row, 2] - positions_m[other, 2]
    return EntryGeometry(row, other, offset_xy, horizontal, height)


def directed_entries(pairs: Pairs, row_ok: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The entries ``(row, other)`` of the pairs whose row vehicle has ``row_ok``, sorted by key."""
    forward = row_ok[pairs.first]
    backward = row_ok[pairs.second]
    row = np.concatenate([pairs.first[forward], pairs.second[backward]])
    other = np.concatenate([pairs.second[forward], pairs.first[backward]])
    order = np.argsort(pair_keys(row, other, pairs.count), kind="stable")
    return row[order], other[order]


def _below(horizontal_m: np.ndarray, height_m: np.ndarray, column: Column) -> np.ndarray:
    return (horizontal_m < column.radius_m) & (height_m > 0.0) & (height_m < column.vertical_m)


def violating(positions_m: np.ndarray, pairs: Pairs, column: Column) -> np.ndarray:
    """``(P,)`` bool: the pairs in violation, either way round; non-finite positions are in none."""
    first_positions = positions_m[pairs.first]
    second_positions = positions_m[pairs.second]
    known = np.all(np.isfinite(first_positions), axis=1) & np.all(np.isfinite(second_positions), axis=1)
    offset_xy = first_positions[:, :2] - second_positions[:, :2]
    horizontal = np.hypot(offset_xy[:, 0], offset_xy[:, 1])
    height = first_positions[:, 2] - second_positions[:, 2]
    reverse_height = second_positions[:, 2] - first_positions[:, 2]
    return known & (_below(horizontal, height, column) | _below(horizontal, reverse_height, column))


def violating_pairs(positions_m: np.ndarray, column: Column) -> Pairs:
    """Every pair of the given positions in violation."""
    near = pairs_within(positions_m, column.diagonal_m)
    return near.select(violating(positions_m, near, column))


def centre_directions(positions_m: np.ndarray, centre_xy_m: np.ndarray) -> np.ndarray:
    """``(N, 2)`` unit vectors from every vehicle toward the fence centre (east at the centre)."""
    xy = np.where(np.isfinite(positions_m[:, :2]), positions_m[:, :2], centre_xy_m)
    to_centre = centre_xy_m - xy
    to_centre_norm = np.hypot(to_centre[:, 0], to_centre[:, 1])[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(to_centre_norm > _DIRECTION_EPS_M, to_centre / to_centre_norm, np.array([1.0, 0.0]))


def outward_directions(geometry: EntryGeometry, centre_direction: np.ndarray) -> np.ndarray:
    """``(E, 2)`` unit vectors pointing from the other vehicle's vertical axis toward the row vehicle.

    Antisymmetric over the two entries of a pair. Where two vehicles share an
    axis the lower one heads for the fence centre and the upper one the other way.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        unit = geometry.offset_xy_m / geometry.horizontal_m[:, None]
    height = geometry.height_m
    row_is_lower = (height < 0.0) | ((height == 0.0) & (geometry.row < geometry.other))
    fallback = np.where(row_is_lower[:, None], centre_direction[geometry.row], -centre_direction[geometry.other])
    degenerate = geometry.horizontal_m <= _DIRECTION_EPS_M
    return np.where(degenerate[:, None], fallback, unit)


def _radial(v_xy: np.ndarray, normals: np.ndarray) -> np.ndarray:
    return np.einsum("pk,pk->p", v_xy, normals)


@dataclass(frozen=True)
class RowSegments:
    """Runs of equal ``rows`` in an array sorted by row: per-vehicle reductions over entries."""

    rows: np.ndarray  # (S,) the vehicle of each run
    starts: np.ndarray  # (S,) first entry of each run
    lengths: np.ndarray  # (S,)

    @classmethod
    def of(cls, rows: np.ndarray) -> RowSegments:
        if rows.size == 0:
            empty = np.empty(0, dtype=np.int64)
            return cls(empty, empty, empty)
        starts = np.flatnonzero(np.concatenate([[True], rows[1:] != rows[:-1]]))
        lengths = np.diff(np.append(starts, rows.size))
        return cls(rows[starts], starts, lengths)

    def per_vehicle(self, ufunc: np.ufunc, values: np.ndarray, count: int, initial: float) -> np.ndarray:
        """``(count,)``: ``ufunc`` over each vehicle's entries and ``initial`` (``initial`` where none)."""
        result = np.full(count, initial)
        if self.rows.size:
            result[self.rows] = ufunc(initial, ufunc.reduceat(values, self.starts))
        return result

    def first_argmin(self, values: np.ndarray) -> np.ndarray:
        """``(S,)`` index of each run's smallest value, the first one on ties (NaN counts as smallest)."""
        minimum = np.repeat(np.minimum.reduceat(values, self.starts), self.lengths)
        at_minimum = (values == minimum) | (np.isnan(values) & np.isnan(minimum))
        candidates = np.where(at_minimum, np.arange(values.size), values.size)
        return np.minimum.reduceat(candidates, self.starts)


def _allowance_share(row_closing: np.ndarray, other_closing: np.ndarray, other_steered: np.ndarray) -> np.ndarray:
    """Row vehicle's share of a pair's closing allowance: in proportion to how
    fast each member closes (half each when neither does); all of it against
    an obstacle. The two shares of a steered pair sum to one."""
    total = row_closing + other_closing
    with np.errstate(divide="ignore", invalid="ignore"):
        proportional = np.where(total > 0.0, row_closing / total, 0.5)
    return np.where(other_steered, proportional, 1.0)


class PairConstraints:
    """Linear constraints on steered vehicles' setpoints, one per entry, accumulated over rounds.

    Entry e restricts vehicle ``row[e]``: ``v_xy . normal[e] >= bound[e]`` where
    ``half_plane[e]``, and ``z_low[e] <= v_z <= z_high[e]``. Every bound admits
    zero. Entries stay sorted by ``row * N + other``.
    """

    def __init__(self, vehicle_count: int) -> None:
        self.vehicle_count = int(vehicle_count)
        self.row = np.empty(0, dtype=np.int64)
        self.other = np.empty(0, dtype=np.int64)
        self.normal = np.empty((0, 2))
        self.half_plane = np.empty(0, dtype=bool)
        self.bound_mps = np.empty(0)
        self.z_low_mps = np.empty(0)
        self.z_high_mps = np.empty(0)

    @property
    def size(self) -> int:
        return int(self.row.size)

    def add(
        self,
        row: np.ndarray,
        other: np.ndarray,
        normal: np.ndarray,
        half_plane: np.ndarray,
        bound_mps: np.ndarray,
        z_low_mps: np.ndarray,
        z_high_mps: np.ndarray,
    ) -> None:
        """Add entries (each pair is constrained once, so no entry is added twice)."""
        self.row = np.concatenate([self.row, row])
        self.other = np.concatenate([self.other, other])
        self.normal = np.concatenate([self.normal, normal])
        self.half_plane = np.concatenate([self.half_plane, half_plane])
        self.bound_mps = np.concatenate([self.bound_mps, bound_mps])
        self.z_low_mps = np.concatenate([self.z_low_mps, z_low_mps])
        self.z_high_mps = np.concatenate([self.z_high_mps, z_high_mps])
        order = np.argsort(pair_keys(self.row, self.other, self.vehicle_count), kind="stable")
        for name in ("row", "other", "normal", "half_plane", "bound_mps", "z_low_mps", "z_high_mps"):
            setattr(self, name, getattr(self, name)[order])

    def add_escaping(self, geometry: EntryGeometry, normals: np.ndarray) -> None:
        """Entries of pairs in violation (steered rows): no horizontal closing, no vertical closing."""
        size = geometry.row.size
        self.add(
            geometry.row,
            geometry.other,
            normals,
            np.ones(size, dtype=bool),
            np.zeros(size),
            np.where(geometry.height_m > 0.0, 0.0, -np.inf),
            np.where(geometry.height_m < 0.0, 0.0, np.inf),
        )

    def add_preserving(
        self,
        geometry: EntryGeometry,
        normals: np.ndarray,
        column: Column,
        predicted_mps: np.ndarray,
        steered: np.ndarray,
        period_s: float,
    ) -> None:
        """Entries (steered rows) of pairs outside now but predicted inside: keep one safe condition."""
        a, b = geometry.row, geometry.other
        if a.size == 0:
            return
        horizontal = geometry.horizontal_m
        height = geometry.height_m
        level = height == 0.0
        horizontal_ok = horizontal >= column.radius_m
        vertical_ok = (np.abs(height) >= column.vertical_m) | level

        row_radial = np.sum(predicted_mps[a, :2] * normals, axis=1)
        other_radial_now = np.sum(predicted_mps[b, :2] * normals, axis=1)
        row_z, other_z_now = predicted_mps[a, 2], predicted_mps[b, 2]
        side = np.sign(height)
        horizontal_gap_m = np.maximum(horizontal - column.radius_m - _GAP_EPS_M, 0.0)
        vertical_gap_m = np.maximum(np.abs(height) - column.vertical_m - _GAP_EPS_M, 0.0)
        horizontal_deficit = np.maximum(-horizontal_gap_m / period_s - (row_radial - other_radial_now), 0.0)
        vertical_deficit = np.where(
            level,
            np.abs(row_z - other_z_now),
            np.maximum(-vertical_gap_m / period_s - side * (row_z - other_z_now), 0.0),
        )
        use_horizontal = horizontal_ok & (~vertical_ok | (horizontal_deficit <= vertical_deficit))
        use_vertical = vertical_ok & ~use_horizontal

        other_steered = steered[b]
        other_radial = np.where(other_steered, 0.0, other_radial_now)
        other_z = np.where(other_steered, 0.0, other_z_now)
        horizontal_share = _allowance_share(np.maximum(-row_radial, 0.0), np.maximum(other_radial_now, 0.0), other_steered)
        vertical_share = _allowance_share(np.maximum(-side * row_z, 0.0), np.maximum(side * other_z_now, 0.0), other_steered)

        bound = np.where(use_horizontal, np.minimum(other_radial - horizontal_gap_m * horizontal_share / period_s, 0.0), 0.0)
        upper = use_vertical & ((height > 0.0) | level)
        lower = use_vertical & ((height < 0.0) | level)
        low = np.where(level, 0.0, np.minimum(other_z - vertical_gap_m * vertical_share / period_s, 0.0))
        high = np.where(level, 0.0, np.maximum(other_z + vertical_gap_m * vertical_share / period_s, 0.0))
        self.add(a, b, normals, use_horizontal, bound, np.where(upper, low, -np.inf), np.where(lower, high, np.inf))

    def velocity_box(self, box_low: np.ndarray, box_high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The geofence box tightened on z by the vertical constraints (still admits zero)."""
        low = box_low.copy()
        high = box_high.copy()
        segments = RowSegments.of(self.row)
        count = low.shape[0]
        low[:, 2] = np.maximum(low[:, 2], segments.per_vehicle(np.maximum, self.z_low_mps, count, -np.inf))
        high[:, 2] = np.minimum(high[:, 2], segments.per_vehicle(np.minimum, self.z_high_mps, count, np.inf))
        return low, high

    def slack(self, v_mps: np.ndarray) -> np.ndarray:
        """``(E,)``: how far each entry's half-plane constraint is satisfied (+inf where it has none)."""
        return np.where(self.half_plane, _radial(v_mps[self.row, :2], self.normal) - self.bound_mps, np.inf)

    def enforce(self, v_mps: np.ndarray, box_low: np.ndarray, box_high: np.ndarray, iterations: int) -> np.ndarray:
        """Setpoints satisfying every constraint and the box, close to ``v_mps``.

        A few rounds of projection onto each vehicle's most violated half-plane
        and clipping to the box; then each vehicle still outside its feasible
        set is scaled toward zero just enough (the set is convex and holds zero).
        """
        low, high = self.velocity_box(box_low, box_high)
        v = np.clip(v_mps, low, high)
        planes = np.flatnonzero(self.half_plane)
        rows, normals, bounds = self.row[planes], self.normal[planes], self.bound_mps[planes]
        segments = RowSegments.of(rows)
        for _ in range(iterations if planes.size else 0):
            slack = _radial(v[rows, :2], normals) - bounds
            worst = segments.first_argmin(slack)
            worst_slack = slack[worst]
            violated = worst_slack < 0.0
            if not violated.any():
                break
            pushed = segments.rows[violated]
            v[pushed, :2] += (-worst_slack[violated])[:, None] * normals[worst[violated]]
            v = np.clip(v, low, high)
        return v * self._feasible_fraction(v, low, high, rows, normals, bounds, segments)[:, None]

    @staticmethod
    def _feasible_fraction(
        v: np.ndarray,
        low: np.ndarray,
        high: np.ndarray,
        rows: np.ndarray,
        normals: np.ndarray,
        bounds: np.ndarray,
        segments: RowSegments,
    ) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            axis_fraction = np.where(v > high, high / v, np.where(v < low, low / v, 1.0))
            row_radial = _radial(v[rows, :2], normals)
            broken = row_radial < bounds
            plane_fraction = np.where(broken, bounds / row_radial, 1.0)
        plane_minimum = segments.per_vehicle(np.minimum, plane_fraction, v.shape[0], 1.0)
        fraction = np.minimum(axis_fraction.min(axis=1, initial=1.0), plane_minimum)
        return np.clip(np.nan_to_num(fraction, nan=0.0), 0.0, 1.0)


def escape_setpoints(
    v_mps: np.ndarray,
    geometry: EntryGeometry,
    normals: np.ndarray,
    escape_speed_mps: float,
    max_speed_mps: float,
) -> np.ndarray:
    """Setpoints that move every steered vehicle in violation sideways out of it.

    ``geometry`` and ``normals`` are the entries of the pairs in violation
    with a steered row, sorted by key. The horizontal setpoint points away
    from the partners' axes (the mean of the outward directions) at the escape
    speed or faster, if the request already was; the vertical setpoint keeps
    the request except any motion toward a partner.
    """
    rows = geometry.row
    if rows.size == 0:
        return v_mps
    count = v_mps.shape[0]
    escaping = np.zeros(count, dtype=bool)
    escaping[rows] = True
    push = np.stack([np.bincount(rows, weights=normals[:, axis], minlength=count) for axis in range(2)], axis=1)
    push_norm = np.hypot(push[:, 0], push[:, 1])[:, None]
    segments = RowSegments.of(rows)
    single = np.zeros((count, 2))
    single[segments.rows] = normals[segments.starts]  # the first partner's direction
    with np.errstate(divide="ignore", invalid="ignore"):
        direction = np.where(push_norm > _DIRECTION_EPS_M, push / push_norm, single)
    radial = np.sum(v_mps[:, :2] * direction, axis=1)
    speed = np.maximum(radial, escape_speed_mps)
    above_a_partner = np.zeros(count, dtype=bool)
    above_a_partner[rows[geometry.height_m > 0.0]] = True
    below_a_partner = np.zeros(count, dtype=bool)
    below_a_partner[rows[geometry.height_m < 0.0]] = True
    vertical = v_mps[:, 2]
    vertical = np.where(above_a_partner, np.maximum(vertical, 0.0), vertical)
    vertical = np.where(below_a_partner, np.minimum(vertical, 0.0), vertical)
    escaped = np.concatenate([direction * speed[:, None], vertical[:, None]], axis=1)
    escaped = clip_norm(escaped, max_speed_mps)
    return np.where(escaping[:, None], escaped, v_mps)


@dataclass(frozen=True)
class DowndraftFilter:
    """Applies the exclusion to a tick's setpoints (see the module docstring)."""

    column: Column
    period_s: float
    escape_speed_mps: float
    max_speed_mps: float
    max_rounds: int = 8
    projection_iterations: int = 4

    def speed_bound_mps(self, v_mps: np.ndarray, steered: np.ndarray) -> float:
        """``s``: no steered setpoint the filter predicts with is faster (module docstring)."""
        speeds = np.linalg.norm(v_mps[steered], axis=1)
        return max(self.max_speed_mps, float(speeds.max(initial=0.0)))

    def _reach_m(self, speed_bound_mps: float, points_m: np.ndarray) -> float:
        """``D + 2 s period``, widened a little against rounding at the points' scale."""
        finite = np.isfinite(points_m)
        scale_m = 1.0 + float(np.abs(points_m[finite]).max(initial=0.0))
        reach_m = (self.column.diagonal_m + 2.0 * speed_bound_mps * self.period_s) * (1.0 + _REACH_RELATIVE_MARGIN)
        return reach_m + _REACH_RELATIVE_MARGIN * scale_m

    @staticmethod
    def _obstacles_keep_up(speed_bound_mps: float, positions_m: np.ndarray, obstacle_v_mps: np.ndarray, steered: np.ndarray) -> bool:
        """No obstacle with a known position moves faster than the steered speed bound."""
        obstacles = ~steered & np.all(np.isfinite(positions_m), axis=1)
        fastest = float(np.linalg.norm(obstacle_v_mps[obstacles], axis=1).max(initial=0.0))
        return fastest <= speed_bound_mps

    def near_radius_m(self, v_mps: np.ndarray, positions_m: np.ndarray, obstacle_v_mps: np.ndarray, steered: np.ndarray) -> float:
        """The radius of near pairs that serve the whole filter this tick.

        ``D + 2 s period`` when no obstacle outruns ``s`` (the near pairs then
        hold the reach pairs too), ``D`` otherwise (the reach pairs then come
        from a search around the obstacles' predictions).
        """
        speed_bound = self.speed_bound_mps(v_mps, steered)
        if self._obstacles_keep_up(speed_bound, positions_m, obstacle_v_mps, steered):
            return self._reach_m(speed_bound, positions_m)
        return self.column.diagonal_m

    def reach_pairs(
        self, v_mps: np.ndarray, positions_m: np.ndarray, obstacle_v_mps: np.ndarray, steered: np.ndarray, near_pairs: Pairs
    ) -> Pairs:
        """Every pair with a steered vehicle the prediction could put in violation this tick (module docstring)."""
        speed_bound = self.speed_bound_mps(v_mps, steered)
        if self._obstacles_keep_up(speed_bound, positions_m, obstacle_v_mps, steered) and near_pairs.radius_m >= self._reach_m(
            speed_bound, positions_m
        ):
            pairs = near_pairs
        else:
            anchors = np.where(steered[:, None], positions_m, positions_m + obstacle_v_mps * self.period_s)
            pairs = pairs_within(anchors, self._reach_m(speed_bound, anchors))
        return pairs.select(steered[pairs.first] | steered[pairs.second])

    def apply(
        self,
        v_mps: np.ndarray,
        positions_m: np.ndarray,
        obstacle_v_mps: np.ndarray,
        steered: np.ndarray,
        box_low: np.ndarray,
        box_high: np.ndarray,
        centre_xy_m: np.ndarray,
        near_pairs: Pairs,
    ) -> np.ndarray:
        """Filtered setpoints ``(N, 3)``; rows of vehicles not steered are returned unchanged.

        ``obstacle_v_mps`` predicts the vehicles not steered; ``box_low`` and
        ``box_high`` are the geofence velocity bounds of every vehicle;
        ``near_pairs`` are the pairs of the current positions within at least
        :attr:`Column.diagonal_m`.
        """
        if not steered.any():
            return v_mps
        if near_pairs.radius_m < self.column.diagonal_m:
            raise ValueError(f"near pairs within {near_pairs.radius_m} m do not cover the column diagonal {self.column.diagonal_m} m")
        centre_direction = centre_directions(positions_m, centre_xy_m)
        current = near_pairs.select(
            (steered[near_pairs.first] | steered[near_pairs.second]) & violating(positions_m, near_pairs, self.column)
        )
        escape_geometry = entry_geometry(positions_m, *directed_entries(current, steered))
        escape_normals = outward_directions(escape_geometry, centre_direction)
        v = escape_setpoints(v_mps, escape_geometry, escape_normals, self.escape_speed_mps, self.max_speed_mps)
        constraints = PairConstraints(v.shape[0])
        constraints.add_escaping(escape_geometry, escape_normals)

        reach = self.reach_pairs(v_mps, positions_m, obstacle_v_mps, steered, near_pairs)
        in_violation_now = np.isin(reach.keys, current.keys, assume_unique=True)
        constrained = in_violation_now.copy()  # each pair gets its constraints once
        for _ in range(self.max_rounds):
            predicted = np.where(steered[:, None], v, obstacle_v_mps)
            new = self._entering(positions_m, predicted, reach) & ~constrained
            constrained |= new
            new_geometry = entry_geometry(positions_m, *directed_entries(reach.select(new), steered))
            new_normals = outward_directions(new_geometry, centre_direction)
            constraints.add_preserving(new_geometry, new_normals, self.column, predicted, steered, self.period_s)
            enforced = constraints.enforce(v, box_low, box_high, self.projection_iterations)
            v = np.where(steered[:, None], enforced, v)
            if not new.any():
                break
        return self._stop_remaining(v, positions_m, obstacle_v_mps, steered, reach, in_violation_now)

    def _entering(self, positions_m: np.ndarray, predicted_mps: np.ndarray, reach: Pairs) -> np.ndarray:
        """``(P,)`` bool: reach pairs in violation at the constant-velocity prediction."""
        return violating(positions_m + predicted_mps * self.period_s, reach, self.column)

    def _stop_remaining(
        self,
        v: np.ndarray,
        positions_m: np.ndarray,
        obstacle_v_mps: np.ndarray,
        steered: np.ndarray,
        reach: Pairs,
        in_violation_now: np.ndarray,
    ) -> np.ndarray:
        """Zero steered vehicles of pairs still predicted to enter violation; at most N passes."""
        v = v.copy()
        for _ in range(v.shape[0]):
            predicted = np.where(steered[:, None], v, obstacle_v_mps)
            entering = self._entering(positions_m, predicted, reach) & ~in_violation_now
            moving = steered & np.any(v != 0.0, axis=1)
            entering &= moving[reach.first] | moving[reach.second]
            if not entering.any():
                break
            stopping = np.zeros(v.shape[0], dtype=bool)
            stopping[reach.first[entering]] = True
            stopping[reach.second[entering]] = True
            v[stopping & moving] = 0.0
        return v
