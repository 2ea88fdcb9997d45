"""Dense reference: ``gcs/safety/state.py`` as it was with ``(N, N)`` pair arrays (commit 95c885d), frozen.

The supervisor's memory between ticks: explicit, immutable, passed in and out."""

from __future__ import annotations

import types
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from gcs.safety.commands import Command, OperatorMode

RULES = (
    "speed_limit",
    "accel_limit",
    "geofence",
    "downdraft",
)
"""The rules that can change a setpoint, in the order they run."""


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.array(array, copy=True)
    array.flags.writeable = False
    return array


@dataclass(frozen=True, eq=False)
class SupervisorState:
    """Everything the supervisor remembers of the flight so far.

    Array shapes for N vehicles: ``setpoints_mps`` and ``last_positions_m``
    ``(N, 3)``; ``latched_commands``, ``breached``, ``pose_stale``,
    ``link_lost``, ``malformed`` and ``last_pose_time_s`` ``(N,)``; ``close_pairs`` ``(N, N)``
    (symmetric). ``last_pose_time_s`` and ``last_positions_m`` are NaN until a
    vehicle's first valid pose. ``intervention_counts`` counts, by rule, the
    vehicle-ticks the rule changed a setpoint; ``dropped_inputs`` counts
    vehicle rows with malformed (non-finite or negative-age) input.
    """

    setpoints_mps: np.ndarray
    latched_commands: np.ndarray
    close_pairs: np.ndarray
    min_separation_m: float
    breached: np.ndarray
    pose_stale: np.ndarray
    link_lost: np.ndarray
    last_pose_time_s: np.ndarray
    last_positions_m: np.ndarray
    intervention_counts: Mapping[str, int]
    operator_mode: OperatorMode
    malformed: np.ndarray
    dropped_inputs: int = 0
    # the per-vehicle rules' memory, as in gcs.safety.state
    pose_braked: np.ndarray = None  # type: ignore[assignment]
    battery_low_since_s: np.ndarray = None  # type: ignore[assignment]
    battery_alarm: np.ndarray = None  # type: ignore[assignment]
    link_low_since_s: np.ndarray = None  # type: ignore[assignment]
    link_degraded: np.ndarray = None  # type: ignore[assignment]

    def __post_init__(self) -> None:
        count = int(np.shape(self.latched_commands)[0])
        defaults = {
            "pose_braked": np.zeros(count, dtype=bool),
            "battery_low_since_s": np.full(count, np.nan),
            "battery_alarm": np.zeros(count, dtype=np.int8),
            "link_low_since_s": np.full(count, np.nan),
            "link_degraded": np.zeros(count, dtype=bool),
        }
        for name, default in defaults.items():
            if getattr(self, name) is None:
                object.__setattr__(self, name, default)
        for name in (
            "setpoints_mps",
            "latched_commands",
            "close_pairs",
            "breached",
            "pose_stale",
            "link_lost",
            "last_pose_time_s",
            "last_positions_m",
            "malformed",
            *defaults,
        ):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        object.__setattr__(self, "intervention_counts", types.MappingProxyType(dict(self.intervention_counts)))
        object.__setattr__(self, "operator_mode", OperatorMode(self.operator_mode))

    @classmethod
    def initial(cls, vehicle_count: int) -> SupervisorState:
        """The state before the first tick: nothing latched, nothing seen."""
        count = int(vehicle_count)
        if count < 0:
            raise ValueError(f"vehicle_count must be >= 0, got {vehicle_count}")
        return cls(
            setpoints_mps=np.zeros((count, 3)),
            latched_commands=np.full(count, Command.FLY, dtype=np.int8),
            close_pairs=np.zeros((count, count), dtype=bool),
            min_separation_m=float("inf"),
            breached=np.zeros(count, dtype=bool),
            pose_stale=np.zeros(count, dtype=bool),
            link_lost=np.zeros(count, dtype=bool),
            last_pose_time_s=np.full(count, np.nan),
            last_positions_m=np.full((count, 3), np.nan),
            intervention_counts=dict.fromkeys(RULES, 0),
            operator_mode=OperatorMode.NONE,
            malformed=np.zeros(count, dtype=bool),
        )

    @property
    def vehicle_count(self) -> int:
        return int(self.latched_commands.shape[0])

    def with_changes(self, **changes: object) -> SupervisorState:
        """A copy with some fields replaced."""
        return replace(self, **changes)
