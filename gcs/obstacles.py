"""Obstacle geometry: boxes and vertical cylinders, and the signed distance to them.

Pure numpy, vectorised over points ``(..., 3)`` and the ``M`` obstacles of an
:class:`ObstacleSet`: :meth:`ObstacleSet.signed_distance_m` gives the signed
distance from every point to every obstacle's surface, ``(..., M)``
(negative inside), and :meth:`ObstacleSet.distance_and_normal` adds the
outward unit normal ``(..., M, 3)``: the direction in which the distance
grows fastest (from the nearest surface point to the point outside; out
through the nearest face inside).

Both shapes are convex, so their signed distance is a convex function of
the point: for any ``y``, ``d(y) >= d(x) + n(x) . (y - x)``. The supervisor's
obstacle rule (:mod:`gcs.safety.obstacles`) rests on that: a step that does
not close the distance along the normal by more than the gap never enters.

A ``clearance_m`` inflates every obstacle by that distance (its surface is
then the set of points that far from the shape, rounded at edges and
corners); :meth:`ObstacleSet.inflated` adds to it. The world frame is ENU
metres (x east, y north, z up).
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from sim.kernel.neighbours import squared_norm

Vector2 = tuple[float, float]
Vector3 = tuple[float, float, float]


class ObstacleKind(enum.StrEnum):
    """The shapes an obstacle can have (the mission file's key of each)."""

    BOX = "box"
    CYLINDER = "cylinder"


@dataclass(frozen=True)
class Box:
    """An axis-aligned box ``[min_m, max_m]``."""

    name: str
    min_m: Vector3
    max_m: Vector3

    kind: ClassVar[ObstacleKind] = ObstacleKind.BOX

    def __post_init__(self) -> None:
        if not all(low < high for low, high in zip(self.min_m, self.max_m, strict=True)):
            raise ValueError(f"obstacle {self.name!r}: max_m {self.max_m} must be above min_m {self.min_m} on every axis")


@dataclass(frozen=True)
class Cylinder:
    """A vertical cylinder: its axis at ``center_m`` (x, y), from ``z_min_m`` up to ``z_max_m``."""

    name: str
    center_m: Vector2
    radius_m: float
    z_min_m: float
    z_max_m: float

    kind: ClassVar[ObstacleKind] = ObstacleKind.CYLINDER

    def __post_init__(self) -> None:
        if not self.radius_m > 0 or not self.z_max_m > self.z_min_m:
            raise ValueError(f"obstacle {self.name!r}: needs radius_m > 0 and z_max_m > z_min_m")


Shape = Box | Cylinder


@dataclass(frozen=True, eq=False)
class ObstacleSet:
    """``M`` obstacles as arrays: a centre and half extents each, and which are cylinders.

    A box's half extents are half its sides; a cylinder's are
    ``(radius, radius, half height)``. ``shapes`` keeps the obstacles as
    given (names, for messages and drawing).
    """

    shapes: tuple[Shape, ...]
    centre_m: np.ndarray  # (M, 3)
    half_extent_m: np.ndarray  # (M, 3)
    cylinder: np.ndarray  # (M,) bool
    clearance_m: float = 0.0

    @classmethod
    def of(cls, shapes: Iterable[Shape], clearance_m: float = 0.0) -> ObstacleSet:
        items = tuple(shapes)
        centre = np.zeros((len(items), 3))
        half = np.zeros((len(items), 3))
        for index, shape in enumerate(items):
            if isinstance(shape, Box):
                low, high = np.array(shape.min_m, dtype=float), np.array(shape.max_m, dtype=float)
                centre[index], half[index] = (low + high) / 2.0, (high - low) / 2.0
            else:
                z_centre, z_half = (shape.z_min_m + shape.z_max_m) / 2.0, (shape.z_max_m - shape.z_min_m) / 2.0
                centre[index] = (*shape.center_m, z_centre)
                half[index] = (shape.radius_m, shape.radius_m, z_half)
        cylinder = np.array([isinstance(shape, Cylinder) for shape in items], dtype=bool)
        for array in (centre, half, cylinder):
            array.flags.writeable = False
        return cls(items, centre, half, cylinder, float(clearance_m))

    def __len__(self) -> int:
        return len(self.shapes)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(shape.name for shape in self.shapes)

    def inflated(self, by_m: float) -> ObstacleSet:
        """The same obstacles grown by ``by_m`` more on every side."""
        return ObstacleSet(self.shapes, self.centre_m, self.half_extent_m, self.cylinder, self.clearance_m + float(by_m))

    def _local(self, points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Offsets from each centre ``(..., M, 3)``, and ``q`` ``(..., M, 3)``: how far past each half extent.

        A box's ``q`` is ``|offset| - half`` per axis; a cylinder's is
        ``(radial - radius, -inf, |dz| - half height)`` (one radial axis).
        Also the horizontal distance from each axis ``(..., M)``.
        """
        offset = np.asarray(points_m, dtype=float)[..., None, :] - self.centre_m
        radial = np.sqrt(offset[..., 0] ** 2 + offset[..., 1] ** 2)
        q = np.abs(offset) - self.half_extent_m
        q_radial = radial - self.half_extent_m[:, 0]
        q[..., 0] = np.where(self.cylinder, q_radial, q[..., 0])
        q[..., 1] = np.where(self.cylinder, -np.inf, q[..., 1])
        return offset, q, radial

    @staticmethod
    def _distance_of(q: np.ndarray) -> np.ndarray:
        """Signed distance from ``q``: the length of its positive part outside, its largest component inside."""
        outside = np.maximum(q, 0.0)
        return np.sqrt(squared_norm(outside)) + np.minimum(q.max(axis=-1), 0.0)

    def signed_distance_m(self, points_m: np.ndarray) -> np.ndarray:
        """Signed distance from every point to every (inflated) obstacle's surface: ``(..., 3) -> (..., M)``."""
        _, q, _ = self._local(points_m)
        return self._distance_of(q) - self.clearance_m

    def distance_and_normal(self, points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distances ``(..., M)`` and outward unit normals ``(..., M, 3)`` at every point."""
        offset, q, radial = self._local(points_m)
        distance = self._distance_of(q)
        outside = np.maximum(q, 0.0)
        inside = distance <= 0.0
        # Inside: out through the nearest face (the largest component of q); outside: along q's positive part.
        face = q.argmax(axis=-1)
        one_hot = (face[..., None] == np.arange(3)).astype(float)
        length = np.sqrt(squared_norm(outside))[..., None]
        local = np.where(inside[..., None], one_hot, outside / np.where(length > 0.0, length, 1.0))
        sign = np.where(offset >= 0.0, 1.0, -1.0)
        box_normal = local * sign
        # A cylinder's radial component points along the horizontal offset (east on the axis itself).
        on_axis = radial < 1e-12
        radial_x = np.where(on_axis, 1.0, offset[..., 0] / np.where(on_axis, 1.0, radial))
        radial_y = np.where(on_axis, 0.0, offset[..., 1] / np.where(on_axis, 1.0, radial))
        cylinder_normal = np.stack([local[..., 0] * radial_x, local[..., 0] * radial_y, box_normal[..., 2]], axis=-1)
        normal = np.where(self.cylinder[:, None], cylinder_normal, box_normal)
        return distance - self.clearance_m, normal

    def inside(self, points_m: np.ndarray) -> np.ndarray:
        """``(...)`` True where a point is strictly inside any (inflated) obstacle."""
        if not len(self):
            return np.zeros(np.shape(points_m)[:-1], dtype=bool)
        return np.any(self.signed_distance_m(points_m) < 0.0, axis=-1)

    def containing(self, point_m: Sequence[float] | np.ndarray) -> list[int]:
        """The indices of the obstacles one point is strictly inside."""
        return np.flatnonzero(self.signed_distance_m(np.asarray(point_m, dtype=float)) < 0.0).tolist()

    def covers_xy(self, points_xy_m: np.ndarray) -> np.ndarray:
        """``(..., M)`` True where an x-y point lies in an (inflated) obstacle's footprint seen from above."""
        offset = np.asarray(points_xy_m, dtype=float)[..., None, :] - self.centre_m[:, :2]
        half = self.half_extent_m[:, :2] + self.clearance_m
        in_box = np.all(np.abs(offset) <= half, axis=-1)
        in_disc = offset[..., 0] ** 2 + offset[..., 1] ** 2 <= half[:, 0] ** 2
        return np.where(self.cylinder, in_disc, in_box)
