"""The ``obstacles:`` section of a mission file: boxes and vertical cylinders no vehicle may enter.

Each item is one shape, with an optional ``name``::

    obstacles:
      - {name: pillar-a, cylinder: {center_m: [5.0, 3.0], radius_m: 0.4, z_min_m: 0.0, z_max_m: 5.0}}
      - {name: no-fly, box: {min_m: [4.5, 7.0, 0.0], max_m: [6.0, 8.5, 5.0]}}

:func:`obstacle_set` turns the section into the :class:`gcs.obstacles.ObstacleSet`
the algorithm, the supervisor and the displays use.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, model_validator

from gcs.obstacles import Box, Cylinder, ObstacleSet, Shape

Vector2 = tuple[float, float]
Vector3 = tuple[float, float, float]


class _StrictSection(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=False, allow_inf_nan=False)


class BoxShapeConfig(_StrictSection):
    """An axis-aligned box, world ENU metres."""

    min_m: Vector3
    max_m: Vector3

    @model_validator(mode="after")
    def _ordered(self) -> BoxShapeConfig:
        problems = [
            f"max_m[{axis}]: must be greater than min_m[{axis}] ({low:g}), got {high:g}"
            for axis, (low, high) in enumerate(zip(self.min_m, self.max_m, strict=True))
            if not high > low
        ]
        if problems:
            raise ValueError("\n".join(problems))
        return self


class CylinderShapeConfig(_StrictSection):
    """A vertical cylinder: its axis at ``center_m`` (x, y), from ``z_min_m`` up to ``z_max_m``."""

    center_m: Vector2
    radius_m: Annotated[float, Field(gt=0)]
    z_min_m: float
    z_max_m: float

    @model_validator(mode="after")
    def _ordered(self) -> CylinderShapeConfig:
        if not self.z_max_m > self.z_min_m:
            raise ValueError(f"z_max_m: must be greater than z_min_m ({self.z_min_m:g}), got {self.z_max_m:g}")
        return self


class ObstacleConfig(_StrictSection):
    """One obstacle: exactly one of ``box`` or ``cylinder``, and an optional name."""

    name: Annotated[str, Field(min_length=1)] | None = None
    box: BoxShapeConfig | None = None
    cylinder: CylinderShapeConfig | None = None

    @model_validator(mode="after")
    def _one_shape(self) -> ObstacleConfig:
        if self.box is None and self.cylinder is None:
            raise ValueError(
                "box: missing: give the obstacle's shape, a box (min_m, max_m) or a cylinder (center_m, radius_m, z_min_m, z_max_m)"
            )
        if self.box is not None and self.cylinder is not None:
            raise ValueError("cylinder: an obstacle has one shape: give either box or cylinder, not both")
        return self

    def shape(self, index: int) -> Shape:
        """The geometry of this obstacle, item ``index`` of the list (which names it when it has no name)."""
        name = self.name or f"obstacles[{index}]"
        if self.box is not None:
            return Box(name, self.box.min_m, self.box.max_m)
        assert self.cylinder is not None  # _one_shape
        cylinder = self.cylinder
        return Cylinder(name, cylinder.center_m, cylinder.radius_m, cylinder.z_min_m, cylinder.z_max_m)


def obstacle_set(obstacles: Sequence[ObstacleConfig], clearance_m: float = 0.0) -> ObstacleSet:
    """The obstacles of a mission as geometry, grown by ``clearance_m``."""
    return ObstacleSet.of((item.shape(index) for index, item in enumerate(obstacles)), clearance_m)


def shape_record(shape: Shape) -> dict[str, Any]:
    """A shape as a mission file's obstacle item (JSON-ready), its name included."""
    if isinstance(shape, Box):
        return {"name": shape.name, shape.kind.value: {"min_m": list(shape.min_m), "max_m": list(shape.max_m)}}
    dimensions = {"center_m": list(shape.center_m), "radius_m": shape.radius_m, "z_min_m": shape.z_min_m, "z_max_m": shape.z_max_m}
    return {"name": shape.name, shape.kind.value: dimensions}


def shape_of_record(record: Any, index: int) -> Shape:
    """The inverse of :func:`shape_record` (a record that is not an obstacle item raises ``pydantic.ValidationError``)."""
    return ObstacleConfig.model_validate(record).shape(index)


def label(shape: Shape, index: int) -> str:
    """How messages name obstacle ``index``: its key path, and its name when it has its own."""
    key = f"obstacles[{index}]"
    return key if shape.name == key else f"{key} ({shape.name})"


def field_obstacles(obstacles: Sequence[ObstacleConfig], radii_m: Iterable[float], margin_m: float) -> ObstacleSet | None:
    """The obstacles as the swarm algorithm sees them: grown by the largest vehicle radius and ``safety.obstacle_margin_m``.

    The algorithm's obstacle field acts from that surface, the one the
    supervisor keeps every vehicle out of; ``None`` with no obstacles.
    """
    if not obstacles:
        return None
    return obstacle_set(obstacles, max(radii_m, default=0.0) + margin_m)
