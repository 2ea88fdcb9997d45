"""What ``flysafe validate`` refuses about obstacles: goals and starts inside one, and a flight volume cut in two.

A vehicle keeps out of every obstacle grown by its ``radius_m`` plus
``safety.obstacle_margin_m`` (its *exclusion zone*, the supervisor's rule),
so these checks use the same zones:

- a goal inside a zone (of the largest vehicle) could never be reached;
- a start inside its vehicle's zone, or one whose take-off column (straight
  up to ``takeoff.height_m``) passes through it, would take off into it;
- (a simulated vehicle with no ``initial_position_m`` is placed at random
  outside every zone that reaches its take-off column:
  :mod:`gcs.config.start_keep_out`, checked by :mod:`gcs.config.setup_checks`;
  but when the obstacles cut the take-off height into parts it must be given
  its start, since a random one could be cut off);
- connectivity: the geofence is rasterised into cells of about
  :data:`CELL_M` (coarser for big volumes, at most :data:`MAX_CELLS`), a
  cell is free when its centre is outside every zone, the free cells are
  labelled into 6-connected components (``scipy.ndimage.label``), and every
  goal and every take-off point must lie in the component of the first
  take-off point. The message names the obstacles that wall the parts off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from gcs.config.cross_checks import fence_of
from gcs.config.obstacles import label, obstacle_set
from gcs.config.sections import MissionSections
from gcs.obstacles import ObstacleSet

SIM_DRIVER = "sim"
CELL_M = 0.1
"""The connectivity grid's cell size for arenas small enough."""
MAX_CELLS = 400_000
"""The grid never has more cells than this (its cells grow instead)."""
CHUNK_DISTANCES = 500_000
"""The rasterisation computes at most this many point-obstacle distances at once (a few tens of MB)."""
COLUMN_STEP_M = 0.05
"""The take-off column is checked at points this far apart."""


def _point(point: np.ndarray) -> str:
    return "[" + ", ".join(f"{value:g}" for value in np.asarray(point, dtype=float).tolist()) + "]"


def _clearance_m(sections: MissionSections) -> float | None:
    if sections.safety is None or not sections.vehicles:
        return None
    return max(vehicle.radius_m for _, vehicle in sections.vehicles) + sections.safety.obstacle_margin_m


def _clearance_words(sections: MissionSections, clearance_m: float) -> str:
    assert sections.safety is not None
    return (
        f"grown by {clearance_m:g} m (the largest vehicle radius_m plus safety.obstacle_margin_m {sections.safety.obstacle_margin_m:g} m)"
    )


def _names(obstacles: ObstacleSet, indices: list[int]) -> str:
    return ", ".join(label(obstacles.shapes[index], index) for index in indices)


def goal_problems(sections: MissionSections) -> list[str]:
    """Goals inside an obstacle's exclusion zone."""
    clearance_m = _clearance_m(sections)
    if not sections.obstacles or sections.goals is None or clearance_m is None:
        return []
    zones = obstacle_set(sections.obstacles, clearance_m)
    return [
        f"goals.positions_m[{index}]: {_point(np.array(goal))} is inside {_names(zones, inside)} "
        f"{_clearance_words(sections, clearance_m)}: no vehicle may fly there"
        for index, goal in enumerate(sections.goals.positions_m)
        if (inside := zones.containing(goal))
    ]


