"""Dense reference: ``gcs/safety/downdraft.py`` as it was with ``(N, N)`` pair arrays (commit 95c885d), frozen.

Downdraft exclusion: no vehicle may fly in the column under another.

A pair (a, b) is *in violation* when b is in a's column: horizontal distance
``< radius_m`` and ``0 < z_a - z_b < vertical_m``. All pairwise work is done on
``(N, N)`` arrays indexed ``[a, b]``; a constraint in row ``a`` restricts
vehicle ``a`` because of vehicle ``b``.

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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.safety.limits import clip_norm

_DIRECTION_EPS_M = 1e-9
_GAP_EPS_M = 1e-9  # constraints aim this far inside the safe side, against rounding


@dataclass(frozen=True)
class Column:
    """The exclusion column under every vehicle."""

    radius_m: float
    vertical_m: float


@dataclass(frozen=True)
class PairGeometry:
    """Pairwise offsets of N positions. NaN positions take part in no pair."""

    offset_xy_m: np.ndarray  # (N, N, 2): xy_a - xy_b
    horizontal_m: np.ndarray  # (N, N)
    height_m: np.ndarray  # (N, N): z_a - z_b
    known: np.ndarray  # (N, N) bool: both positions known and a != b


def pair_geometry(positions_m: np.ndarray) -> PairGeometry:
    known = np.all(np.isfinite(positions_m), axis=-1)
    filled = np.where(known[:, None], positions_m, 0.0)
    offset_xy = filled[:, None, :2] - filled[None, :, :2]
    horizontal = np.hypot(offset_xy[..., 0], offset_xy[..., 1])
    height = filled[:, None, 2] - filled[None, :, 2]
    pair_known = known[:, None] & known[None, :]
    np.fill_diagonal(pair_known, False)
    return PairGeometry(offset_xy, horizontal, height, pair_known)


def below_matrix(geometry: PairGeometry, column: Column) -> np.ndarray:
    """``(N, N)`` bool, True at ``[a, b]`` when b is in a's column."""
    return geometry.known & (geometry.horizontal_m < column.radius_m) & (geometry.height_m > 0.0) & (geometry.height_m < column.vertical_m)


def violating_pairs(geometry: PairGeometry, column: Column) -> np.ndarray:
    """``(N, N)`` symmetric bool: the pairs in violation (either way round)."""
    below = below_matrix(geometry, column)
    return below | below.T


def violations_of(positions_m: np.ndarray, column: Column) -> np.ndarray:
    """The violating pairs of the given positions."""
    return violating_pairs(pair_geometry(positions_m), column)


