"""What the flight log stores about one tick of the mission loop.

Array shapes: ``N`` is the number of vehicles, in the order of ``vehicle_ids``.
In JSON every vector is an ``{"x", "y", "z"}`` object and every vehicle an
object of its own, so tools such as Foxglove and PlotJuggler can plot
``vehicles[0].position_m.x`` directly. Non-finite floats are written as
``null`` and read back as NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs.log.jsonvalue import finite_or_none
from sim.kernel.validation import frozen_array

_AXES = ("x", "y", "z")

_VEHICLE_VECTORS: dict[str, str] = {
    # TickRecord field -> key of one vehicle's JSON object
    "positions_m": "position_m",
    "velocities_mps": "velocity_mps",
    "setpoints_desired_mps": "setpoint_desired_mps",
    "setpoints_filtered_mps": "setpoint_filtered_mps",
    "personal_best_positions_m": "personal_best_position_m",
}
_VEHICLE_SCALARS: dict[str, str] = {
    "fitness": "fitness",
    "personal_best_fitness": "personal_best_fitness",
}


class TickRecordFormatError(ValueError):
    """A tick's JSON is not a tick record; the message says what is wrong."""


def _frozen_array(values: Any, shape: tuple[int, ...], name: str, dtype: type = float) -> np.ndarray:
    return frozen_array(values, name, shape, dtype)


def _float_or_nan(value: Any) -> float:
    return math.nan if value is None else float(value)


def _json_float(value: float) -> float | None:
    return value if math.isfinite(value) else None


@dataclass(frozen=True)
class TickRecord:
    """One loop tick: the swarm's state, what the algorithm asked, what was sent.

    Attributes:
        time_s: mission clock time of the tick.
        step: loop step counter, from 0.
        phase: the mission phase (e.g. ``"search"``).
        goal_index: index of the goal being searched for.
        vehicle_ids: the N vehicles, in array order.
        positions_m: (N, 3) world ENU positions.
        velocities_mps: (N, 3) world ENU velocities.
        setpoints_desired_mps: (N, 3) the algorithm's velocities.
        setpoints_filtered_mps: (N, 3) the velocities after the safety supervisor.
        commands: (N,) the supervisor's Command per vehicle, as integers.
        fitness: (N,) fitness of each position (negative distance to the goal).
        personal_best_positions_m: (N, 3).
        personal_best_fitness: (N,).
        global_best_position_m: (3,).
        global_best_fitness: the swarm's best fitness.
        tick_duration_s: how long the tick's computation took.
    """

    time_s: float
    step: int
    phase: str
    goal_index: int
    vehicle_ids: tuple[str, ...]
    positions_m: np.ndarray
    velocities_mps: np.ndarray
    setpoints_desired_mps: np.ndarray
    setpoints_filtered_mps: np.ndarray
    commands: np.ndarray
    fitness: np.ndarray
    personal_best_positions_m: np.ndarray
    personal_best_fitness: np.ndarray
    global_best_position_m: np.ndarray
    global_best_fitness: float
    tick_duration_s: float

    def __post_init__(self) -> None:
        ids = tuple(str(vehicle_id) for vehicle_id in self.vehicle_ids)
        count = len(ids)
        fix = object.__setattr__
        fix(self, "vehicle_ids", ids)
        fix(self, "time_s", float(self.time_s))
        fix(self, "step", int(self.step))
        fix(self, "phase", str(self.phase))
        fix(self, "goal_index", int(self.goal_index))
        fix(self, "global_best_fitness", float(self.global_best_fitness))
        fix(self, "tick_duration_s", float(self.tick_duration_s))
        for name in _VEHICLE_VECTORS:
            fix(self, name, _frozen_array(getattr(self, name), (count, 3), name))
        for name in _VEHICLE_SCALARS:
            fix(self, name, _frozen_array(getattr(self, name), (count,), name))
        fix(self, "commands", _frozen_array(self.commands, (count,), "commands", dtype=np.int64))
        fix(self, "global_best_position_m", _frozen_array(self.global_best_position_m, (3,), "global_best_position_m"))

    @property
    def vehicle_count(self) -> int:
        return len(self.vehicle_ids)

    def to_json_dict(self) -> dict[str, Any]:
        """The record as strict JSON values (non-finite floats as ``None``)."""
        vehicles: list[dict[str, Any]] = [{"id": vehicle_id} for vehicle_id in self.vehicle_ids]
        for name, key in _VEHICLE_VECTORS.items():
            for vehicle, row in zip(vehicles, finite_or_none(getattr(self, name)), strict=True):
                vehicle[key] = dict(zip(_AXES, row, strict=True))
        for name, key in _VEHICLE_SCALARS.items():
            for vehicle, value in zip(vehicles, finite_or_none(getattr(self, name)), strict=True):
                vehicle[key] = value
        for vehicle, command in zip(vehicles, self.commands.tolist(), strict=True):
            vehicle["command"] = command
        return {
            "time_s": _json_float(self.time_s),
            "step": self.step,
            "phase": self.phase,
            "goal_index": self.goal_index,
            "tick_duration_s": _json_float(self.tick_duration_s),
            "global_best_position_m": dict(zip(_AXES, finite_or_none(self.global_best_position_m), strict=True)),
            "global_best_fitness": _json_float(self.global_best_fitness),
            "vehicles": vehicles,
        }

    @classmethod
    def from_json_dict(cls, data: dict[str, Any]) -> TickRecord:
        """The record :meth:`to_json_dict` wrote; ``None`` floats become NaN.

        Raises :class:`TickRecordFormatError` naming the first missing or bad field.
        """
        try:
            vehicles = data["vehicles"]
            if not isinstance(vehicles, list):
                raise TickRecordFormatError(f"vehicles: expected a list, got {type(vehicles).__name__}")
            arrays: dict[str, Any] = {}
            for name, key in _VEHICLE_VECTORS.items():
                arrays[name] = np.array([[vehicle[key][axis] for axis in _AXES] for vehicle in vehicles], dtype=float).reshape(
                    len(vehicles), 3
                )
            for name, key in _VEHICLE_SCALARS.items():
                arrays[name] = np.array([vehicle[key] for vehicle in vehicles], dtype=float)
            best = data["global_best_position_m"]
            return cls(
                time_s=_float_or_nan(data["time_s"]),
                step=int(data["step"]),
                phase=str(data["phase"]),
                goal_index=int(data["goal_index"]),
                vehicle_ids=tuple(str(vehicle["id"]) for vehicle in vehicles),
                commands=np.array([int(vehicle["command"]) for vehicle in vehicles], dtype=np.int64),
                global_best_position_m=np.array([best[axis] for axis in _AXES], dtype=float),
                global_best_fitness=_float_or_nan(data["global_best_fitness"]),
                tick_duration_s=_float_or_nan(data["tick_duration_s"]),
                **arrays,
            )
        except TickRecordFormatError:
            raise
        except KeyError as error:
            raise TickRecordFormatError(f"missing field {error.args[0]!r}") from error
        except (TypeError, ValueError, AttributeError) as error:
            raise TickRecordFormatError(f"bad value: {error}") from error