def start_problems(sections: MissionSections) -> list[str]:
    """Starts inside a zone or under one (the take-off column)."""
    if not sections.obstacles or sections.safety is None:
        return []
    problems = []
    margin_m = sections.safety.obstacle_margin_m
    takeoff_m = sections.takeoff.height_m if sections.takeoff is not None else None
    floor_m = sections.arena.min_m[2] if sections.arena is not None else 0.0
    for index, vehicle in sections.vehicles:
        if vehicle.initial_position_m is None:  # a simulated one is placed outside the obstacles (gcs.config.start_keep_out)
            continue
        zones = obstacle_set(sections.obstacles, vehicle.radius_m + margin_m)
        start = np.array(vehicle.initial_position_m, dtype=float)
        words = f"grown by {vehicle.radius_m + margin_m:g} m (its radius_m plus safety.obstacle_margin_m {margin_m:g} m)"
        if inside := zones.containing(start):
            problems.append(f"vehicles[{index}].initial_position_m: {_point(start)} is inside {_names(zones, inside)} {words}")
            continue
        if takeoff_m is None or floor_m + takeoff_m <= start[2]:
            continue
        heights = np.arange(start[2], floor_m + takeoff_m + COLUMN_STEP_M / 2, COLUMN_STEP_M)
        column = np.column_stack(
            [np.full_like(heights, start[0]), np.full_like(heights, start[1]), np.minimum(heights, floor_m + takeoff_m)]
        )
        blocked = np.flatnonzero(np.any(zones.signed_distance_m(column) < 0.0, axis=0)).tolist()
        if blocked:
            problems.append(
                f"vehicles[{index}].initial_position_m: {_point(start)}: its take-off to takeoff.height_m ({takeoff_m:g} m) "
                f"climbs into {_names(zones, blocked)} {words}"
            )
    return problems


@dataclass(frozen=True)
class FreeSpace:
    """The geofence as cells: centres ``(X, Y, Z, 3)``, free ones labelled by component (0: blocked)."""

    centres_m: np.ndarray
    labels: np.ndarray
    nearest_free: np.ndarray  # (3, X, Y, Z): the index of the nearest free cell of every cell

    def component_of(self, point_m: np.ndarray) -> int:
        """The component of the free cell nearest to ``point_m`` (0 when nothing is free)."""
        low = self.centres_m[0, 0, 0]
        shape = np.array(self.labels.shape)
        step = (self.centres_m[-1, -1, -1] - low) / np.maximum(shape - 1, 1)
        cell = np.clip(np.round((np.asarray(point_m, dtype=float) - low) / np.where(step > 0, step, 1.0)), 0, shape - 1).astype(int)
        nearest = self.nearest_free[(slice(None), *cell)]
        return int(self.labels[tuple(nearest)])


def free_space(low_m: np.ndarray, high_m: np.ndarray, zones: ObstacleSet) -> FreeSpace:
    """Rasterise the box ``[low_m, high_m]`` and label its free cells (outside every zone) by 6-connected component."""
    extent = np.maximum(high_m - low_m, 1e-9)
    cell_m = max(CELL_M, float(np.cbrt(np.prod(extent) / MAX_CELLS)))
    counts = np.maximum(np.ceil(extent / cell_m).astype(int), 1)
    axes = [low_m[axis] + (np.arange(counts[axis]) + 0.5) * extent[axis] / counts[axis] for axis in range(3)]
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    free = ~_inside_in_chunks(zones, centres.reshape(-1, 3)).reshape(centres.shape[:-1])
    labels, _ = ndimage.label(free)
    _, nearest = ndimage.distance_transform_edt(~free, return_indices=True)
    return FreeSpace(centres, labels, nearest)


