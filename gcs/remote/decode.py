"""What a remote console reads back: the samples of :mod:`gcs.remote.encode` as typed values.

Every decoder raises :class:`WireError` naming what is wrong; the console
counts and drops such samples, it never crashes on them. An event comes back
as the same event class (looked up by ``kind``), or as an
:class:`UnknownEvent` when this console does not know the kind. ``null``
stands for NaN.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

import drivers.events
import gcs.events
import gcs.remote.events
import gcs.safety.events
from drivers.events import Event
from drivers.state import FlightState, LinkCounter, LinkState, VehicleState
from gcs.mission.progress import MissionProgress
from gcs.mission.summary import RunSummary
from gcs.mission.timing import TickStats
from gcs.outcome import Outcome
from gcs.remote.encode import STATE_FIELDS
from gcs.safety.rules import Rule


class WireError(ValueError):
    """A sample that is not what its key promises; the message names the field."""


@dataclass(frozen=True)
class UnknownEvent(Event):
    """An event whose kind this console does not know: shown by its reason."""

    remote_kind: str = ""
    fields: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    kind: ClassVar[str] = "unknown"


def loads(payload: bytes, what: str) -> Any:
    try:
        return json.loads(payload)
    except (ValueError, UnicodeDecodeError) as error:
        raise WireError(f"{what}: not JSON ({error})") from None


def _number(value: Any, name: str) -> float:
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise WireError(f"{name}: expected a number, got {value!r}")
    return float(value)


def _vector(value: Any, name: str, size: int) -> list[float]:
    if not isinstance(value, list) or len(value) != size:
        raise WireError(f"{name}: expected {size} numbers, got {value!r}")
    return [_number(item, name) for item in value]


# -- vehicle states -------------------------------------------------------------


def decode_state(values: Any) -> VehicleState:
    if not isinstance(values, list) or len(values) != len(STATE_FIELDS):
        raise WireError(f"state: expected a list of {len(STATE_FIELDS)} values ({', '.join(STATE_FIELDS)})")
    record = dict(zip(STATE_FIELDS, values, strict=True))
    vehicle_id = record["vehicle_id"]
    if not isinstance(vehicle_id, str) or not vehicle_id:
        raise WireError(f"state.vehicle_id: expected a name, got {vehicle_id!r}")
    counters = record["link_counters"]
    if not isinstance(counters, dict):
        raise WireError(f"state.link_counters: expected a mapping, got {counters!r}")
    try:
        link_counters = {LinkCounter(name): int(count) for name, count in counters.items()}
        flight_state, link_state = FlightState(record["flight_state"]), LinkState(record["link_state"])
    except (ValueError, TypeError) as error:
        raise WireError(f"state of {vehicle_id}: {error}") from None
    w, x, y, z = _vector(record["orientation_wxyz"], "state.orientation_wxyz", 4)
    return VehicleState(
        vehicle_id=vehicle_id,
        time_s=_number(record["time_s"], "state.time_s"),
        position_m=np.array(_vector(record["position_m"], "state.position_m", 3)),
        velocity_mps=np.array(_vector(record["velocity_mps"], "state.velocity_mps", 3)),
        orientation_wxyz=(w, x, y, z),
        battery_v=_number(record["battery_v"], "state.battery_v"),
        battery_fraction=_number(record["battery_fraction"], "state.battery_fraction"),
        flight_state=flight_state,
        link_state=link_state,
        armed=bool(record["armed"]),
        mode=str(record["mode"]),
        link_quality=_number(record["link_quality"], "state.link_quality"),
        packet_loss=_number(record["packet_loss"], "state.packet_loss"),
        link_counters=link_counters,
        firmware=str(record["firmware"]),
    )


def decode_states(payload: bytes) -> list[VehicleState]:
    record = loads(payload, "states")
    if not isinstance(record, dict) or not isinstance(record.get("states"), list):
        raise WireError("states: expected {'time_s': ..., 'states': [...]}")
    return [decode_state(values) for values in record["states"]]


# -- progress ---------------------------------------------------------------------


def decode_progress(payload: bytes) -> MissionProgress:
    record = loads(payload, "progress")
    names = {item.name for item in dataclasses.fields(MissionProgress)}
    if not isinstance(record, dict) or set(record) != names:
        raise WireError(f"progress: expected the fields {', '.join(sorted(names))}")
    try:
        interventions = {Rule(rule): int(count) for rule, count in record["interventions"].items()}
        return MissionProgress(
            time_s=_number(record["time_s"], "progress.time_s"),
            step=int(record["step"]),
            max_steps=int(record["max_steps"]),
            goal_index=int(record["goal_index"]),
            goals_total=int(record["goals_total"]),
            global_best_fitness=_number(record["global_best_fitness"], "progress.global_best_fitness"),
            min_separation_m=_number(record["min_separation_m"], "progress.min_separation_m"),
            tick_duration_s=_number(record["tick_duration_s"], "progress.tick_duration_s"),
            interventions=interventions,
        )
    except (TypeError, ValueError, AttributeError) as error:
        if isinstance(error, WireError):
            raise
        raise WireError(f"progress: {error}") from None


# -- events -------------------------------------------------------------------------


def _event_classes() -> dict[str, type[Event]]:
    """Every event class of the GCS, drivers and console, by kind."""
    modules = (drivers.events, gcs.events, gcs.safety.events, gcs.remote.events)
    found: dict[str, type[Event]] = {}
    for module in modules:
        for value in vars(module).values():
            if isinstance(value, type) and issubclass(value, Event) and value is not Event:
                found.setdefault(value.kind, value)
    return found


EVENT_CLASSES = _event_classes()


def _convert(value: Any, hint: Any, name: str) -> Any:
    """A JSON value as the field type ``hint`` wants it (enums, arrays, optional values, numbers)."""
    if value is None:
        return math.nan if hint is float else None
    origin = typing.get_origin(hint)
    if origin in (types.UnionType, typing.Union):
        options = [option for option in typing.get_args(hint) if option is not type(None)]
        return _convert(value, options[0], name) if len(options) == 1 else value
    if isinstance(hint, type):
        if issubclass(hint, enum.Enum):
            return hint(value)
        if hint is np.ndarray:
            return np.asarray(value, dtype=float)
        if hint is float:
            return _number(value, name)
        if hint is int and not isinstance(value, bool):
            return int(value)
        if hint is tuple:
            return tuple(value)
    if origin is tuple:
        return tuple(value)
    return value


def decode_event(record: Any) -> Event:
    if not isinstance(record, dict) or not isinstance(record.get("kind"), str):
        raise WireError("event: expected a mapping with a 'kind'")
    kind = record["kind"]
    vehicle_id = record.get("vehicle_id")
    if vehicle_id is not None and not isinstance(vehicle_id, str):
        raise WireError(f"event.vehicle_id: expected a name or null, got {vehicle_id!r}")
    base: dict[str, Any] = {
        "time_s": _number(record.get("time_s"), "event.time_s"),
        "vehicle_id": vehicle_id,
        "reason": str(record.get("reason", "")),
    }
    cls = EVENT_CLASSES.get(kind)
    if cls is None or cls is UnknownEvent:
        extra = {key: value for key, value in record.items() if key not in ("kind", *base)}
        return UnknownEvent(base["time_s"], vehicle_id, base["reason"], remote_kind=kind, fields=extra)
    hints = typing.get_type_hints(cls)
    values: dict[str, Any] = {}
    try:
        for item in dataclasses.fields(cls):
            if item.name in base:
                values[item.name] = base[item.name]
            elif item.name in record:
                values[item.name] = _convert(record[item.name], hints.get(item.name), f"event.{item.name}")
        return cls(**values)
    except (TypeError, ValueError) as error:
        if isinstance(error, WireError):
            raise
        raise WireError(f"event {kind}: {error}") from None


def decode_events(payload: bytes) -> list[Event]:
    records = loads(payload, "events")
    if not isinstance(records, list):
        raise WireError("events: expected a list")
    return [decode_event(record) for record in records]


# -- the end ------------------------------------------------------------------------


_TICK_COUNTS = frozenset({"ticks", "overruns", "late_ticks", "skipped_ticks"})


def _tick_value(name: str, value: Any) -> float | int:
    return int(value) if name in _TICK_COUNTS else _number(value, f"end.tick.{name}")


def decode_summary(payload: bytes) -> RunSummary:
    record = loads(payload, "end")
    if not isinstance(record, dict):
        raise WireError("end: expected the run summary as a mapping")
    try:
        tick = record["tick"]
        return RunSummary(
            mission=str(record["mission"]),
            algorithm=str(record["algorithm"]),
            vehicles=int(record["vehicles"]),
            outcome=Outcome(record["outcome"]),
            steps=int(record["steps"]),
            mission_time_s=_number(record["mission_time_s"], "end.mission_time_s"),
            goals_total=int(record["goals_total"]),
            steps_to_goal=[int(step) for step in record["steps_to_goal"]],
            crashes=None if record["crashes"] is None else int(record["crashes"]),
            min_separation_m=_number(record["min_separation_m"], "end.min_separation_m"),
            interventions_by_rule={Rule(rule): int(count) for rule, count in record["interventions_by_rule"].items()},
            events_by_kind={str(kind): int(count) for kind, count in record["events_by_kind"].items()},
            tick=TickStats(**{str(name): _tick_value(name, value) for name, value in tick.items()}),  # type: ignore[arg-type]
            log_path=record.get("log_path"),
            notes=[str(note) for note in record.get("notes", [])],
            mocap=record.get("mocap"),
            link_counters=record.get("link_counters", {}),
            preflight=record.get("preflight"),
            hand_overs=list(record.get("hand_overs", [])),
        )
    except (KeyError, TypeError, ValueError, AttributeError) as error:
        if isinstance(error, WireError):
            raise
        raise WireError(f"end: {error!r}") from None
