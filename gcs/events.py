"""Mission-level events, on the same base as the drivers' and the supervisor's."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from drivers.events import Event
from gcs.outcome import Outcome, Phase


@dataclass(frozen=True)
class PhaseChanged(Event):
    phase: Phase

    kind: ClassVar[str] = "phase"


@dataclass(frozen=True)
class GoalFound(Event):
    """``vehicle_id`` found goal ``goal_index`` at ``step``."""

    goal_index: int = 0
    step: int = 0
    goal_m: np.ndarray | None = None

    kind: ClassVar[str] = "goal_found"


@dataclass(frozen=True)
class Collision(Event):
    """Two bodies touched (simulated ground truth). Counted once per contact onset."""

    other_id: str = ""
    distance_m: float = 0.0

    kind: ClassVar[str] = "collision"


@dataclass(frozen=True)
class DriverFault(Event):
    """A driver call failed; the vehicle's failsafe follows."""

    command: str = ""
    error: str = ""

    kind: ClassVar[str] = "driver_fault"


@dataclass(frozen=True)
class MissionEnded(Event):
    outcome: Outcome

    kind: ClassVar[str] = "mission_ended"


@dataclass(frozen=True)
class OperatorEvent(Event):
    """An operator command and what became of it (accepted, or refused and ``refusal`` says why).

    ``command`` is the :class:`~gcs.console.commands.CommandKind` value
    (``land``, ``set_goal``, ...); ``vehicle_id`` the vehicle it names, if
    any; ``goal_index`` and ``position_m`` the goal of a ``set_goal``;
    ``source`` where it came from (``local``, or a remote console's name).
    """

    command: str = ""
    accepted: bool = False
    refusal: str = ""
    goal_index: int | None = None
    position_m: tuple[float, float, float] | None = None
    source: str = "local"

    kind: ClassVar[str] = "operator"


@dataclass(frozen=True)
class AgentLost(Event):
    """A vehicle's agent process (decentralised mode) stopped answering: the vehicle lands, the others go on."""

    missed_ticks: int = 0
    exit_code: int | None = None

    kind: ClassVar[str] = "agent_lost"
