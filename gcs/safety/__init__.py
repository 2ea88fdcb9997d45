"""The safety supervisor: between the swarm algorithm and the drivers.

See :mod:`gcs.safety.supervisor` for the rules and their order (and
:meth:`Supervisor.watch` for takeoff and landing), :mod:`gcs.safety.battery`,
:mod:`gcs.safety.link` and :mod:`gcs.safety.health` for the per-vehicle
rules, :mod:`gcs.safety.waves` for the staggered takeoff and landing plan,
:mod:`gcs.safety.landing_spots` and :mod:`gcs.safety.landing_moves` for the
clear landing spots and the supervised moves to them,
:mod:`gcs.safety.guard` for the separation guard's braking envelope,
:mod:`gcs.safety.obstacles` for the obstacle rule (no vehicle enters an obstacle), and
:mod:`gcs.safety.pairs` for how the pairwise rules find the pairs they look at
(a neighbour search, never ``(N, N)`` arrays).
"""

from gcs.safety.battery import BatteryAlarm
from gcs.safety.commands import Command, OperatorMode
from gcs.safety.errors import SafetyError, SafetyInputError, SafetySetupError
from gcs.safety.events import (
    BatteryCritical,
    BatteryLow,
    BatteryMeasure,
    ColumnConflict,
    GeofenceBreach,
    LinkDegraded,
    LinkLostEvent,
    LinkRecovered,
    LinkRestored,
    MalformedInput,
    ObstacleIntrusion,
    OperatorAction,
    PoseRecovered,
    PoseStale,
    SafetyIntervention,
    SeparationWarning,
)
from gcs.safety.geofence import Geofence
from gcs.safety.guard import SeparationGuard
from gcs.safety.obstacles import ObstacleExclusion
from gcs.safety.rules import RULES, SHAPING_RULES, Rule
from gcs.safety.snapshot import SwarmSnapshot
from gcs.safety.state import SupervisorState
from gcs.safety.supervisor import Decision, Supervisor
from gcs.safety.waves import conflict_distance_m, landing_waves, plan_waves, takeoff_waves

__all__ = [
    "RULES",
    "SHAPING_RULES",
    "BatteryAlarm",
    "BatteryCritical",
    "BatteryLow",
    "BatteryMeasure",
    "ColumnConflict",
    "Command",
    "Decision",
    "Geofence",
    "GeofenceBreach",
    "LinkDegraded",
    "LinkLostEvent",
    "LinkRecovered",
    "LinkRestored",
    "MalformedInput",
    "ObstacleExclusion",
    "ObstacleIntrusion",
    "OperatorAction",
    "OperatorMode",
    "PoseRecovered",
    "PoseStale",
    "Rule",
    "SafetyError",
    "SafetyInputError",
    "SafetyIntervention",
    "SafetySetupError",
    "SeparationGuard",
    "SeparationWarning",
    "Supervisor",
    "SupervisorState",
    "SwarmSnapshot",
    "conflict_distance_m",
    "landing_waves",
    "plan_waves",
    "takeoff_waves",
]
