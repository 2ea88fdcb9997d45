"""Logged event records (``Event.to_record()`` dicts) back into typed events, for a replay.

Every event class of :mod:`drivers.events`, :mod:`gcs.events` and
:mod:`gcs.safety.events` is found by its ``kind``; each field is converted
back by its annotation (enums from their values, tuples and arrays from
lists, ``null`` times as NaN). A record of a kind no class has, or one whose
fields do not fit its class, becomes a :class:`LoggedEvent` of that kind,
so a replay shows it as text instead of dropping it.
"""

from __future__ import annotations

import dataclasses
import enum
import logging
import math
import sys
import types
import typing
from collections.abc import Mapping
from functools import cache
from typing import Any, ClassVar

import numpy as np

import gcs.events
import gcs.safety.events
from drivers import events as driver_events
from drivers.events import Event

log = logging.getLogger(__name__)

_EVENT_MODULES = (driver_events, gcs.events, gcs.safety.events)
_BASE_FIELDS = {"time_s", "vehicle_id", "reason"}


@dataclasses.dataclass(frozen=True)
class LoggedEvent(Event):
    """An event as it was logged, when no typed event fits it: its fields in ``details``."""

    details: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    kind: ClassVar[str] = "logged"


@cache
def _logged_class(kind: str) -> type[LoggedEvent]:
    """A :class:`LoggedEvent` subclass whose ``kind`` is ``kind`` (the views count events by kind)."""
    return types.new_class(f"Logged_{kind}", (LoggedEvent,), {}, lambda namespace: namespace.update({"kind": kind}))


def _subclasses(cls: type[Event]) -> list[type[Event]]:
    found: list[type[Event]] = []
    for child in cls.__subclasses__():
        found.append(child)
        found.extend(_subclasses(child))
    return found


@cache
def event_classes() -> dict[str, type[Event]]:
    """Every typed event class by its ``kind`` (the first defined wins a shared kind)."""
    classes: dict[str, type[Event]] = {}
    for cls in _subclasses(Event):
        if issubclass(cls, LoggedEvent) or cls.__module__ not in {module.__name__ for module in _EVENT_MODULES}:
            continue
        classes.setdefault(cls.kind, cls)
    return classes


_FIELD_TYPES: dict[str, dict[str, Any]] = {}


def _field_types(cls: type[Event]) -> dict[str, Any]:
    """The resolved annotations of ``cls``'s fields (computed once per kind)."""
    if cls.kind not in _FIELD_TYPES:
        _FIELD_TYPES[cls.kind] = typing.get_type_hints(cls, globalns=vars(sys.modules[cls.__module__]))
    return _FIELD_TYPES[cls.kind]


def _convert(annotation: Any, value: Any) -> Any:
    """``value`` from JSON as the type ``annotation`` names."""
    if value is None:
        return None
    origin = typing.get_origin(annotation)
    if origin in (typing.Union, types.UnionType):
        options = [option for option in typing.get_args(annotation) if option is not type(None)]
        for option in options:
            try:
                return _convert(option, value)
            except (TypeError, ValueError):
                continue
        return value
    if isinstance(annotation, type) and issubclass(annotation, enum.Enum):
        return annotation(value)
    if annotation is np.ndarray:
        return np.asarray(value, dtype=float)
    if origin is tuple or annotation is tuple:
        return tuple(value)
    if annotation is float:
        return float(value)
    if annotation is int and not isinstance(value, bool):
        return int(value)
    return value


def event_from_record(record: Mapping[str, Any]) -> Event:
    """The typed event a logged record came from (or a :class:`LoggedEvent` of its kind)."""
    kind = str(record.get("kind", "event"))
    raw_time = record.get("time_s")
    time_s = float(raw_time) if isinstance(raw_time, (int, float)) else math.nan
    vehicle = record.get("vehicle_id")
    vehicle_id = None if vehicle is None else str(vehicle)
    reason = str(record.get("reason", ""))
    cls = event_classes().get(kind)
    if cls is not None:
        try:
            hints = _field_types(cls)
            values = {
                item.name: _convert(hints.get(item.name, Any), record[item.name])
                for item in dataclasses.fields(cls)
                if item.name not in _BASE_FIELDS and item.name in record
            }
            return cls(time_s=time_s, vehicle_id=vehicle_id, reason=reason, **values)
        except (TypeError, ValueError, KeyError, NameError) as error:
            log.debug("a logged %s event does not fit %s (%s); shown as logged", kind, cls.__name__, error)
    details = {key: value for key, value in record.items() if key not in _BASE_FIELDS and key != "kind"}
    return _logged_class(kind)(time_s=time_s, vehicle_id=vehicle_id, reason=reason, details=details)
