"""The operator's commands as typed values, and what became of one.

A console never calls a mission's methods directly: it builds an
:class:`OperatorCommand` and hands it to its link's ``submit``. The same
value crosses a process boundary (:meth:`OperatorCommand.to_record` /
:meth:`OperatorCommand.from_record`) and is written to the flight log.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any


class CommandError(ValueError):
    """An operator command is malformed (a missing vehicle, a bad goal); the message names what."""


class CommandKind(enum.Enum):
    """What the operator asks for."""

    LAND_ALL = "land_all"
    EMERGENCY_STOP = "emergency_stop"
    LAND = "land"  # one vehicle: supervised landing, the others fly on
    HOLD = "hold"  # one vehicle: hover in place until resumed
    RESUME = "resume"  # one vehicle: back to the search after a hold
    PAUSE_SEARCH = "pause_search"  # the whole swarm holds; the search's bests are kept
    RESUME_SEARCH = "resume_search"
    SET_GOAL = "set_goal"  # add (index == goal count) or move a goal


VEHICLE_KINDS = frozenset({CommandKind.LAND, CommandKind.HOLD, CommandKind.RESUME})
"""Kinds that name one vehicle."""


@dataclass(frozen=True)
class OperatorCommand:
    """One operator command. Build it with the class methods (:meth:`land`, :meth:`set_goal`, ...).

    ``vehicle_id`` is set exactly for :data:`VEHICLE_KINDS`; ``goal_index`` and
    ``position_m`` (world ENU metres) exactly for ``SET_GOAL``.
    """

    kind: CommandKind
    vehicle_id: str | None = None
    goal_index: int | None = None
    position_m: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        kind = CommandKind(self.kind)
        object.__setattr__(self, "kind", kind)
        if (kind in VEHICLE_KINDS) != (self.vehicle_id is not None):
            raise CommandError(f"{kind.value}: " + ("needs a vehicle id" if kind in VEHICLE_KINDS else "takes no vehicle id"))
        if kind in VEHICLE_KINDS and not str(self.vehicle_id):
            raise CommandError(f"{kind.value}: the vehicle id is empty")
        if kind is CommandKind.SET_GOAL:
            if self.goal_index is None or self.position_m is None:
                raise CommandError("set_goal: needs a goal index and a position")
            if int(self.goal_index) < 0:
                raise CommandError(f"set_goal: goal index must be >= 0, got {self.goal_index}")
            position = tuple(float(value) for value in self.position_m)
            if len(position) != 3 or not all(math.isfinite(value) for value in position):
                raise CommandError(f"set_goal: position must be three finite numbers (x, y, z m), got {self.position_m!r}")
            object.__setattr__(self, "goal_index", int(self.goal_index))
            object.__setattr__(self, "position_m", position)
        elif self.goal_index is not None or self.position_m is not None:
            raise CommandError(f"{kind.value}: takes no goal")

    @classmethod
    def land_all(cls) -> OperatorCommand:
        return cls(CommandKind.LAND_ALL)

    @classmethod
    def emergency_stop(cls) -> OperatorCommand:
        return cls(CommandKind.EMERGENCY_STOP)

    @classmethod
    def land(cls, vehicle_id: str) -> OperatorCommand:
        return cls(CommandKind.LAND, vehicle_id=vehicle_id)

    @classmethod
    def hold(cls, vehicle_id: str) -> OperatorCommand:
        return cls(CommandKind.HOLD, vehicle_id=vehicle_id)

    @classmethod
    def resume(cls, vehicle_id: str) -> OperatorCommand:
        return cls(CommandKind.RESUME, vehicle_id=vehicle_id)

    @classmethod
    def pause_search(cls) -> OperatorCommand:
        return cls(CommandKind.PAUSE_SEARCH)

    @classmethod
    def resume_search(cls) -> OperatorCommand:
        return cls(CommandKind.RESUME_SEARCH)

    @classmethod
    def set_goal(cls, goal_index: int, position_m: tuple[float, float, float]) -> OperatorCommand:
        return cls(CommandKind.SET_GOAL, goal_index=goal_index, position_m=position_m)

    def describe(self) -> str:
        """``land sim2``, ``set goal 3 to (1.00, 2.00, 1.50) m``: for the log and the screen."""
        text = self.kind.value.replace("_", " ")
        if self.vehicle_id is not None:
            return f"{text} {self.vehicle_id}"
        if self.kind is CommandKind.SET_GOAL and self.position_m is not None and self.goal_index is not None:
            x, y, z = self.position_m
            return f"set goal {self.goal_index + 1} to ({x:.2f}, {y:.2f}, {z:.2f}) m"
        return text

    def to_record(self) -> dict[str, Any]:
        """A JSON-ready mapping (for the flight log and the wire)."""
        record: dict[str, Any] = {"kind": self.kind.value}
        if self.vehicle_id is not None:
            record["vehicle_id"] = self.vehicle_id
        if self.goal_index is not None:
            record["goal_index"] = self.goal_index
        if self.position_m is not None:
            record["position_m"] = list(self.position_m)
        return record

    @classmethod
    def from_record(cls, record: Mapping[str, Any]) -> OperatorCommand:
        """The inverse of :meth:`to_record`; a bad record raises :class:`CommandError` naming the field."""
        if not isinstance(record, Mapping):
            raise CommandError(f"an operator command must be a mapping, got {type(record).__name__}")
        unknown = set(record) - {"kind", "vehicle_id", "goal_index", "position_m"}
        if unknown:
            raise CommandError(f"unknown operator command field(s): {', '.join(sorted(unknown))}")
        try:
            kind = CommandKind(record.get("kind"))
        except ValueError:
            raise CommandError(f"kind: expected one of {', '.join(k.value for k in CommandKind)}, got {record.get('kind')!r}") from None
        position = record.get("position_m")
        if position is not None and (not isinstance(position, list | tuple) or len(position) != 3):
            raise CommandError(f"position_m: expected three numbers, got {position!r}")
        try:
            return cls(
                kind,
                vehicle_id=None if record.get("vehicle_id") is None else str(record["vehicle_id"]),
                goal_index=record.get("goal_index"),
                position_m=None if position is None else (float(position[0]), float(position[1]), float(position[2])),
            )
        except (TypeError, ValueError) as error:
            if isinstance(error, CommandError):
                raise
            raise CommandError(f"bad operator command {dict(record)!r}: {error}") from None


@dataclass(frozen=True)
class CommandResult:
    """What became of a command: accepted, or refused and why (``reason`` is for the operator)."""

    command: OperatorCommand
    accepted: bool
    reason: str = ""
    time_s: float = math.nan

    def to_record(self) -> dict[str, Any]:
        """A JSON-ready mapping (for the wire): the command's record, ``accepted``, ``reason``, ``time_s``."""
        return {"command": self.command.to_record(), "accepted": self.accepted, "reason": self.reason, "time_s": self.time_s}

    @classmethod
    def from_record(cls, record: Mapping[str, Any]) -> CommandResult:
        """The inverse of :meth:`to_record`; a bad record raises :class:`CommandError`."""
        if not isinstance(record, Mapping) or not isinstance(record.get("command"), Mapping):
            raise CommandError(f"a command result must be a mapping with a 'command' mapping, got {record!r}")
        accepted = record.get("accepted")
        if not isinstance(accepted, bool):
            raise CommandError(f"accepted: expected true or false, got {accepted!r}")
        time_s = record.get("time_s", math.nan)
        return cls(
            OperatorCommand.from_record(record["command"]),
            accepted,
            str(record.get("reason", "")),
            math.nan if time_s is None else float(time_s),
        )

    def describe(self) -> str:
        """``land sim2`` when accepted, ``set goal 3 to (...) m refused: z 0.10 m is below the floor margin ...`` when not."""
        return self.command.describe() if self.accepted else f"{self.command.describe()} refused: {self.reason}"
