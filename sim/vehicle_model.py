"""Multirotor model: parameters and the low-level velocity controller.

A small multirotor flying on its onboard velocity controller (a Crazyflie's
velocity PID, PX4's offboard velocity mode) is well described, at the level a
swarm algorithm sees it, by a first-order response of the velocity to its
setpoint with bounded acceleration and speed. That is the ``"first_order"``
model. ``"kinematic"`` follows the setpoint at once (speed-clipped only), the
idealised particle of the paper's equation 2.

Every model is a pure function ``step_velocity(v_mps, v_cmd_mps, dt_s, params)``
over arrays of shape ``(..., N, 3)``: the simulated world steps all its
vehicles with one call, and a batch engine steps ``(runs, N, 3)`` arrays with
the same function. Models are selected by name through :data:`VEHICLE_MODELS`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from sim.errors import SimConfigError
from sim.vector_math import clip_norm


@dataclass(frozen=True)
class MultirotorParams:
    """Parameters of a simulated multirotor (defaults: a Crazyflie-class vehicle).

    Attributes:
        model: name of the velocity model in :data:`VEHICLE_MODELS`.
        max_speed_mps: the controller never flies faster than this (norm).
        max_accel_mps2: the controller's acceleration norm is clipped to this.
        tau_s: time constant of the first-order velocity response.
        radius_m: body radius used for collisions when a vehicle gives none.
        max_climb_speed_mps: fastest vertical speed of a takeoff.
        landing_speed_mps: descent speed of a landing.
        hold_gain_per_s: position gain of hold / takeoff / landing
            (velocity setpoint = gain * position error).
        takeoff_tolerance_m: a takeoff ends (the vehicle holds) within this of
            its target height.
        gravity_mps2: acceleration of a vehicle whose motors are off.
    """

    model: str = "first_order"
    max_speed_mps: float = 2.0
    max_accel_mps2: float = 5.0
    tau_s: float = 0.2
    radius_m: float = 0.05
    max_climb_speed_mps: float = 1.0
    landing_speed_mps: float = 0.3
    hold_gain_per_s: float = 2.0
    takeoff_tolerance_m: float = 0.02
    gravity_mps2: float = 9.81

    def __post_init__(self) -> None:
        if self.model not in VEHICLE_MODELS:
            raise SimConfigError(f"MultirotorParams.model: unknown model {self.model!r}; known: {', '.join(sorted(VEHICLE_MODELS))}")
        for item in fields(self):
            if item.name == "model":
                continue
            value = getattr(self, item.name)
            if isinstance(value, bool) or not (
                isinstance(value, (int, float, np.integer, np.floating)) and math.isfinite(value) and value > 0
            ):
                raise SimConfigError(f"MultirotorParams.{item.name} must be a finite number > 0, got {value!r}")

    def with_changes(self, **changes: Any) -> MultirotorParams:
        return replace(self, **changes)


VelocityModel = Callable[[np.ndarray, np.ndarray, float, MultirotorParams], np.ndarray]
"""``step_velocity(v_mps, v_cmd_mps, dt_s, params) -> new v_mps``, shapes (..., N, 3)."""


def step_velocity_first_order(v_mps: np.ndarray, v_cmd_mps: np.ndarray, dt_s: float, params: MultirotorParams) -> np.ndarray:
    """One step of the first-order velocity controller.

    The setpoint is clipped to ``max_speed_mps``; the velocity moves towards it
    as ``1 - exp(-dt / tau)`` (exact for a first-order lag, stable for any
    ``dt_s``); the change is limited to ``max_accel_mps2 * dt_s`` and the
    result to ``max_speed_mps``.
    """
    v_mps = np.asarray(v_mps, dtype=float)
    target_mps = clip_norm(np.asarray(v_cmd_mps, dtype=float), params.max_speed_mps)
    blend = 1.0 - math.exp(-dt_s / params.tau_s)
    delta_v_mps = clip_norm((target_mps - v_mps) * blend, params.max_accel_mps2 * dt_s)
    return clip_norm(v_mps + delta_v_mps, params.max_speed_mps)


def step_velocity_kinematic(v_mps: np.ndarray, v_cmd_mps: np.ndarray, dt_s: float, params: MultirotorParams) -> np.ndarray:
    """The idealised particle: the velocity is the (speed-clipped) setpoint."""
    target_mps = np.broadcast_to(np.asarray(v_cmd_mps, dtype=float), np.shape(v_mps))
    return clip_norm(target_mps, params.max_speed_mps)


VEHICLE_MODELS: dict[str, VelocityModel] = {
    "first_order": step_velocity_first_order,
    "kinematic": step_velocity_kinematic,
}
"""Velocity models by name; the world and the batch engine select from here."""


def velocity_model(name: str) -> VelocityModel:
    """The velocity model called ``name``; a clear error for an unknown one."""
    try:
        return VEHICLE_MODELS[name]
    except KeyError:
        raise SimConfigError(f"unknown vehicle model {name!r}; known: {', '.join(sorted(VEHICLE_MODELS))}") from None


def step_velocity(v_mps: np.ndarray, v_cmd_mps: np.ndarray, dt_s: float, params: MultirotorParams) -> np.ndarray:
    """Step velocities with the model ``params.model`` names."""
    return VEHICLE_MODELS[params.model](v_mps, v_cmd_mps, dt_s, params)
