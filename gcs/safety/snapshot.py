"""What the supervisor sees of the swarm at one instant."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from drivers.state import LinkState, VehicleState
from gcs.safety.errors import SafetyInputError


def frozen_array(values: object, name: str, shape: tuple[int, ...], dtype: type = float) -> np.ndarray:
    """``values`` as a read-only array of ``shape``; a clear error when the shape differs."""
    try:
        array: np.ndarray = np.array(values, dtype=dtype)
    except (TypeError, ValueError) as error:
        raise SafetyInputError(f"{name} cannot be read as {dtype.__name__} values: {error}") from error
    if array.shape != shape:
        raise SafetyInputError(f"{name} must have shape {shape}, got {array.shape}")
    array.flags.writeable = False
    return array


@dataclass(frozen=True)
class SwarmSnapshot:
    """The latest known state of every vehicle, in world ENU, at ``time_s`` (GCS clock).

    Shapes: ``positions_m`` and ``velocities_mps`` ``(N, 3)``; ``pose_age_s``,
    ``link_ok``, ``airborne``, ``battery_v_per_cell``, ``battery_fraction``
    and ``link_quality`` ``(N,)``. Non-finite numbers are allowed here: the
    supervisor counts and drops them. A vehicle without a fresh pose keeps
    its last known position in ``positions_m`` (it still counts as an obstacle).
    The battery and link-quality readings are optional: NaN (the default)
    means unknown, and an unknown reading is not checked.
    """

    time_s: float
    vehicle_ids: tuple[str, ...]
    positions_m: np.ndarray
    velocities_mps: np.ndarray
    pose_age_s: np.ndarray
    link_ok: np.ndarray
    airborne: np.ndarray
    battery_v_per_cell: np.ndarray = None  # type: ignore[assignment]  # NaN (unknown) when left out
    battery_fraction: np.ndarray = None  # type: ignore[assignment]  # NaN (unknown) when left out
    link_quality: np.ndarray = None  # type: ignore[assignment]  # NaN (unknown) when left out

    def __post_init__(self) -> None:
        ids = tuple(str(vehicle_id) for vehicle_id in self.vehicle_ids)
        if len(set(ids)) != len(ids):
            raise SafetyInputError(f"vehicle_ids must be unique, got {list(ids)}")
        count = len(ids)
        time_s = float(self.time_s)
        if not np.isfinite(time_s):
            raise SafetyInputError(f"time_s must be finite, got {self.time_s}")
        object.__setattr__(self, "time_s", time_s)
        object.__setattr__(self, "vehicle_ids", ids)
        object.__setattr__(self, "positions_m", frozen_array(self.positions_m, "positions_m", (count, 3)))
        object.__setattr__(self, "velocities_mps", frozen_array(self.velocities_mps, "velocities_mps", (count, 3)))
        object.__setattr__(self, "pose_age_s", frozen_array(self.pose_age_s, "pose_age_s", (count,)))
        object.__setattr__(self, "link_ok", frozen_array(self.link_ok, "link_ok", (count,), bool))
        object.__setattr__(self, "airborne", frozen_array(self.airborne, "airborne", (count,), bool))
        for name in ("battery_v_per_cell", "battery_fraction", "link_quality"):
            values = getattr(self, name)
            object.__setattr__(self, name, frozen_array(np.full(count, np.nan) if values is None else values, name, (count,)))

    @property
    def vehicle_count(self) -> int:
        return len(self.vehicle_ids)

    @classmethod
    def from_vehicle_states(
        cls,
        time_s: float,
        states: Sequence[VehicleState],
        pose_time_s: Sequence[float] | None = None,
        cells: int | Sequence[int] = 1,
    ) -> SwarmSnapshot:
        """A snapshot of drivers' latest states at ``time_s``.

        The pose age is ``time_s - state.time_s``, or ``time_s - pose_time_s[i]``
        when the poses come from elsewhere (motion capture); the link is up when
        the link state is CONNECTED; airborne follows the flight state.
        ``cells`` (one count for all, or one per vehicle) turns each battery's
        volts into volts per cell; battery and link readings the driver does
        not know stay NaN.
        """
        pose_times = np.array([state.time_s for state in states] if pose_time_s is None else pose_time_s, dtype=float)
        if pose_times.shape != (len(states),):
            raise SafetyInputError(f"pose_time_s must have one time per vehicle ({len(states)}), got shape {pose_times.shape}")
        count = len(states)
        cell_counts = np.broadcast_to(np.asarray(cells), (count,)) if np.ndim(cells) == 0 else np.asarray(cells)
        if cell_counts.shape != (count,) or not np.all(np.isfinite(cell_counts.astype(float))) or np.any(cell_counts < 1):
            raise SafetyInputError(f"cells must be one count >= 1, or one per vehicle ({count}), got {cells!r}")
        return cls(
            time_s=time_s,
            vehicle_ids=tuple(state.vehicle_id for state in states),
            positions_m=np.array([state.position_m for state in states], dtype=float).reshape(count, 3),
            velocities_mps=np.array([state.velocity_mps for state in states], dtype=float).reshape(count, 3),
            pose_age_s=float(time_s) - pose_times,
            link_ok=np.array([state.link_state is LinkState.CONNECTED for state in states], dtype=bool),
            airborne=np.array([state.flight_state.airborne for state in states], dtype=bool),
            battery_v_per_cell=np.array([state.battery_v for state in states], dtype=float) / cell_counts.astype(float),
            battery_fraction=np.array([state.battery_fraction for state in states], dtype=float),
            link_quality=np.array([state.link_quality for state in states], dtype=float),
        )