def _inside_in_chunks(zones: ObstacleSet, points_m: np.ndarray) -> np.ndarray:
    """:meth:`ObstacleSet.inside` of many points, a slice at a time (at most :data:`CHUNK_DISTANCES` distances at once)."""
    step = max(1, CHUNK_DISTANCES // max(len(zones), 1))
    return np.concatenate([zones.inside(points_m[start : start + step]) for start in range(0, len(points_m), step)])


def connectivity_problems(sections: MissionSections) -> list[str]:
    """Every goal and take-off point in the same part of the flight volume as the first take-off point."""
    clearance_m = _clearance_m(sections)
    arena, safety, goals = sections.arena, sections.safety, sections.goals
    if not sections.obstacles or clearance_m is None or arena is None or safety is None or goals is None:
        return []
    fence = fence_of(arena, safety)
    if fence.empty:
        return []
    zones = obstacle_set(sections.obstacles, clearance_m)
    space = free_space(fence.low_m, fence.high_m, zones)
    takeoff_z = arena.min_m[2] + (sections.takeoff.height_m if sections.takeoff is not None else 0.0)
    places: list[tuple[str, np.ndarray]] = [
        (f"vehicles[{index}] ({vehicle.id})'s take-off point", np.array([*vehicle.initial_position_m[:2], takeoff_z]))
        for index, vehicle in sections.vehicles
        if vehicle.initial_position_m is not None
    ]
    places += [(f"goals.positions_m[{index}]", np.array(goal, dtype=float)) for index, goal in enumerate(goals.positions_m)]
    components = [space.component_of(point) for _, point in places]
    if not components or components[0] == 0:
        return []
    reference_name, reference_point = places[0]
    problems = _random_start_problems(sections, space, zones, takeoff_z, (components[0], reference_name), clearance_m)
    for (name, point), component in zip(places[1:], components[1:], strict=True):
        if component != components[0]:
            walls = _walls_between(space, zones, components[0], component)
            key = name.split(" ")[0] if name.startswith("goals") else name.split(" ")[0] + ".initial_position_m"
            problems.append(
                f"{key}: {_point(point)} cannot be reached from {reference_name} {_point(reference_point)}: "
                f"{_names(zones, walls) or 'the obstacles'} {_clearance_words(sections, clearance_m)} cut the flight volume into parts"
            )
    return problems


def _random_start_problems(
    sections: MissionSections, space: FreeSpace, zones: ObstacleSet, takeoff_z: float, reference: tuple[int, str], clearance_m: float
) -> list[str]:
    """Simulated vehicles without a start when the take-off height holds a part of the flight volume other than the
    reference's (the first take-off point, or goal): a random start could land there, cut off."""
    component, reference_name = reference
    unplaced = [
        (index, vehicle) for index, vehicle in sections.vehicles if vehicle.driver == SIM_DRIVER and vehicle.initial_position_m is None
    ]
    if not unplaced:
        return []
    layer = int(np.argmin(np.abs(space.centres_m[0, 0, :, 2] - takeoff_z)))
    others = sorted(set(np.unique(space.labels[:, :, layer]).tolist()) - {0, component})
    if not others:
        return []
    walls = _walls_between(space, zones, component, others[0])
    return [
        f"vehicles[{index}].initial_position_m: missing: {_names(zones, walls) or 'the obstacles'} {_clearance_words(sections, clearance_m)} "
        f"cut the flight volume into parts, and a random start could fall in one {reference_name} cannot reach: give this vehicle its start"
        for index, _ in unplaced
    ]


def _walls_between(space: FreeSpace, zones: ObstacleSet, first: int, second: int) -> list[int]:
    """The obstacles whose zones border both components (all that border ``first`` when none borders both)."""
    bordering = [_bordering(space, zones, component) for component in (first, second)]
    both = bordering[0] & bordering[1] if second else set()
    return sorted(both or bordering[0])


def _bordering(space: FreeSpace, zones: ObstacleSet, component: int) -> set[int]:
    """The obstacles whose zones hold a blocked cell next to the component ``component``."""
    border = ndimage.binary_dilation(space.labels == component) & (space.labels == 0)
    cells = space.centres_m[border]
    if not len(cells):
        return set()
    return set(np.flatnonzero(np.any(zones.signed_distance_m(cells) < 0.0, axis=0)).tolist())


OBSTACLE_CHECKS = (goal_problems, start_problems, connectivity_problems)
"""The obstacle checks, in the order :func:`obstacle_problems` runs them."""


def obstacle_problems(sections: MissionSections) -> list[str]:
    """Every obstacle problem of a mission, one line each, starting with its key path."""
    return [problem for check in OBSTACLE_CHECKS for problem in check(sections)]
