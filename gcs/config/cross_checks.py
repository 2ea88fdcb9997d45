"""Checks across the sections of a mission: what no single key is wrong in, but the file is.

Each check takes :class:`~gcs.config.sections.MissionSections`, skips when a
section it needs did not validate, and returns one line per problem, each
starting with the key path to change::

    safety.floor_m: 2 m must be below safety.ceiling_m (1.5 m)
    vehicles[1].initial_position_m: b starts 0.05 m from vehicles[0] (a), closer than the separation distance 0.4 m (the algorithm's safety distance)

The geofence is computed as :class:`gcs.safety.geofence.Geofence` does: the
arena shrunk by ``safety.geofence_margin_m``, its bottom raised to
``safety.floor_m`` and its top lowered to ``safety.ceiling_m`` (both above
the arena floor). The loader already reports goals, starts and a take-off
outside the arena; these checks do not say it again.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from gcs.config.models import ArenaConfig, SafetyConfig
from gcs.config.sections import MissionSections

FULL_CELL_V = 4.35
"""The highest voltage of a charged cell (a LiHV cell; a LiPo cell charges to 4.2 V)."""

_AXES = ("x", "y", "z")


@dataclass(frozen=True)
class Fence:
    """The geofence box in world metres, and what set its bottom and top."""

    low_m: np.ndarray  # (3,)
    high_m: np.ndarray  # (3,)
    bottom_key: str
    top_key: str

    @property
    def empty(self) -> bool:
        return bool(np.any(self.high_m <= self.low_m))

    def contains(self, points_m: np.ndarray) -> np.ndarray:
        """``(N,)`` True where a point is inside the fence (edges included)."""
        return np.all((points_m >= self.low_m) & (points_m <= self.high_m), axis=-1)


def fence_of(arena: ArenaConfig, safety: SafetyConfig) -> Fence:
    """The geofence the supervisor will fly in (possibly empty)."""
    arena_low, arena_high = np.array(arena.min_m, dtype=float), np.array(arena.max_m, dtype=float)
    low = arena_low + safety.geofence_margin_m
    high = arena_high - safety.geofence_margin_m
    bottom_key = top_key = "safety.geofence_margin_m"
    if arena_low[2] + safety.floor_m > low[2]:
        low[2], bottom_key = arena_low[2] + safety.floor_m, "safety.floor_m"
    if safety.ceiling_m is not None and arena_low[2] + safety.ceiling_m < high[2]:
        high[2], top_key = arena_low[2] + safety.ceiling_m, "safety.ceiling_m"
    return Fence(low, high, bottom_key, top_key)


def _n(value: float) -> str:
    return f"{value:.3g}" if abs(value) < 1000 else f"{value:g}"


def _point(point: Iterable[float]) -> str:
    return "[" + ", ".join(f"{value:g}" for value in point) + "]"


def _box(low: Iterable[float], high: Iterable[float]) -> str:
    return f"{_point(low)}..{_point(high)}"


# --------------------------------------------------------------------------- the fence


def fence_problems(sections: MissionSections) -> list[str]:
    """Floor and ceiling inside the arena and in order; a margin that leaves room on every axis."""
    arena, safety = sections.arena, sections.safety
    if arena is None or safety is None:
        return []
    height_m = arena.max_m[2] - arena.min_m[2]
    problems = []
    if safety.floor_m >= height_m:
        problems.append(f"safety.floor_m: {safety.floor_m:g} m is not below the arena top ({height_m:g} m above its floor)")
    if safety.ceiling_m is not None and safety.ceiling_m > height_m:
        problems.append(f"safety.ceiling_m: {safety.ceiling_m:g} m is above the arena top ({height_m:g} m above its floor)")
    if safety.ceiling_m is not None and safety.floor_m >= safety.ceiling_m:
        problems.append(f"safety.floor_m: {safety.floor_m:g} m must be below safety.ceiling_m ({safety.ceiling_m:g} m)")
    margin_m = safety.geofence_margin_m
    for axis, name in enumerate(_AXES):
        extent_m = arena.max_m[axis] - arena.min_m[axis]
        if 2 * margin_m >= extent_m:
            problems.append(
                f"safety.geofence_margin_m: {margin_m:g} m on every side leaves no room along {name} (the arena is {extent_m:g} m {'high' if axis == 2 else 'across'})"
            )
    fence = fence_of(arena, safety)
    if not problems and fence.empty:
        bottom, top = fence.low_m[2] - arena.min_m[2], fence.high_m[2] - arena.min_m[2]
        problems.append(
            f"{fence.top_key}: the fence is empty along z: its top ({_n(top)} m above the arena floor, set by {fence.top_key}) "
            f"is not above its bottom ({_n(bottom)} m, set by {fence.bottom_key})"
        )
    return problems


def takeoff_problems(sections: MissionSections) -> list[str]:
    """The take-off height (above the arena floor) inside the fence's bottom and top."""
    arena, safety, takeoff = sections.arena, sections.safety, sections.takeoff
    if arena is None or safety is None or takeoff is None:
        return []
    fence = fence_of(arena, safety)
    height_m = takeoff.height_m
    if fence.empty or height_m > arena.max_m[2] - arena.min_m[2]:
        return []  # the fence's own problem, or the loader's
    top_m, bottom_m = fence.high_m[2] - arena.min_m[2], fence.low_m[2] - arena.min_m[2]
    if height_m > top_m + 1e-9:
        how = (
            f"safety.ceiling_m ({_n(top_m)} m)"
            if fence.top_key == "safety.ceiling_m"
            else f"the arena top less safety.geofence_margin_m ({_n(top_m)} m above the arena floor)"
        )
        return [
            f"{fence.top_key}: the geofence top, {how}, is below takeoff.height_m ({height_m:g} m): the vehicles would climb out of the fence"
        ]
    if height_m < bottom_m - 1e-9:
        return [
            (
                f"takeoff.height_m: {height_m:g} m is below the geofence bottom ({_n(bottom_m)} m above the arena floor, set by {fence.bottom_key}): "
                "the vehicles would end their take-off under the fence"
            )
        ]
    return []


