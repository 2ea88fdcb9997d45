"""The supervisor's memory between ticks: explicit, immutable, passed in and out."""

from __future__ import annotations

import types
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from gcs.safety.battery import BatteryAlarm
from gcs.safety.commands import Command, OperatorMode
from gcs.safety.pairs import pairs_of_keys
from gcs.safety.rules import RULES, Rule


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.array(array, copy=True)
    array.flags.writeable = False
    return array


@dataclass(frozen=True, eq=False)
class SupervisorState:
    """Everything the supervisor remembers of the flight so far.

    Array shapes for N vehicles: ``setpoints_mps`` and ``last_positions_m``
    ``(N, 3)``; ``latched_commands``, ``breached``, ``pose_stale``,
    ``link_lost``, ``malformed`` and ``last_pose_time_s`` ``(N,)``.
    ``close_pairs`` lists the pairs in the separation monitor's close state as
    sorted int64 pair keys ``a * N + b`` with ``a < b`` (see
    :meth:`close_pair_indices`): its size follows the number of close pairs,
    not N squared. ``last_pose_time_s`` and ``last_positions_m`` are NaN until a
    vehicle's first valid pose. ``intervention_counts`` counts, by rule, the
    vehicle-ticks the rule changed a setpoint; ``dropped_inputs`` counts
    vehicle rows with malformed (non-finite or negative-age) input.

    The per-vehicle memory of the battery, link and pose-brake rules, all
    ``(N,)``: ``pose_braked`` (the pose is older than ``pose_brake_s``),
    ``battery_low_since_s`` and ``link_low_since_s`` (when the reading went
    below ``low`` / ``degraded_quality``, NaN while it is not),
    ``battery_alarm`` (:class:`BatteryAlarm` already acted on, never lowered),
    ``link_degraded``, ``column_held`` (held by :meth:`Supervisor.watch`
    above another vehicle's column) and ``obstacle_inside`` (found inside an
    obstacle's exclusion zone at the last tick). Left out, they start empty (nothing seen).

    The operator's holds: ``operator_held`` ``(N,)`` (the vehicles the operator
    holds in place until resumed) and ``search_paused`` (the whole swarm holds;
    the search's bests are kept by the mission).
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
    intervention_counts: Mapping[Rule, int]
    operator_mode: OperatorMode
    malformed: np.ndarray
    dropped_inputs: int = 0
    pose_braked: np.ndarray = None  # type: ignore[assignment]  # filled in __post_init__
    battery_low_since_s: np.ndarray = None  # type: ignore[assignment]  # filled in __post_init__
    battery_alarm: np.ndarray = None  # type: ignore[assignment]  # filled in __post_init__
    link_low_since_s: np.ndarray = None  # type: ignore[assignment]  # filled in __post_init__
    link_degraded: np.ndarray = None  # type: ignore[assignment]  # filled in __post_init__
    column_held: np.ndarray = None  # type: ignore[assignment]  # filled in __post_init__
    operator_held: np.ndarray = None  # type: ignore[assignment]  # filled in __post_init__
    obstacle_inside: np.ndarray = None  # type: ignore[assignment]  # filled in __post_init__
    search_paused: bool = False

    def __post_init__(self) -> None:
        count = int(np.shape(self.latched_commands)[0])
        defaults = {
            "pose_braked": np.zeros(count, dtype=bool),
            "battery_low_since_s": np.full(count, np.nan),
            "battery_alarm": np.full(count, BatteryAlarm.NONE, dtype=np.int8),
            "link_low_since_s": np.full(count, np.nan),
            "link_degraded": np.zeros(count, dtype=bool),
            "column_held": np.zeros(count, dtype=bool),
            "operator_held": np.zeros(count, dtype=bool),
            "obstacle_inside": np.zeros(count, dtype=bool),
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
        object.__setattr__(self, "search_paused", bool(self.search_paused))

    @property
    def held_by_operator(self) -> np.ndarray:
        """``(N,)`` the vehicles the operator holds: one by one, or all while the search is paused."""
        return self.operator_held | self.search_paused

    @classmethod
    def initial(cls, vehicle_count: int, rules: Sequence[Rule] = RULES) -> SupervisorState:
        """The state before the first tick: nothing latched, nothing seen, no intervention of ``rules`` counted."""
        count = int(vehicle_count)
        if count < 0:
            raise ValueError(f"vehicle_count must be >= 0, got {vehicle_count}")
        return cls(
            setpoints_mps=np.zeros((count, 3)),
            latched_commands=np.full(count, Command.FLY, dtype=np.int8),
            close_pairs=np.empty(0, dtype=np.int64),
            min_separation_m=float("inf"),
            breached=np.zeros(count, dtype=bool),
            pose_stale=np.zeros(count, dtype=bool),
            link_lost=np.zeros(count, dtype=bool),
            last_pose_time_s=np.full(count, np.nan),
            last_positions_m=np.full((count, 3), np.nan),
            intervention_counts=dict.fromkeys(rules, 0),
            operator_mode=OperatorMode.NONE,
            malformed=np.zeros(count, dtype=bool),
        )

    @property
    def vehicle_count(self) -> int:
        return int(self.latched_commands.shape[0])

    def close_pair_indices(self) -> tuple[np.ndarray, np.ndarray]:
        """The close pairs as index arrays ``(a, b)``, ``a < b``, in key order."""
        return pairs_of_keys(self.close_pairs, self.vehicle_count)

    def with_changes(self, **changes: Any) -> SupervisorState:
        """A copy with some fields replaced (field types are checked by ``__post_init__``)."""
        return replace(self, **changes)
