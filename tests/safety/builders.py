"""Helpers that build supervisors, snapshots and checks for the safety tests."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gcs.config.models import ArenaConfig, BatteryConfig, BreachAction, DowndraftConfig, LinkHealthConfig, SafetyConfig
from gcs.safety import Supervisor, SwarmSnapshot

ARENA = ArenaConfig(min_m=(0.0, 0.0, 0.0), max_m=(4.0, 4.0, 2.5))
PERIOD_S = 0.1
SEPARATION_M = 0.5
ROUNDING_M = 1e-9  # tolerance for floating-point rounding in position checks


def make_safety(**changes: object) -> SafetyConfig:
    downdraft = changes.pop("downdraft", None)
    battery = changes.pop("battery", None)
    link = changes.pop("link", None)
    settings = dict(changes)
    if downdraft is not None:
        settings["downdraft"] = downdraft if isinstance(downdraft, DowndraftConfig) else DowndraftConfig(**downdraft)
    if battery is not None:
        settings["battery"] = battery if isinstance(battery, BatteryConfig) else BatteryConfig(**battery)
    if link is not None:
        settings["link"] = link if isinstance(link, LinkHealthConfig) else LinkHealthConfig(**link)
    return SafetyConfig(**settings)


SUPERVISOR_OPTIONS = ("separation_guard", "guard_distance_m", "guard_decel_mps2", "guard_response_s", "guard_rounds", "escape_speed_mps")


def make_supervisor(
    period_s: float = PERIOD_S, arena: ArenaConfig = ARENA, separation_m: float = SEPARATION_M, **changes: object
) -> Supervisor:
    """A supervisor; keyword arguments in :data:`SUPERVISOR_OPTIONS` go to it, the others to its :class:`SafetyConfig`."""
    options = {name: changes.pop(name) for name in SUPERVISOR_OPTIONS if name in changes}
    return Supervisor(make_safety(**changes), arena, period_s, separation_m, **options)


def snapshot(
    positions_m: Sequence[Sequence[float]] | np.ndarray,
    *,
    time_s: float = 0.0,
    velocities_mps: np.ndarray | None = None,
    pose_age_s: Sequence[float] | np.ndarray | None = None,
    link_ok: Sequence[bool] | np.ndarray | None = None,
    airborne: Sequence[bool] | np.ndarray | None = None,
    ids: Sequence[str] | None = None,
    battery_v_per_cell: Sequence[float] | np.ndarray | None = None,
    battery_fraction: Sequence[float] | np.ndarray | None = None,
    link_quality: Sequence[float] | np.ndarray | None = None,
) -> SwarmSnapshot:
    positions = np.asarray(positions_m, dtype=float)
    count = positions.shape[0]
    return SwarmSnapshot(
        time_s=time_s,
        vehicle_ids=tuple(ids) if ids is not None else tuple(f"v{index}" for index in range(count)),
        positions_m=positions,
        velocities_mps=np.zeros((count, 3)) if velocities_mps is None else velocities_mps,
        pose_age_s=np.zeros(count) if pose_age_s is None else pose_age_s,
        link_ok=np.ones(count, dtype=bool) if link_ok is None else link_ok,
        airborne=np.ones(count, dtype=bool) if airborne is None else airborne,
        battery_v_per_cell=None if battery_v_per_cell is None else np.asarray(battery_v_per_cell, dtype=float),
        battery_fraction=None if battery_fraction is None else np.asarray(battery_fraction, dtype=float),
        link_quality=None if link_quality is None else np.asarray(link_quality, dtype=float),
    )


def events_of(decision, kind: str) -> list:
    return [event for event in decision.events if event.kind == kind]


def violations_with_margin(positions_m: np.ndarray, radius_m: float, vertical_m: float, margin_m: float = ROUNDING_M) -> np.ndarray:
    """Pairs (b under a) in violation by more than ``margin_m``: a tolerant check of created violations."""
    offsets = positions_m[:, None, :] - positions_m[None, :, :]
    horizontal = np.hypot(offsets[..., 0], offsets[..., 1])
    height = offsets[..., 2]
    below = (horizontal < radius_m - margin_m) & (height > margin_m) & (height < vertical_m - margin_m)
    return below | below.T


def exact_violations(positions_m: np.ndarray, radius_m: float, vertical_m: float) -> np.ndarray:
    offsets = positions_m[:, None, :] - positions_m[None, :, :]
    horizontal = np.hypot(offsets[..., 0], offsets[..., 1])
    height = offsets[..., 2]
    below = (horizontal < radius_m) & (height > 0.0) & (height < vertical_m)
    return below | below.T


BREACH_ACTIONS = tuple(BreachAction)
