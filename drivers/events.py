"""Typed events: every link change, vehicle message and failsafe has a time,
a vehicle and a reason. The GCS adds its own (safety, mission, operator) on
the same base, so the flight log and the UI treat them all alike.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from drivers.state import LinkState


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, (list, tuple)):
        return [_plain(item) for item in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


@dataclass(frozen=True)
class Event:
    """Base of every event. ``vehicle_id`` is ``None`` for swarm-wide events."""

    time_s: float
    vehicle_id: str | None
    reason: str

    kind: ClassVar[str] = "event"

    def to_record(self) -> dict[str, Any]:
        """A JSON-ready dict with the event's ``kind`` and every field."""
        record: dict[str, Any] = {"kind": self.kind}
        for item in dataclasses.fields(self):
            record[item.name] = _plain(getattr(self, item.name))
        return record


@dataclass(frozen=True)
class LinkChanged(Event):
    old: LinkState = LinkState.DISCONNECTED
    new: LinkState = LinkState.DISCONNECTED

    kind: ClassVar[str] = "link_changed"


class Severity(enum.IntEnum):
    """Message severity, as MAVLink's MAV_SEVERITY numbers it."""

    EMERGENCY = 0
    ALERT = 1
    CRITICAL = 2
    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6
    DEBUG = 7


@dataclass(frozen=True)
class VehicleMessage(Event):
    """Text the vehicle itself sent (MAVLink STATUSTEXT, Crazyflie console)."""

    severity: Severity = Severity.INFO

    kind: ClassVar[str] = "vehicle_message"


@dataclass(frozen=True)
class FailsafeTriggered(Event):
    """A failsafe took over a vehicle (the vehicle's own or the driver's)."""

    action: str = "hold"

    kind: ClassVar[str] = "failsafe"


@dataclass(frozen=True)
class CommandEvent(Event):
    """A command a driver sent to its vehicle, and how it ended."""

    command: str = ""
    outcome: str = "ok"

    kind: ClassVar[str] = "command"
