"""Separation guard: no pair of vehicles may close faster than it can still stop.

Real vehicles follow a velocity setpoint with a lag and bounded acceleration,
so a pair closing fast near the separation distance cannot be stopped by the
next setpoint alone. The guard limits every pair's *closing speed* by the room
left to brake.

Envelope. For a pair ``(a, b)`` at centre distance ``d`` with unit vector
``u = (x_a - x_b) / d`` from b to a, the closing speed of the setpoints is
``c = -(v_a - v_b) . u`` and ``m`` is the same of the *measured* velocities.
The pair is assumed to go on closing at the faster of the two for the
response time ``T`` (the setpoint acts only after the next tick, and the
vehicles need time to follow it), then to brake at the relative deceleration
``A``. It stops before the guard distance ``d_min`` (contact plus a margin)
when ``max(c, m) T + c^2 / (2 A) <= g`` with ``g = max(d - d_min, 0)``, so the
guard allows at most::

    c_max = min( sqrt((A T)^2 + 2 A g) - A T,         (flying on at c for T)
                 sqrt(2 A max(g - max(m, 0) T, 0)) )   (flying on at m for T)

i.e. ``c <= sqrt(2 A (d - d_min - max(c, m) T))``. ``c_max`` is 0 at and
inside ``d_min`` and grows with the gap. ``A`` is the deceleration of the
*distance*: between two steered vehicles each brakes at ``A / 2``, against an
obstacle the steered one brakes at ``A`` alone. Using the measured closing
speed makes the guard brake earlier when the vehicles lag their setpoints.

Inside ``d_min`` the guard also aims to *open* the gap: the target closing
speed there is ``-min(opening_speed_mps, (d_min - d) / T)``. The guarantee is
``c <= c_max`` (so ``c <= 0`` inside); the opening is best effort (a vehicle at
the fence or at the speed limit may not manage it).

How the excess is removed. For a pair with ``c`` above the target, the excess
is taken out of the members' own closing motion, in proportion to how fast
each closes (``max(-v_a . u, 0)`` and ``max(v_b . u, 0)``; half each in a
symmetric head-on pair): velocity along ``+u`` is added to a and along ``-u``
to b. A vehicle is never pushed to remove closing that is not its own, so
removing closing never lengthens a setpoint. What is left once both have
stopped closing (only inside ``d_min``) is shared half each between two
steered vehicles; against an obstacle (a vehicle not steered: grounded,
link-lost, stale, or flying back into the fence) the steered vehicle takes all
of it. A vehicle in several pairs gets the sum of their pushes, shortened as
far as each push still gets its own amount along its direction (two pairs
asking it to slow down the same way are not served twice over). The guard
starts from the setpoints as the geofence rule will clip them, and every
setpoint it changes is clipped to the speed limit and the geofence box, so the
geofence rule after it cannot undo a change. Rounds repeat (at
most ``max_rounds``, each one vectorised over pairs) until no pair is above its
target. If a pair is still above ``c_max`` after them: (1) each steered
member's closing component toward its partners is removed, (2) then, at most
N passes, steered vehicles still in such a pair are stopped (zero setpoint).
Zero velocity satisfies every pair of steered vehicles and with obstacles that
do not close faster than ``c_max`` by themselves (``c_max >= 0``); a pair with
an obstacle moving in faster than that cannot be saved by stopping, so it
keeps the best effort of the rounds (flying away from the obstacle).

Candidate pairs. A pair can exceed its limit only if ``c_max`` is below the
fastest closing its members can reach. Let a vehicle's speed bound be the
largest of its measured speed and, for a steered vehicle, ``s`` (the larger
of ``max_speed_mps`` and the fastest setpoint given: the guard never
lengthens a setpoint beyond that), for an obstacle its predicted speed. Both
``c`` and ``m`` are at most ``b = b_a + b_b``, and both terms of ``c_max`` are
at least ``b`` once ``g >= b T + b^2 / (2 A)``: a pair matters only within the
*reach* ``d_min + b T + b^2 / (2 A)``. The supervisor's near pairs
(:mod:`gcs.safety.pairs`) cover the reach of two vehicles at the *shared
bound* (:meth:`SeparationGuard.near_radius_m`): ``s``, or the fastest vehicle
bound up to :data:`SHARED_SPEED_FACTOR` times ``s`` (measured speeds a little
above the limit are common: noise, a vehicle still slowing down). Vehicles
faster than that (a lagging vehicle, a drifting obstacle) get their own search
(:func:`gcs.safety.pairs.cross_pairs` from them to every known vehicle within
the reach of their bound plus the largest bound), so one fast vehicle does not
widen the search for everybody. Reaches are
widened by a relative 1e-9 against rounding. No ``(N, N)`` array is built.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.safety.limits import clip_norm
from gcs.safety.pairs import Pairs, cross_pairs, pair_keys, pairs_of_keys

_REACH_RELATIVE_MARGIN = 1e-9  # widens the reach against rounding in positions
_TOLERANCE_MPS = 1e-9  # a pair counts as above its target or limit only beyond this (rounding)
SHARED_SPEED_FACTOR = 1.25
"""Vehicles up to this factor faster than the steered speed bound are served by the shared near pairs."""
_COINCIDENT_M = 1e-9  # closer centres than this have no direction of their own
_FALLBACK_DIRECTION = np.array([1.0, 0.0, 0.0])  # from second to first when centres coincide


@dataclass(frozen=True)
class GuardPairs:
    """The pairs the guard checks this tick, with their geometry and speed limits.

    ``first < second``, sorted by pair key; every pair has at least one
    adjustable vehicle. ``unit`` points from the second vehicle to the first.
    """

    first: np.ndarray  # (P,) int64
    second: np.ndarray  # (P,) int64
    unit: np.ndarray  # (P, 3)
    distance_m: np.ndarray  # (P,)
    limit_mps: np.ndarray  # (P,) c_max: the guaranteed bound on the closing speed
    target_mps: np.ndarray  # (P,) the closing speed the guard aims for (<= limit_mps)

    @property
    def size(self) -> int:
        return int(self.first.size)


def empty_guard_pairs() -> GuardPairs:
    index = np.empty(0, dtype=np.int64)
    return GuardPairs(index, index.copy(), np.empty((0, 3)), np.empty(0), np.empty(0), np.empty(0))


def closing_speeds_mps(v_mps: np.ndarray, first: np.ndarray, second: np.ndarray, unit: np.ndarray) -> np.ndarray:
    """``(P,)``: ``-(v_first - v_second) . u`` (positive when the pair closes)."""
    return -np.einsum("pk,pk->p", v_mps[first] - v_mps[second], unit)


def _own_closing_mps(
    v_mps: np.ndarray,
    first: np.ndarray,
    second: np.ndarray,
    unit: np.ndarray,
    adjustable: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """How fast each adjustable member closes the pair by its own motion (``max(-v_a . u, 0)``, ``max(v_b . u, 0)``); 0 for obstacles."""
    first_closing = np.maximum(-np.einsum("pk,pk->p", v_mps[first], unit), 0.0)
    second_closing = np.maximum(np.einsum("pk,pk->p", v_mps[second], unit), 0.0)
    return np.where(adjustable[first], first_closing, 0.0), np.where(adjustable[second], second_closing, 0.0)


def pair_units(positions_m: np.ndarray, first: np.ndarray, second: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors from ``second`` to ``first`` and the distances; east for coincident centres."""
    offsets = positions_m[first] - positions_m[second]
    distances = np.sqrt(np.sum(offsets * offsets, axis=1))
    with np.errstate(divide="ignore", invalid="ignore"):
        unit = offsets / distances[:, None]
    unit = np.where((distances > _COINCIDENT_M)[:, None], unit, _FALLBACK_DIRECTION)
    return unit, distances


