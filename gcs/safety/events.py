"""Typed events of the safety supervisor, on the shared :class:`drivers.events.Event` base.

Vectors are stored as plain ``(x, y, z)`` tuples of floats so events compare by
value, hash, and serialise to JSON through ``to_record()`` unchanged.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from drivers.events import Event
from gcs.config.models import BreachAction, LinkAction
from gcs.safety.rules import Rule

Vector3 = tuple[float, float, float]


def as_vector3(values: np.ndarray) -> Vector3:
    """A length-3 array as a tuple of Python floats."""
    x, y, z = (float(value) for value in np.asarray(values, dtype=float).reshape(3))
    return (x, y, z)


@dataclass(frozen=True, kw_only=True)
class SafetyIntervention(Event):
    """A rule changed a vehicle's setpoint this tick (one event per vehicle, rule and tick)."""

    rule: Rule
    setpoint_before: Vector3
    setpoint_after: Vector3

    kind: ClassVar[str] = "safety_intervention"


@dataclass(frozen=True, kw_only=True)
class GeofenceBreach(Event):
    """A vehicle was found outside the geofence (emitted when the breach starts)."""

    position_m: Vector3
    action: BreachAction

    kind: ClassVar[str] = "geofence_breach"


@dataclass(frozen=True, kw_only=True)
class ObstacleIntrusion(Event):
    """A vehicle was found inside an obstacle's exclusion zone (emitted when it enters): it is sent out.

    ``obstacle`` names the obstacle (its ``name``, else ``obstacles[i]``);
    ``depth_m`` is how far inside the zone (the obstacle grown by the vehicle's
    radius and ``safety.obstacle_margin_m``) the vehicle is.
    """

    position_m: Vector3
    obstacle: str
    depth_m: float

    kind: ClassVar[str] = "obstacle_intrusion"


@dataclass(frozen=True, kw_only=True)
class SeparationWarning(Event):
    """Two vehicles came closer than the separation distance (emitted on entry)."""

    other_id: str
    distance_m: float

    kind: ClassVar[str] = "separation_warning"


@dataclass(frozen=True, kw_only=True)
class PoseStale(Event):
    """A vehicle's pose is too old: it is braked (``action="brake"``: zero
    velocity setpoint, past ``pose_brake_s``), held (``"hold"``, past
    ``pose_timeout_s``) or landed (``"land"``, past ``pose_loss_land_s``).

    ``age_s`` is ``None`` when no valid pose of the vehicle was ever seen.
    """

    age_s: float | None
    action: str

    kind: ClassVar[str] = "pose_stale"


@dataclass(frozen=True, kw_only=True)
class PoseRecovered(Event):
    """A braked or held vehicle's pose is fresh again and it flies on."""

    age_s: float

    kind: ClassVar[str] = "pose_recovered"


@dataclass(frozen=True)
class LinkLostEvent(Event):
    """The link to a vehicle went down; it is now only an obstacle to the others."""

    kind: ClassVar[str] = "link_lost"


@dataclass(frozen=True)
class LinkRestored(Event):
    """The link to a vehicle came back."""

    kind: ClassVar[str] = "link_restored"


@dataclass(frozen=True, kw_only=True)
class OperatorAction(Event):
    """An operator action the supervisor carried out: ``land_all`` or ``emergency_stop`` (swarm-wide,
    latched), ``land`` / ``hold`` / ``resume`` of one vehicle, ``pause_search`` / ``resume_search``."""

    action: str
    vehicle_ids: tuple[str, ...]

    kind: ClassVar[str] = "operator_action"


@dataclass(frozen=True, kw_only=True)
class MalformedInput(Event):
    """A vehicle's input row held non-finite or negative numbers; they were dropped.

    Emitted when a vehicle's input turns malformed, not on every tick it stays
    so (``SupervisorState.dropped_inputs`` counts every dropped row).
    ``fields`` names the bad inputs: ``position``, ``pose_age``, ``velocity``,
    ``desired``.
    """

    fields: tuple[str, ...]

    kind: ClassVar[str] = "malformed_input"


class BatteryMeasure(str, enum.Enum):
    """Which battery reading crossed a threshold."""

    V_PER_CELL = "v_per_cell"
    FRACTION = "fraction"


@dataclass(frozen=True, kw_only=True)
class BatteryLow(Event):
    """A vehicle's battery stayed below ``low`` for ``low_for_s``: it leaves the search and lands (once per vehicle)."""

    measure: BatteryMeasure
    reading: float
    threshold: float

    kind: ClassVar[str] = "battery_low"


@dataclass(frozen=True, kw_only=True)
class BatteryCritical(Event):
    """A vehicle's battery fell below ``critical``: it lands at once (once per vehicle)."""

    measure: BatteryMeasure
    reading: float
    threshold: float

    kind: ClassVar[str] = "battery_critical"


@dataclass(frozen=True, kw_only=True)
class LinkDegraded(Event):
    """A vehicle's link quality stayed below ``degraded_quality`` for ``degraded_for_s``; ``action`` is what it gets."""

    quality: float
    threshold: float
    action: LinkAction

    kind: ClassVar[str] = "link_degraded"


@dataclass(frozen=True, kw_only=True)
class LinkRecovered(Event):
    """A degraded link's quality is back above ``threshold`` (``degraded_quality`` plus the hysteresis)."""

    quality: float
    threshold: float

    kind: ClassVar[str] = "link_recovered"


@dataclass(frozen=True, kw_only=True)
class ColumnConflict(Event):
    """Seen by :meth:`Supervisor.watch`: ``other_id`` is in this vehicle's downdraft
    column (``horizontal_m`` off its axis, ``height_m`` below it); this vehicle,
    the upper one, is held so the lower one can move out or land first."""

    other_id: str
    horizontal_m: float
    height_m: float

    kind: ClassVar[str] = "column_conflict"
