"""Whether the mission can carry out an operator command now, and if not, why.

Pure: the command and a :class:`CommandContext` (what the mission knows this
moment) in, a refusal (``""`` when the command is acceptable) out. The mission
(:meth:`gcs.mission.Mission.operator`) applies accepted commands through the
supervisor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.console.commands import VEHICLE_KINDS, CommandKind, OperatorCommand
from gcs.mission.outcome import Phase
from gcs.obstacles import ObstacleSet
from gcs.safety.commands import Command, OperatorMode
from gcs.safety.geofence import Geofence

LANDABLE_PHASES = frozenset({Phase.ARM, Phase.TAKEOFF, Phase.SEARCH})
"""Phases a single vehicle can be landed in (before: nothing flies; after: everything lands)."""
GOAL_PHASES = frozenset({Phase.IDLE, Phase.CONNECT, Phase.PREFLIGHT, Phase.ARM, Phase.TAKEOFF, Phase.SEARCH})
"""Phases a goal can be added or moved in."""


@dataclass(frozen=True)
class CommandContext:
    """What the mission knows when a command comes; arrays ``(N,)`` in ``vehicle_ids`` order.

    ``goal_index`` is the goal searched for now (the goals below it are found).
    """

    phase: Phase
    vehicle_ids: tuple[str, ...]
    airborne: np.ndarray
    latched_commands: np.ndarray
    operator_held: np.ndarray
    search_paused: bool
    operator_mode: OperatorMode
    goal_count: int
    goal_index: int
    fence: Geofence
    obstacles: ObstacleSet | None = None  # the obstacles grown as the vehicles keep out of them: no goal inside


def refusal(command: OperatorCommand, context: CommandContext) -> str:
    """Why ``command`` cannot be carried out now, or ``""`` when it can."""
    phase = context.phase
    if phase is Phase.DONE:
        return "the mission is over"
    kind = command.kind
    if kind in (CommandKind.LAND_ALL, CommandKind.EMERGENCY_STOP):
        return ""
    if kind is CommandKind.SET_GOAL:
        return _goal_refusal(command, context)
    if context.operator_mode is not OperatorMode.NONE or phase is Phase.LAND:
        return "the swarm is landing"
    if kind in VEHICLE_KINDS:
        return _vehicle_refusal(command, context)
    if phase is not Phase.SEARCH:
        return f"the search has not started (phase {phase.value})"
    if kind is CommandKind.PAUSE_SEARCH and context.search_paused:
        return "the search is already paused"
    if kind is CommandKind.RESUME_SEARCH and not context.search_paused:
        return "the search is not paused"
    return ""


def _vehicle_refusal(command: OperatorCommand, context: CommandContext) -> str:
    vehicle_id = str(command.vehicle_id)
    if vehicle_id not in context.vehicle_ids:
        return f"no vehicle {vehicle_id!r} in this mission (vehicles: {', '.join(context.vehicle_ids)})"
    index = context.vehicle_ids.index(vehicle_id)
    if context.latched_commands[index] >= Command.LAND:
        return f"{vehicle_id} is already landing"
    kind, phase = command.kind, context.phase
    if kind is CommandKind.LAND:
        return "" if phase in LANDABLE_PHASES else f"nothing flies yet (phase {phase.value})"
    if phase is not Phase.SEARCH:
        return f"{kind.value} works during the search (phase {phase.value})"
    held = bool(context.operator_held[index])
    if kind is CommandKind.HOLD:
        if not context.airborne[index]:
            return f"{vehicle_id} is not flying"
        return f"{vehicle_id} is already held" if held else ""
    if held:
        return ""
    return f"{vehicle_id} is not held" + (" (the search is paused: resume the search)" if context.search_paused else "")


def _goal_refusal(command: OperatorCommand, context: CommandContext) -> str:
    if context.phase not in GOAL_PHASES:
        return f"the swarm is landing (phase {context.phase.value})"
    index = int(command.goal_index or 0)
    count = context.goal_count
    if index > count:
        return f"goal {index + 1} does not exist ({count} goals: 1..{count} moves one, {count + 1} adds one)"
    if index < context.goal_index:
        return f"goal {index + 1} was already found"
    assert command.position_m is not None  # a SET_GOAL command always has one
    problem = context.fence.why_outside(command.position_m)
    if problem is None and context.obstacles is not None and (inside := context.obstacles.containing(command.position_m)):
        problem = f"inside the obstacle {context.obstacles.names[inside[0]]} (grown by the vehicles' radius and safety.obstacle_margin_m)"
    return problem or ""