@dataclass(frozen=True)
class SeparationGuard:
    """Limits the closing speed of every pair (see the module docstring).

    ``guard_distance_m`` is ``d_min``, ``brake_decel_mps2`` the relative
    deceleration ``A``, ``response_s`` the response time ``T``,
    ``opening_speed_mps`` the fastest opening aimed for inside ``d_min``.
    """

    guard_distance_m: float
    brake_decel_mps2: float
    response_s: float
    max_speed_mps: float
    opening_speed_mps: float
    max_rounds: int = 8

    # ------------------------------------------------------------ envelope

    def limit_mps(self, distance_m: np.ndarray, measured_closing_mps: np.ndarray | float = 0.0) -> np.ndarray:
        """``c_max`` of pairs at ``distance_m`` closing now at ``measured_closing_mps`` (0 at and inside ``d_min``)."""
        gap = np.maximum(np.asarray(distance_m, dtype=float) - self.guard_distance_m, 0.0)
        brake = self.brake_decel_mps2
        brake_response = brake * self.response_s
        commanded = np.sqrt(brake_response * brake_response + 2.0 * brake * gap) - brake_response
        measured = np.maximum(np.asarray(measured_closing_mps, dtype=float), 0.0)
        flown = np.sqrt(2.0 * brake * np.maximum(gap - measured * self.response_s, 0.0))
        return np.minimum(commanded, flown)

    def target_mps(self, distance_m: np.ndarray, limit_mps: np.ndarray) -> np.ndarray:
        """The closing speed aimed for: ``limit_mps`` outside ``d_min``, an opening speed inside."""
        distance_m = np.asarray(distance_m, dtype=float)
        depth = self.guard_distance_m - distance_m
        opening = np.minimum(self.opening_speed_mps, depth / self.response_s)
        return np.where(depth > 0.0, -opening, limit_mps)

    def reach_m(self, closing_speed_mps: float | np.ndarray) -> np.ndarray:
        """The distance beyond which ``c_max`` is at least ``closing_speed_mps``: ``d_min + c T + c^2 / (2 A)``."""
        c = np.asarray(closing_speed_mps, dtype=float)
        return self.guard_distance_m + c * self.response_s + c * c / (2.0 * self.brake_decel_mps2)

    def _widened(self, reach_m: np.ndarray, points_m: np.ndarray) -> np.ndarray:
        """``reach_m`` widened a little against rounding at the points' scale."""
        finite = np.isfinite(points_m)
        scale_m = 1.0 + float(np.abs(points_m[finite]).max(initial=0.0))
        return reach_m * (1.0 + _REACH_RELATIVE_MARGIN) + _REACH_RELATIVE_MARGIN * scale_m

    def speed_bound_mps(self, v_mps: np.ndarray, adjustable: np.ndarray) -> float:
        """``s``: no adjustable setpoint the guard gives out is faster."""
        speeds = np.linalg.norm(v_mps[adjustable], axis=1)
        return max(self.max_speed_mps, float(speeds.max(initial=0.0)))

    def vehicle_speed_bounds_mps(
        self,
        v_mps: np.ndarray,
        positions_m: np.ndarray,
        obstacle_v_mps: np.ndarray,
        measured_v_mps: np.ndarray,
        adjustable: np.ndarray,
    ) -> np.ndarray:
        """``(N,)``: no velocity of a vehicle the limits depend on is faster (its setpoint bound or prediction, and its measured one)."""
        known = np.all(np.isfinite(positions_m), axis=1)
        measured = np.linalg.norm(measured_v_mps, axis=1)
        predicted = np.where(adjustable, self.speed_bound_mps(v_mps, adjustable), np.linalg.norm(obstacle_v_mps, axis=1))
        return np.where(known, np.maximum(predicted, measured), 0.0)

    def shared_bound_mps(self, v_mps: np.ndarray, adjustable: np.ndarray, vehicle_bounds_mps: np.ndarray) -> float:
        """The speed bound the shared near pairs serve: ``s``, or the fastest vehicle up to ``SHARED_SPEED_FACTOR * s``."""
        speed_bound = self.speed_bound_mps(v_mps, adjustable)
        slow_enough = vehicle_bounds_mps[vehicle_bounds_mps <= SHARED_SPEED_FACTOR * speed_bound]
        return max(speed_bound, float(slow_enough.max(initial=0.0)))

    def near_radius_m(
        self,
        v_mps: np.ndarray,
        positions_m: np.ndarray,
        obstacle_v_mps: np.ndarray,
        measured_v_mps: np.ndarray,
        adjustable: np.ndarray,
    ) -> float:
        """The radius the supervisor's near pairs must cover: the reach of two vehicles at the shared bound."""
        bounds = self.vehicle_speed_bounds_mps(v_mps, positions_m, obstacle_v_mps, measured_v_mps, adjustable)
        return float(self._widened(self.reach_m(2.0 * self.shared_bound_mps(v_mps, adjustable, bounds)), positions_m))

    # ---------------------------------------------------------------- pairs

    def candidate_pairs(
        self,
        v_mps: np.ndarray,
        positions_m: np.ndarray,
        obstacle_v_mps: np.ndarray,
        measured_v_mps: np.ndarray,
        adjustable: np.ndarray,
        near_pairs: Pairs,
    ) -> GuardPairs:
        """Every pair with an adjustable vehicle whose closing speed could exceed its limit this tick.

        ``near_pairs`` must hold every pair within :meth:`near_radius_m`.
        """
        count = positions_m.shape[0]
        if not adjustable.any():
            return empty_guard_pairs()
        needed_m = self.near_radius_m(v_mps, positions_m, obstacle_v_mps, measured_v_mps, adjustable)
        if near_pairs.radius_m < needed_m:
            raise ValueError(f"near pairs within {near_pairs.radius_m} m do not cover the guard reach {needed_m} m")
        known = np.all(np.isfinite(positions_m), axis=1)
        vehicle_bound = self.vehicle_speed_bounds_mps(v_mps, positions_m, obstacle_v_mps, measured_v_mps, adjustable)
        keys = near_pairs.keys[adjustable[near_pairs.first] | adjustable[near_pairs.second]]
        fast = np.flatnonzero(vehicle_bound > self.shared_bound_mps(v_mps, adjustable, vehicle_bound))
        if fast.size:
            keys = np.union1d(keys, self._pairs_of_fast(fast, positions_m, vehicle_bound, adjustable, known))
        first, second = pairs_of_keys(keys, count)
        unit, distances = pair_units(positions_m, first, second)
        reach = self._widened(self.reach_m(vehicle_bound[first] + vehicle_bound[second]), positions_m)
        keep = distances <= reach
        first, second, unit, distances = first[keep], second[keep], unit[keep], distances[keep]
        limit = self.limit_mps(distances, closing_speeds_mps(measured_v_mps, first, second, unit))
        return GuardPairs(first, second, unit, distances, limit, self.target_mps(distances, limit))

    def _pairs_of_fast(
        self,
        fast: np.ndarray,
        positions_m: np.ndarray,
        vehicle_bound: np.ndarray,
        adjustable: np.ndarray,
        known: np.ndarray,
    ) -> np.ndarray:
        """Keys of the pairs of the vehicles faster than the steered bound within their reach (with an adjustable member)."""
        count = positions_m.shape[0]
        targets = np.flatnonzero(known)
        radius_m = float(self._widened(self.reach_m(float(vehicle_bound[fast].max()) + float(vehicle_bound.max())), positions_m))
        source, target, _ = cross_pairs(positions_m[fast], positions_m[targets], radius_m)
        one, other = fast[source], targets[target]
        keep = (one != other) & (adjustable[one] | adjustable[other])
        one, other = one[keep], other[keep]
        return np.unique(pair_keys(np.minimum(one, other), np.maximum(one, other), count))

    # --------------------------------------------------------------- apply

    def apply(
        self,
        v_mps: np.ndarray,
        obstacle_v_mps: np.ndarray,
        adjustable: np.ndarray,
        box_low: np.ndarray,
        box_high: np.ndarray,
        pairs: GuardPairs,
    ) -> np.ndarray:
        """Guarded setpoints ``(N, 3)``; rows the guard does not change are returned as given.

        ``obstacle_v_mps`` predicts the vehicles that are not adjustable;
        ``box_low`` and ``box_high`` are the geofence velocity bounds;
        ``pairs`` come from :meth:`candidate_pairs`. The guard works on the
        setpoints as the geofence will clip them, so a row it leaves alone
        ends up, after the geofence clip, as the guard assumed it would; a row
        it changes is inside the box already.
        """
        if pairs.size == 0 or not adjustable.any():
            return v_mps
        start = np.where(adjustable[:, None], np.clip(v_mps, box_low, box_high), obstacle_v_mps)
        v = start
        for _ in range(self.max_rounds):
            closing = closing_speeds_mps(v, pairs.first, pairs.second, pairs.unit)
            above = closing > pairs.target_mps + _TOLERANCE_MPS
            if not above.any():
                break
            v = self._push(v, pairs, above, closing - pairs.target_mps, adjustable, box_low, box_high)
        v = self._fall_back(v, pairs, adjustable, box_low, box_high)
        changed = adjustable & np.any(v != start, axis=1)
        return np.where(changed[:, None], v, v_mps)

    def _push(
        self,
        v: np.ndarray,
        pairs: GuardPairs,
        active: np.ndarray,
        excess_mps: np.ndarray,
        adjustable: np.ndarray,
        box_low: np.ndarray,
        box_high: np.ndarray,
    ) -> np.ndarray:
        """One round: remove each active pair's excess, shared as the module docstring says."""
        first, second, unit = pairs.first[active], pairs.second[active], pairs.unit[active]
        excess = excess_mps[active]
        first_ok, second_ok = adjustable[first], adjustable[second]
        first_closing, second_closing = _own_closing_mps(v, first, second, unit, adjustable)
        removable = first_closing + second_closing
        removed = np.minimum(excess, removable)
        with np.errstate(divide="ignore", invalid="ignore"):
            first_fraction = np.where(removable > 0.0, first_closing / removable, 0.0)
            second_fraction = np.where(removable > 0.0, second_closing / removable, 0.0)
        rest = excess - removed
        first_rest = np.where(first_ok & second_ok, 0.5, np.where(first_ok, 1.0, 0.0))
        second_rest = np.where(first_ok & second_ok, 0.5, np.where(second_ok, 1.0, 0.0))
        first_push = removed * first_fraction + rest * first_rest
        second_push = removed * second_fraction + rest * second_rest
        rows = np.concatenate([first, second])
        amounts = np.concatenate([first_push, second_push])
        directions = np.concatenate([unit, -unit])
        return self._moved(v, rows, amounts, directions, adjustable, box_low, box_high)

    def _moved(
        self,
        v: np.ndarray,
        rows: np.ndarray,
        amounts_mps: np.ndarray,
        directions: np.ndarray,
        adjustable: np.ndarray,
        box_low: np.ndarray,
        box_high: np.ndarray,
    ) -> np.ndarray:
        """``v`` with the pushes ``amounts_mps`` (>= 0) along unit ``directions`` added per vehicle ``rows``,
        clipped to the speed limit and the box.

        A vehicle's pushes are summed, then the sum is shortened as far as
        every push keeps at least its own amount along its direction: two
        pairs asking the same vehicle to slow down the same way are not
        served twice over, pushes at right angles add up in full.
        """
        count = v.shape[0]
        changes = amounts_mps[:, None] * directions
        delta = np.stack([np.bincount(rows, weights=changes[:, axis], minlength=count) for axis in range(3)], axis=1)
        achieved = np.einsum("pk,pk->p", delta[rows], directions)
        with np.errstate(divide="ignore", invalid="ignore"):
            needed = np.where(amounts_mps > 0.0, np.where(achieved > 0.0, amounts_mps / achieved, np.inf), 0.0)
        scale = np.zeros(count)
        np.maximum.at(scale, rows, needed)
        delta = delta * np.minimum(scale, 1.0)[:, None]
        touched = adjustable & np.any(delta != 0.0, axis=1)
        moved = np.clip(clip_norm(v + delta, self.max_speed_mps), box_low, box_high)
        return np.where(touched[:, None], moved, v)

    def _above_limit(self, v: np.ndarray, pairs: GuardPairs) -> np.ndarray:
        closing = closing_speeds_mps(v, pairs.first, pairs.second, pairs.unit)
        return closing > pairs.limit_mps + _TOLERANCE_MPS

    def _fall_back(self, v: np.ndarray, pairs: GuardPairs, adjustable: np.ndarray, box_low: np.ndarray, box_high: np.ndarray) -> np.ndarray:
        """Pairs still above ``c_max``: remove closing components, then stop vehicles (at most N passes)."""
        above = self._above_limit(v, pairs)
        if not above.any():
            return v
        first, second, unit = pairs.first[above], pairs.second[above], pairs.unit[above]
        first_closing, second_closing = _own_closing_mps(v, first, second, unit, adjustable)
        rows = np.concatenate([first, second])
        v = self._moved(
            v, rows, np.concatenate([first_closing, second_closing]), np.concatenate([unit, -unit]), adjustable, box_low, box_high
        )

        # stopping helps only where an obstacle partner does not close faster than the limit by itself
        obstacles_only = np.where(adjustable[:, None], 0.0, v)
        savable = closing_speeds_mps(obstacles_only, pairs.first, pairs.second, pairs.unit) <= pairs.limit_mps + _TOLERANCE_MPS
        for _ in range(v.shape[0]):
            moving = adjustable & np.any(v != 0.0, axis=1)
            stuck = self._above_limit(v, pairs) & savable & (moving[pairs.first] | moving[pairs.second])
            if not stuck.any():
                break
            stopping = np.zeros(v.shape[0], dtype=bool)
            stopping[pairs.first[stuck]] = True
            stopping[pairs.second[stuck]] = True
            v = np.where((stopping & moving)[:, None], 0.0, v)
        return v
