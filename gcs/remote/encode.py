"""Compact, strict JSON for what crosses to a remote console (the GCS's side; :mod:`gcs.remote.decode` reads it).

NaN and infinities go as ``null``, so any JSON tool reads the samples.

- A vehicle state is one list in :data:`STATE_FIELDS` order.
- Progress is :class:`~gcs.mission.progress.MissionProgress`'s fields, the
  interventions keyed by rule name.
- An event is its ``to_record()`` (``kind`` and every field).
- The end is the run summary's ``to_record()``.

Nothing here imports :mod:`gcs.mission` (the mission imports this side).
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

import numpy as np

from drivers.events import Event
from drivers.state import VehicleState

if TYPE_CHECKING:  # pragma: no cover
    from gcs.mission.progress import MissionProgress
    from gcs.mission.summary import RunSummary

STATE_FIELDS = (
    "vehicle_id", "time_s", "position_m", "velocity_mps", "orientation_wxyz", "battery_v", "battery_fraction",
    "flight_state", "link_state", "armed", "mode", "link_quality", "packet_loss", "link_counters", "firmware",
)  # fmt: skip
"""The order of a vehicle state's values on the wire."""


def finite(value: Any) -> Any:
    """``value`` with every non-finite float replaced by ``None`` (lists and dicts walked)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, list | tuple):
        return [finite(item) for item in value]
    if isinstance(value, dict):
        return {key: finite(item) for key, item in value.items()}
    return value


def dumps(value: Any) -> bytes:
    """Strict, compact JSON bytes of an already-plain value."""
    return json.dumps(finite(value), separators=(",", ":"), allow_nan=False).encode()


def _number(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _numbers(values: np.ndarray) -> list[float | None]:
    return values.tolist() if np.isfinite(values).all() else [_number(value) for value in values.tolist()]


def encode_state(state: VehicleState) -> list[Any]:
    """One state as a list in :data:`STATE_FIELDS` order (plain values, ``None`` for NaN)."""
    return [
        state.vehicle_id, _number(state.time_s), _numbers(state.position_m), _numbers(state.velocity_mps),
        [_number(value) for value in state.orientation_wxyz], _number(state.battery_v), _number(state.battery_fraction),
        state.flight_state.value, state.link_state.value, state.armed, state.mode, _number(state.link_quality),
        _number(state.packet_loss), {counter.value: int(count) for counter, count in state.link_counters.items()}, state.firmware,
    ]  # fmt: skip


def encode_states(time_s: float, states: Iterable[VehicleState]) -> bytes:
    """A states sample; the values are made finite-or-None as they are taken, so no second walk is needed."""
    record = {"time_s": _number(time_s), "states": [encode_state(state) for state in states]}
    return json.dumps(record, separators=(",", ":"), allow_nan=False).encode()


def encode_progress(progress: MissionProgress) -> bytes:
    record = dataclasses.asdict(progress)
    record["interventions"] = {str(rule): int(count) for rule, count in progress.interventions.items()}
    return dumps(record)


def encode_events(events: Iterable[Event]) -> bytes:
    return dumps([event.to_record() for event in events])


def encode_summary(summary: RunSummary) -> bytes:
    return dumps(summary.to_record())
