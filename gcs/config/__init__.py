"""Mission configuration: YAML -> typed, validated objects."""

from gcs.config.models import (
    AlgorithmConfig,
    ArenaConfig,
    BreachAction,
    DowndraftConfig,
    GoalsConfig,
    LogConfig,
    LoopConfig,
    MissionConfig,
    MocapConfig,
    MocapSimConfig,
    SafetyConfig,
    SimConfig,
    TakeoffConfig,
    VehicleConfig,
)

__all__ = [
    "AlgorithmConfig",
    "ArenaConfig",
    "BreachAction",
    "DowndraftConfig",
    "GoalsConfig",
    "LogConfig",
    "LoopConfig",
    "MissionConfig",
    "MocapConfig",
    "MocapSimConfig",
    "SafetyConfig",
    "SimConfig",
    "TakeoffConfig",
    "VehicleConfig",
]