def outward_directions(geometry: PairGeometry, positions_m: np.ndarray, centre_xy_m: np.ndarray) -> np.ndarray:
    """``(N, N, 2)`` unit vectors pointing from b's vertical axis toward a.

    Antisymmetric, zero on the diagonal. Where two vehicles share an axis the lower one heads for the
    fence centre (east when it is at the centre) and the upper one the other way.
    """
    count = geometry.horizontal_m.shape[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        unit = geometry.offset_xy_m / geometry.horizontal_m[..., None]
    xy = np.where(np.isfinite(positions_m[:, :2]), positions_m[:, :2], centre_xy_m)
    to_centre = centre_xy_m - xy
    to_centre_norm = np.hypot(to_centre[:, 0], to_centre[:, 1])[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        centre_direction = np.where(to_centre_norm > _DIRECTION_EPS_M, to_centre / to_centre_norm, np.array([1.0, 0.0]))
    index = np.arange(count)
    row_is_lower = (geometry.height_m < 0.0) | ((geometry.height_m == 0.0) & (index[:, None] < index[None, :]))
    fallback = np.where(row_is_lower[..., None], centre_direction[:, None, :], -centre_direction[None, :, :])
    degenerate = geometry.horizontal_m <= _DIRECTION_EPS_M
    normals = np.where(degenerate[..., None], fallback, unit)
    normals[index, index] = 0.0
    return normals


def _allowance_share(row_closing: np.ndarray, column_closing: np.ndarray, other_steered: np.ndarray) -> np.ndarray:
    """Row vehicle's share of a pair's closing allowance: in proportion to how
    fast each member closes (half each when neither does); all of it against
    an obstacle. The two shares of a steered pair sum to one."""
    total = row_closing + column_closing
    with np.errstate(divide="ignore", invalid="ignore"):
        proportional = np.where(total > 0.0, row_closing / total, 0.5)
    return np.where(other_steered, proportional, 1.0)


class PairConstraints:
    """Linear constraints on steered vehicles' setpoints, accumulated over rounds.

    Row a: ``v_a,xy . normal[a, b] >= bound[a, b]`` where ``half_plane[a, b]``,
    and ``z_low[a, b] <= v_a,z <= z_high[a, b]``. Every bound admits zero.
    """

    def __init__(self, normals: np.ndarray) -> None:
        count = normals.shape[0]
        self.normals = normals
        self.half_plane = np.zeros((count, count), dtype=bool)
        self.bound_mps = np.zeros((count, count))
        self.z_low_mps = np.full((count, count), -np.inf)
        self.z_high_mps = np.full((count, count), np.inf)
        self.pairs = np.zeros((count, count), dtype=bool)

    def add_escaping(self, violating: np.ndarray, geometry: PairGeometry, steered: np.ndarray) -> None:
        """Pairs in violation: no horizontal closing, no vertical closing."""
        rows = violating & steered[:, None]
        self.half_plane |= rows
        self.bound_mps = np.where(rows, 0.0, self.bound_mps)
        self.z_low_mps = np.where(rows & (geometry.height_m > 0.0), np.maximum(self.z_low_mps, 0.0), self.z_low_mps)
        self.z_high_mps = np.where(rows & (geometry.height_m < 0.0), np.minimum(self.z_high_mps, 0.0), self.z_high_mps)
        self.pairs |= violating

    def add_preserving(
        self,
        new_pairs: np.ndarray,
        geometry: PairGeometry,
        column: Column,
        predicted_mps: np.ndarray,
        steered: np.ndarray,
        period_s: float,
    ) -> None:
        """Pairs outside now but predicted inside: keep one safe condition.

        Works on the list of constrained entries ``(a, b)`` (steered ``a``), so
        its cost follows the number of new pairs, not N squared.
        """
        self.pairs |= new_pairs
        a, b = np.nonzero(new_pairs & steered[:, None])
        if a.size == 0:
            return
        horizontal = geometry.horizontal_m[a, b]
        height = geometry.height_m[a, b]
        normal = self.normals[a, b]
        level = height == 0.0
        horizontal_ok = horizontal >= column.radius_m
        vertical_ok = (np.abs(height) >= column.vertical_m) | level

        row_radial = np.sum(predicted_mps[a, :2] * normal, axis=1)
        column_radial = np.sum(predicted_mps[b, :2] * normal, axis=1)
        row_z, column_z = predicted_mps[a, 2], predicted_mps[b, 2]
        side = np.sign(height)
        horizontal_gap_m = np.maximum(horizontal - column.radius_m - _GAP_EPS_M, 0.0)
        vertical_gap_m = np.maximum(np.abs(height) - column.vertical_m - _GAP_EPS_M, 0.0)
        horizontal_deficit = np.maximum(-horizontal_gap_m / period_s - (row_radial - column_radial), 0.0)
        vertical_deficit = np.where(
            level,
            np.abs(row_z - column_z),
            np.maximum(-vertical_gap_m / period_s - side * (row_z - column_z), 0.0),
        )
        use_horizontal = horizontal_ok & (~vertical_ok | (horizontal_deficit <= vertical_deficit))
        use_vertical = vertical_ok & ~use_horizontal

        other_steered = steered[b]
        other_radial = np.where(other_steered, 0.0, column_radial)
        other_z = np.where(other_steered, 0.0, column_z)
        horizontal_share = _allowance_share(np.maximum(-row_radial, 0.0), np.maximum(column_radial, 0.0), other_steered)
        vertical_share = _allowance_share(np.maximum(-side * row_z, 0.0), np.maximum(side * column_z, 0.0), other_steered)

        h = use_horizontal
        self.half_plane[a[h], b[h]] = True
        self.bound_mps[a[h], b[h]] = np.minimum(other_radial[h] - horizontal_gap_m[h] * horizontal_share[h] / period_s, 0.0)

        upper = use_vertical & ((height > 0.0) | level)
        lower = use_vertical & ((height < 0.0) | level)
        low = np.where(level, 0.0, np.minimum(other_z - vertical_gap_m * vertical_share / period_s, 0.0))
        high = np.where(level, 0.0, np.maximum(other_z + vertical_gap_m * vertical_share / period_s, 0.0))
        self.z_low_mps[a[upper], b[upper]] = np.maximum(self.z_low_mps[a[upper], b[upper]], low[upper])
        self.z_high_mps[a[lower], b[lower]] = np.minimum(self.z_high_mps[a[lower], b[lower]], high[lower])

    def velocity_box(self, box_low: np.ndarray, box_high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The geofence box tightened on z by the vertical constraints (still admits zero)."""
        low = box_low.copy()
        high = box_high.copy()
        low[:, 2] = np.maximum(low[:, 2], self.z_low_mps.max(axis=1, initial=-np.inf))
        high[:, 2] = np.minimum(high[:, 2], self.z_high_mps.min(axis=1, initial=np.inf))
        return low, high

    def slack(self, v_mps: np.ndarray) -> np.ndarray:
        """``(N, N)``: how far each half-plane constraint is satisfied (+inf where none)."""
        row_radial = np.einsum("ak,abk->ab", v_mps[:, :2], self.normals)
        return np.where(self.half_plane, row_radial - self.bound_mps, np.inf)

    def enforce(self, v_mps: np.ndarray, box_low: np.ndarray, box_high: np.ndarray, iterations: int) -> np.ndarray:
        """Setpoints satisfying every constraint and the box, close to ``v_mps``.

        A few rounds of projection onto each vehicle's most violated half-plane
        and clipping to the box; then each vehicle still outside its feasible
        set is scaled toward zero just enough (the set is convex and holds zero).
        """
        low, high = self.velocity_box(box_low, box_high)
        v = np.clip(v_mps, low, high)
        index = np.arange(v.shape[0])
        for _ in range(iterations):
            slack = self.slack(v)
            worst = np.argmin(slack, axis=1)
            worst_slack = slack[index, worst]
            violated = worst_slack < 0.0
            if not violated.any():
                break
            push = np.where(violated, -worst_slack, 0.0)[:, None] * self.normals[index, worst]
            v[:, :2] += push
            v = np.clip(v, low, high)
        return v * self._feasible_fraction(v, low, high)[:, None]

    def _feasible_fraction(self, v: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            axis_fraction = np.where(v > high, high / v, np.where(v < low, low / v, 1.0))
            row_radial = np.einsum("ak,abk->ab", v[:, :2], self.normals)
            broken = self.half_plane & (row_radial < self.bound_mps)
            plane_fraction = np.where(broken, self.bound_mps / row_radial, 1.0)
        fraction = np.minimum(axis_fraction.min(axis=1, initial=1.0), plane_fraction.min(axis=1, initial=1.0))
        return np.clip(np.nan_to_num(fraction, nan=0.0), 0.0, 1.0)


def escape_setpoints(
    v_mps: np.ndarray,
    violating: np.ndarray,
    normals: np.ndarray,
    geometry: PairGeometry,
    steered: np.ndarray,
    escape_speed_mps: float,
    max_speed_mps: float,
) -> np.ndarray:
    """Setpoints that move every steered vehicle in violation sideways out of it.

    The horizontal setpoint points away from the partners' axes (the mean of
    the outward directions) at the escape speed or faster, if the request
    already was; the vertical setpoint keeps the request except any motion
    toward a partner.
    """
    rows = violating & steered[:, None]
    escaping = rows.any(axis=1)
    if not escaping.any():
        return v_mps
    push = np.where(rows[..., None], normals, 0.0).sum(axis=1)
    push_norm = np.hypot(push[:, 0], push[:, 1])[:, None]
    first_partner = np.argmax(rows, axis=1)
    single = normals[np.arange(v_mps.shape[0]), first_partner]
    with np.errstate(divide="ignore", invalid="ignore"):
        direction = np.where(push_norm > _DIRECTION_EPS_M, push / push_norm, single)
    radial = np.sum(v_mps[:, :2] * direction, axis=1)
    speed = np.maximum(radial, escape_speed_mps)
    vertical = v_mps[:, 2]
    vertical = np.where((rows & (geometry.height_m > 0.0)).any(axis=1), np.maximum(vertical, 0.0), vertical)
    vertical = np.where((rows & (geometry.height_m < 0.0)).any(axis=1), np.minimum(vertical, 0.0), vertical)
    escaped = np.concatenate([direction * speed[:, None], vertical[:, None]], axis=1)
    escaped = clip_norm(escaped, max_speed_mps)
    return np.where(escaping[:, None], escaped, v_mps)


def predicted_entries(
    positions_m: np.ndarray,
    predicted_mps: np.ndarray,
    current: np.ndarray,
    column: Column,
    period_s: float,
) -> np.ndarray:
    """Pairs not in violation now that the constant-velocity prediction puts in violation."""
    return violations_of(positions_m + predicted_mps * period_s, column) & ~current


@dataclass(frozen=True)
class DowndraftFilter:
    """Applies the exclusion to a tick's setpoints (see the module docstring)."""

    column: Column
    period_s: float
    escape_speed_mps: float
    max_speed_mps: float
    max_rounds: int = 8
    projection_iterations: int = 4

    def apply(
        self,
        v_mps: np.ndarray,
        positions_m: np.ndarray,
        obstacle_v_mps: np.ndarray,
        steered: np.ndarray,
        box_low: np.ndarray,
        box_high: np.ndarray,
        centre_xy_m: np.ndarray,
    ) -> np.ndarray:
        """Filtered setpoints ``(N, 3)``; rows of vehicles not steered are returned unchanged.

        ``obstacle_v_mps`` predicts the vehicles not steered; ``box_low`` and
        ``box_high`` are the geofence velocity bounds of every vehicle.
        """
        if not steered.any():
            return v_mps
        geometry = pair_geometry(positions_m)
        current = violating_pairs(geometry, self.column)
        normals = outward_directions(geometry, positions_m, centre_xy_m)
        constraints = PairConstraints(normals)

        v = escape_setpoints(v_mps, current, normals, geometry, steered, self.escape_speed_mps, self.max_speed_mps)
        constraints.add_escaping(current, geometry, steered)
        involved = steered[:, None] | steered[None, :]
        for _ in range(self.max_rounds):
            predicted = np.where(steered[:, None], v, obstacle_v_mps)
            new_pairs = predicted_entries(positions_m, predicted, current, self.column, self.period_s)
            new_pairs &= involved & ~constraints.pairs
            constraints.add_preserving(new_pairs, geometry, self.column, predicted, steered, self.period_s)
            enforced = constraints.enforce(v, box_low, box_high, self.projection_iterations)
            v = np.where(steered[:, None], enforced, v)
            if not new_pairs.any():
                break
        return self._stop_remaining(v, positions_m, obstacle_v_mps, steered, current)

    def _stop_remaining(
        self,
        v: np.ndarray,
        positions_m: np.ndarray,
        obstacle_v_mps: np.ndarray,
        steered: np.ndarray,
        current: np.ndarray,
    ) -> np.ndarray:
        """Zero steered vehicles of pairs still predicted to enter violation; at most N passes."""
        v = v.copy()
        for _ in range(v.shape[0]):
            predicted = np.where(steered[:, None], v, obstacle_v_mps)
            entering = predicted_entries(positions_m, predicted, current, self.column, self.period_s)
            moving = steered & np.any(v != 0.0, axis=1)
            entering &= moving[:, None] | moving[None, :]
            if not entering.any():
                break
            v[entering.any(axis=1) & moving] = 0.0
        return v