# --------------------------------------------------------------------------- starts and goals


def start_problems(sections: MissionSections) -> list[str]:
    """Given starts: apart by the separation distance, out of each other's downdraft column, inside the fence in x/y."""
    placed = [(index, vehicle) for index, vehicle in sections.vehicles if vehicle.initial_position_m is not None]
    safety = sections.safety
    if not placed or safety is None:
        return []
    indices = np.array([index for index, _ in placed])
    ids = [vehicle.id for _, vehicle in placed]
    positions_m = np.array([vehicle.initial_position_m for _, vehicle in placed], dtype=float)
    radii_m = np.array([vehicle.radius_m for _, vehicle in placed])
    first, second = np.triu_indices(len(placed), k=1)
    offsets_m = positions_m[second] - positions_m[first]
    distance_m = np.linalg.norm(offsets_m, axis=-1)
    horizontal_m = np.linalg.norm(offsets_m[:, :2], axis=-1)

    def starts(b: int) -> str:
        return f"vehicles[{indices[b]}].initial_position_m: {ids[b]} starts"

    def other(a: int) -> str:
        return f"vehicles[{indices[a]}] ({ids[a]})"

    problems = []
    separation_m = sections.separation_m
    if separation_m is not None:
        contact_m = radii_m[first] + radii_m[second]
        for k in np.flatnonzero(distance_m < np.maximum(separation_m, contact_m)):
            a, b = int(first[k]), int(second[k])
            why = f"closer than the separation distance {separation_m:g} m ({sections.separation_key})"
            if distance_m[k] < contact_m[k]:
                why += f"; their bodies overlap (radius_m {radii_m[a]:g} + {radii_m[b]:g})"
            problems.append(f"{starts(b)} {_n(float(distance_m[k]))} m from {other(a)}, {why}")
    downdraft = safety.downdraft
    if downdraft.enabled:
        for k in np.flatnonzero(horizontal_m < downdraft.radius_m):
            a, b = int(first[k]), int(second[k])
            problems.append(
                f"{starts(b)} {_n(float(horizontal_m[k]))} m horizontally from {other(a)}, inside its downdraft column "
                f"(safety.downdraft.radius_m {downdraft.radius_m:g} m)"
            )
    if sections.arena is not None:
        fence = fence_of(sections.arena, safety)
        if not fence.empty:
            in_arena = np.array([sections.arena.contains(tuple(point)) for point in positions_m])
            inside_xy = np.all((positions_m[:, :2] >= fence.low_m[:2]) & (positions_m[:, :2] <= fence.high_m[:2]), axis=-1)
            problems.extend(
                f"vehicles[{indices[k]}].initial_position_m: {_point(positions_m[k])} is outside the geofence in x/y "
                f"({_box(fence.low_m[:2], fence.high_m[:2])}, the arena less safety.geofence_margin_m): it would take off outside the fence"
                for k in np.flatnonzero(in_arena & ~inside_xy)
            )
    return problems


