"""The safety supervisor: between the swarm algorithm and the drivers.

See :mod:`gcs.safety.supervisor` for the rules and their order,
:mod:`gcs.safety.guard` for the separation guard's braking envelope, and
:mod:`gcs.safety.pairs` for how the pairwise rules find the pairs they look at
(a neighbour search, never ``(N, N)`` arrays).
"""

from gcs.safety.commands import Command, OperatorMode
from gcs.safety.errors import SafetyError, SafetyInputError, SafetySetupError
from gcs.safety.events import (
    GeofenceBreach,
    LinkLostEvent,
    LinkRestored,
    MalformedInput,
    OperatorAction,
    PoseRecovered,
    PoseStale,
    SafetyIntervention,
    SeparationWarning,
)
from gcs.safety.geofence import Geofence
from gcs.safety.guard import SeparationGuard
from gcs.safety.snapshot import SwarmSnapshot
from gcs.safety.state import RULES, SupervisorState
from gcs.safety.supervisor import Decision, Supervisor

__all__ = [
    "RULES",
    "Command",
    "Decision",
    "Geofence",
    "GeofenceBreach",
    "LinkLostEvent",
    "LinkRestored",
    "MalformedInput",
    "OperatorAction",
    "OperatorMode",
    "PoseRecovered",
    "PoseStale",
    "SafetyError",
    "SafetyInputError",
    "SafetyIntervention",
    "SafetySetupError",
    "SeparationGuard",
    "SeparationWarning",
    "Supervisor",
    "SupervisorState",
    "SwarmSnapshot",
]
