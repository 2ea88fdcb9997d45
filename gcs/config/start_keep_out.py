"""The floor footprints random starts keep out of: the obstacles a start or its take-off would touch, seen from above.

The simulator places the vehicles a mission file does not place
(:func:`sim.placement.random_floor_positions`); it knows no obstacles, so
the mission hands it plain footprints (:class:`sim.placement.FloorFootprints`):
every obstacle whose exclusion zone (grown by the largest vehicle
``radius_m`` plus ``safety.obstacle_margin_m``, the supervisor's rule)
reaches into the take-off column, from the floor up to ``takeoff.height_m``,
as its outline grown by the same clearance. The mission and ``flysafe
validate`` (:mod:`gcs.config.setup_checks`) use the same footprints.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from gcs.config.models import MissionConfig
from gcs.config.obstacles import ObstacleConfig, label
from gcs.obstacles import Box
from sim.placement import NO_FOOTPRINTS, FloorFootprints


def start_keep_out(
    obstacles: Sequence[ObstacleConfig], radii_m: Iterable[float], margin_m: float, floor_z_m: float, takeoff_height_m: float
) -> FloorFootprints:
    """The footprints of the obstacles whose zones reach between the floor and the take-off height (none without obstacles)."""
    if not obstacles:
        return NO_FOOTPRINTS
    clearance_m = max(radii_m, default=0.0) + margin_m
    top_m = floor_z_m + takeoff_height_m
    rectangles = []
    for index, item in enumerate(obstacles):
        shape = item.shape(index)
        if isinstance(shape, Box):
            low, high, radius = shape.min_m[:2], shape.max_m[:2], clearance_m
            z_min, z_max = shape.min_m[2], shape.max_m[2]
        else:
            low = high = shape.center_m
            radius, z_min, z_max = shape.radius_m + clearance_m, shape.z_min_m, shape.z_max_m
        if z_min - clearance_m < top_m and z_max + clearance_m > floor_z_m:
            rectangles.append((low, high, radius, label(shape, index)))
    return FloorFootprints.of(rectangles) if rectangles else NO_FOOTPRINTS


def mission_keep_out(config: MissionConfig) -> FloorFootprints:
    """:func:`start_keep_out` of a whole mission."""
    return start_keep_out(
        config.obstacles,
        (vehicle.radius_m for vehicle in config.vehicles),
        config.safety.obstacle_margin_m,
        config.arena.min_m[2],
        config.takeoff.height_m,
    )