def goal_problems(sections: MissionSections) -> list[str]:
    """Every goal (inside the arena) inside the geofence too."""
    arena, safety, goals = sections.arena, sections.safety, sections.goals
    if arena is None or safety is None or goals is None:
        return []
    fence = fence_of(arena, safety)
    if fence.empty:
        return []
    points_m = np.array(goals.positions_m, dtype=float)
    in_arena = np.array([arena.contains(goal) for goal in goals.positions_m])
    problems = []
    for k in np.flatnonzero(in_arena & ~fence.contains(points_m)):
        point = points_m[k]
        if point[2] < fence.low_m[2]:
            why = f"below the fence bottom ({_n(fence.low_m[2] - arena.min_m[2])} m above the arena floor, set by {fence.bottom_key})"
        elif point[2] > fence.high_m[2]:
            why = f"above the fence top ({_n(fence.high_m[2] - arena.min_m[2])} m above the arena floor, set by {fence.top_key})"
        else:
            why = f"within safety.geofence_margin_m ({safety.geofence_margin_m:g} m) of the arena's side"
        problems.append(f"goals.positions_m[{k}]: {_point(point)} is outside the geofence {_box(fence.low_m, fence.high_m)}: {why}")
    return problems


# --------------------------------------------------------------------------- battery, preflight, mocap bodies


def battery_problems(sections: MissionSections) -> list[str]:
    """Thresholds in order (critical < low < takeoff, per cell and as a fraction), a take-off a full cell can pass."""
    safety = sections.safety
    if safety is None or not safety.battery.enabled:
        return []
    battery = safety.battery
    problems = []
    for measure, unit in (("v_per_cell", " V"), ("fraction", "")):
        levels = [(name, getattr(battery, f"{name}_{measure}")) for name in ("critical", "low", "takeoff")]
        given = [(name, value) for name, value in levels if value is not None]
        for (lower, low_value), (higher, high_value) in itertools.pairwise(given):
            if not low_value < high_value:
                problems.append(
                    f"safety.battery.{lower}_{measure}: {low_value:g}{unit} must be below {higher}_{measure} ({high_value:g}{unit}): "
                    "the thresholds go critical < low < takeoff"
                )
    if battery.takeoff_v_per_cell is not None and battery.takeoff_v_per_cell > FULL_CELL_V:
        problems.append(
            f"safety.battery.takeoff_v_per_cell: {battery.takeoff_v_per_cell:g} V is above a fully charged cell ({FULL_CELL_V:g} V): "
            "preflight could never pass"
        )
    return problems


