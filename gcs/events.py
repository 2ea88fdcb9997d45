"""Mission-level events, on the same base as the drivers' and the supervisor's."""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from drivers.events import Event
from gcs.outcome import Outcome, Phase
from gcs.safety.landing_spots import SpotReason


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


class LeaveReason(str, enum.Enum):
    """Why a vehicle left the search (most telling first, when several hold)."""

    FAULT = "fault"  # a driver call failed
    LINK_LOST = "link_lost"  # nothing heard from it (link lost, or no pose for safety.pose_loss_land_s)
    BATTERY = "battery"  # the battery rule landed it (low or critical)
    OPERATOR_LAND = "operator_land"  # the operator landed it
    LANDED = "landed"  # landed for another reason (a supervisor rule, its own failsafe)


@dataclass(frozen=True)
class LeftSearch(Event):
    """``vehicle_id`` left the search for ``cause``; ``spares_waiting`` spares were still on the ground
    (none: the search goes on with the vehicles it has)."""

    cause: LeaveReason = LeaveReason.LANDED
    spares_waiting: int = 0

    kind: ClassVar[str] = "left_search"


@dataclass(frozen=True)
class RejoinedSearch(Event):
    """``vehicle_id``, which left the search for a lost link, is heard again and flying: it is back in the search."""

    kind: ClassVar[str] = "rejoined_search"


@dataclass(frozen=True)
class SpareLaunched(Event):
    """The spare ``vehicle_id`` arms and takes off, supervised, to replace ``replaces``."""

    replaces: str = ""
    cause: LeaveReason = LeaveReason.LANDED

    kind: ClassVar[str] = "spare_launched"


@dataclass(frozen=True)
class SpareFailed(Event):
    """The spare ``vehicle_id`` did not reach the search (its launch failed or was stopped); the next spare is tried."""

    replaces: str = ""
    error: str = ""

    kind: ClassVar[str] = "spare_failed"


@dataclass(frozen=True)
class HandOver(Event):
    """``to_vehicle`` (the event's ``vehicle_id``) joined the search in place of ``from_vehicle``, which left for ``cause``.

    The swarm's global best carries over; the newcomer's personal best starts from ``position_m``, its first pose in the search.
    """

    from_vehicle: str = ""
    to_vehicle: str = ""
    cause: LeaveReason = LeaveReason.LANDED
    position_m: tuple[float, float, float] | None = None

    kind: ClassVar[str] = "hand_over"


@dataclass(frozen=True)
class AgentLost(Event):
    """A vehicle's agent process (decentralised mode) stopped answering: the vehicle lands, the others go on."""

    missed_ticks: int = 0
    exit_code: int | None = None

    kind: ClassVar[str] = "agent_lost"


@dataclass(frozen=True)
class LandingSpotMoved(Event):
    """``vehicle_id`` does not land below it at ``from_m`` (x, y) but at ``to_m``, because of ``cause``:
    it first flies there sideways at its height, supervised (:mod:`gcs.safety.landing_spots`)."""

    from_m: tuple[float, float] | None = None
    to_m: tuple[float, float] | None = None
    cause: SpotReason = SpotReason.OTHER_SPOT

    kind: ClassVar[str] = "landing_spot_moved"
