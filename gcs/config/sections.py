"""The sections of a mission that validated, for the checks across sections.

A whole :class:`MissionConfig` gives every section; a file that failed
validation gives those that validate on their own (``None`` for the rest),
so the cross checks can still report what they find in the valid parts
alongside the loader's problems. A check that needs a missing section skips.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from pydantic import BaseModel, TypeAdapter, ValidationError

from gcs.config.models import (
    AlgorithmConfig,
    ArenaConfig,
    GoalsConfig,
    LoopConfig,
    MissionConfig,
    MocapConfig,
    PreflightConfig,
    SafetyConfig,
    SimConfig,
    TakeoffConfig,
    VehicleConfig,
)
from gcs.config.obstacles import ObstacleConfig

PoseSource = Literal["telemetry", "mocap"]
_POSE_SOURCE = TypeAdapter(PoseSource)


@dataclass(frozen=True)
class MissionSections:
    """The validated sections of a mission; ``None`` where a section did not validate.

    ``vehicles`` holds (index in the file, vehicle) for every vehicle that
    validated; ``all_vehicles`` says whether that is all of them.
    """

    arena: ArenaConfig | None
    vehicles: tuple[tuple[int, VehicleConfig], ...]
    all_vehicles: bool
    goals: GoalsConfig | None
    algorithm: AlgorithmConfig | None
    safety: SafetyConfig | None
    takeoff: TakeoffConfig | None
    preflight: PreflightConfig | None
    sim: SimConfig | None
    mocap: MocapConfig | None
    loop: LoopConfig | None
    pose_source: PoseSource | None
    obstacles: tuple[ObstacleConfig, ...] | None = ()  # None: some obstacle did not validate
    seed: int | None = 0  # None: the seed did not validate

    @classmethod
    def of(cls, config: MissionConfig) -> MissionSections:
        """Every section of a valid mission."""
        return cls(
            arena=config.arena,
            vehicles=tuple(enumerate(config.vehicles)),
            all_vehicles=True,
            goals=config.goals,
            algorithm=config.algorithm,
            safety=config.safety,
            takeoff=config.takeoff,
            preflight=config.preflight,
            sim=config.sim,
            mocap=config.mocap,
            loop=config.loop,
            pose_source=config.pose_source,
            obstacles=tuple(config.obstacles),
            seed=config.seed,
        )

    @classmethod
    def from_raw(cls, raw: Mapping[str, Any]) -> MissionSections:
        """The sections of a mission file's top-level mapping that validate on their own."""
        vehicles_raw = raw.get("vehicles")
        items = vehicles_raw if isinstance(vehicles_raw, list) else []
        vehicles = tuple((index, vehicle) for index, item in enumerate(items) if (vehicle := _valid(VehicleConfig, item)) is not None)
        try:
            pose_source: PoseSource | None = _POSE_SOURCE.validate_python(raw.get("pose_source", "telemetry"))
        except ValidationError:
            pose_source = None
        return cls(
            arena=_valid(ArenaConfig, raw.get("arena")),
            vehicles=vehicles,
            all_vehicles=bool(items) and len(vehicles) == len(items),
            goals=_valid(GoalsConfig, raw.get("goals")),
            algorithm=_valid(AlgorithmConfig, raw.get("algorithm", {})),
            safety=_valid(SafetyConfig, raw.get("safety", {})),
            takeoff=_valid(TakeoffConfig, raw.get("takeoff", {})),
            preflight=_valid(PreflightConfig, raw.get("preflight", {})),
            sim=_valid(SimConfig, raw.get("sim", {})),
            mocap=_valid(MocapConfig, raw.get("mocap", {})),
            loop=_valid(LoopConfig, raw.get("loop", {})),
            pose_source=pose_source,
            obstacles=_valid_obstacles(raw.get("obstacles", [])),
            seed=_valid_seed(raw.get("seed", 0)),
        )

    @property
    def separation_m(self) -> float | None:
        """The separation distance (``safety.separation_m``, else the algorithm's safety distance)."""
        if self.safety is not None and self.safety.separation_m is not None:
            return self.safety.separation_m
        if self.algorithm is None:
            return None
        try:
            return self.algorithm.to_params().safety_distance_m
        except (TypeError, ValueError):
            return None

    @property
    def separation_key(self) -> str:
        """Where the separation distance comes from, as a key path."""
        if self.safety is not None and self.safety.separation_m is not None:
            return "safety.separation_m"
        return "the algorithm's safety distance"


def _valid_seed(value: Any) -> int | None:
    """The mission's seed, or ``None`` when it is not a whole number >= 0 (the loader names that problem)."""
    return value if isinstance(value, int) and not isinstance(value, bool) and value >= 0 else None


def _valid_obstacles(value: Any) -> tuple[ObstacleConfig, ...] | None:
    """Every obstacle of the ``obstacles`` list, or ``None`` when any does not validate (a check then skips)."""
    items = value if isinstance(value, list) else None
    obstacles = [_valid(ObstacleConfig, item) for item in items] if items is not None else [None]
    valid = tuple(item for item in obstacles if item is not None)
    return valid if len(valid) == len(obstacles) else None


def _valid(model: type[BaseModel], value: Any) -> Any:
    if value is None:
        return None
    try:
        return model.model_validate(value)
    except ValidationError:
        return None