def sim_battery_problems(sections: MissionSections, sim_kind: str, sim_cells: int, sim_full_cell_v: float) -> list[str]:
    """Simulated vehicles counted with the simulator's cells, or their per-cell volts can never reach take-off.

    One line per vehicle with its own ``battery_cells``, one for all that
    take ``safety.battery.cells``.
    """
    safety = sections.safety
    if safety is None or not safety.battery.enabled or safety.battery.takeoff_v_per_cell is None:
        return []
    takeoff_v = safety.battery.takeoff_v_per_cell
    by_key: dict[str, tuple[int, list[str]]] = {}
    for index, vehicle in sections.vehicles:
        own = vehicle.battery_cells is not None
        cells = vehicle.battery_cells if vehicle.battery_cells is not None else safety.battery.cells
        if vehicle.driver == sim_kind and sim_full_cell_v * sim_cells / cells < takeoff_v:
            key = f"vehicles[{index}].battery_cells" if own else "safety.battery.cells"
            by_key.setdefault(key, (cells, []))[1].append(vehicle.id)
    plural = "s" if sim_cells != 1 else ""
    return [
        f"{key}: a simulated vehicle's battery has {sim_cells} cell{plural}; counted as {cells} its full charge reads "
        f"{_n(sim_full_cell_v * sim_cells / cells)} V per cell, below safety.battery.takeoff_v_per_cell ({takeoff_v:g} V): "
        f"preflight could never pass {', '.join(ids)}"
        for key, (cells, ids) in by_key.items()
    ]


def preflight_problems(sections: MissionSections) -> list[str]:
    """Preflight settings that could never, or would seldom, pass; or that pass a link the supervisor calls degraded."""
    preflight, safety = sections.preflight, sections.safety
    if preflight is None or not preflight.enabled:
        return []
    problems = []
    if safety is not None and preflight.min_link_quality < safety.link.degraded_quality:
        problems.append(
            f"preflight.min_link_quality: {preflight.min_link_quality:g} is below safety.link.degraded_quality "
            f"({safety.link.degraded_quality:g}): preflight would pass a link the supervisor counts as degraded"
        )
    mocap, sim = sections.mocap, sections.sim
    if sections.pose_source == "mocap" and mocap is not None and sim is not None and mocap.simulate.enabled:
        noise_m = math.hypot(mocap.simulate.noise_m, sim.pose_noise_m)  # per axis, mocap against the vehicle's own estimate
        if noise_m > 0 and preflight.max_mocap_disagreement_m < noise_m:
            passes = _chi3_cdf(preflight.max_mocap_disagreement_m / noise_m)
            problems.append(
                f"preflight.max_mocap_disagreement_m: {preflight.max_mocap_disagreement_m:g} m is below the simulated noise "
                f"({_n(noise_m)} m per axis from mocap.simulate.noise_m and sim.pose_noise_m): each vehicle would pass "
                f"{passes:.0%} of the time"
            )
    return problems


def _chi3_cdf(x: float) -> float:
    """P(|e| <= x sigma) for a 3-d Gaussian error ``e`` of ``sigma`` per axis."""
    return math.erf(x / math.sqrt(2.0)) - math.sqrt(2.0 / math.pi) * x * math.exp(-x * x / 2.0)


def mocap_body_problems(sections: MissionSections) -> list[str]:
    """With ``pose_source: mocap``, one rigid body per vehicle (a vehicle's body is its ``mocap_body``, else its id)."""
    if sections.pose_source != "mocap":
        return []
    owner: dict[str, tuple[int, str]] = {}
    problems = []
    for index, vehicle in sections.vehicles:
        body = vehicle.mocap_body or vehicle.id
        first_index, first_id = owner.setdefault(body, (index, vehicle.id))
        if first_index != index:
            key = "mocap_body" if vehicle.mocap_body else "id"
            problems.append(
                f"vehicles[{index}].{key}: the mocap body {body!r} is already vehicles[{first_index}] ({first_id})'s: each vehicle needs its own body"
            )
    return problems


CROSS_CHECKS: tuple[Callable[[MissionSections], list[str]], ...] = (
    fence_problems,
    takeoff_problems,
    start_problems,
    goal_problems,
    battery_problems,
    preflight_problems,
    mocap_body_problems,
)
"""The checks :func:`cross_check_problems` runs, in order."""


def cross_check_problems(sections: MissionSections) -> list[str]:
    """Every cross-section problem of a mission, one line each, starting with its key path."""
    return [problem for check in CROSS_CHECKS for problem in check(sections)]
