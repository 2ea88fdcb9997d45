"""The SITL fleet's autopilot state: one array per quantity, one row per vehicle.

Timers (offboard loss, auto-disarm, failsafe delays) are checked for every
vehicle at once from these arrays; command handlers change one row.
"""

from __future__ import annotations

import enum

import numpy as np

from sim.sitl.mavlink.modes import Autopilot, Behaviour, ModeSpec
from sim.sitl.mavlink.params import PARAMS, param_index


class SetpointKind(enum.IntEnum):
    NONE = 0
    POSITION = 1
    VELOCITY = 2


class FailsafeCause(enum.IntEnum):
    NONE = 0
    OFFBOARD_LOSS = 1
    DATALINK_LOSS = 2


class Reaction(enum.IntEnum):
    """What a failsafe does once its delay is over."""

    NONE = 0
    HOLD = 1
    RETURN = 2
    LAND = 3
    TERMINATE = 4
    DISARM = 5


class FleetState:
    """Per-vehicle autopilot state, ``(N,)`` or ``(N, k)`` arrays."""

    def __init__(self, autopilot: Autopilot, count: int, system_ids: np.ndarray, origins_enu_m: np.ndarray, boot_mode: ModeSpec) -> None:
        self.autopilot = autopilot
        self.count = count
        self.system_ids = np.asarray(system_ids, dtype=int)
        self.origin_enu_m = np.asarray(origins_enu_m, dtype=float).reshape(count, 3)
        self.modes: list[ModeSpec] = [boot_mode] * count
        self.user_modes: list[ModeSpec] = [boot_mode] * count
        self.behaviour = np.full(count, int(boot_mode.behaviour), dtype=np.int8)
        self.armed = np.zeros(count, dtype=bool)
        self.armed_at_s = np.full(count, np.inf)
        self.taken_off = np.zeros(count, dtype=bool)
        # the land detector boots landed, as PX4's and ArduCopter's do: a vehicle that starts on
        # the floor is landed from its first message, not LAND_DETECT_S later
        self.landed_since_s = np.full(count, -np.inf)
        self.home_enu_m = self.origin_enu_m.copy()
        self.setpoint_kind = np.zeros(count, dtype=np.int8)
        self.setpoint_enu = np.zeros((count, 3))
        self.last_setpoint_s = np.full(count, -np.inf)
        self.stream_start_s = np.full(count, np.inf)
        self.last_gcs_heartbeat_s = np.full(count, -np.inf)
        self.vision_last_s = np.full(count, -np.inf)
        self.vision_ned_m = np.full((count, 3), np.nan)
        self.vision_count = np.zeros(count, dtype=np.int64)
        self.failsafe_cause = np.zeros(count, dtype=np.int8)
        self.failsafe_reaction = np.zeros(count, dtype=np.int8)
        self.failsafe_react_at_s = np.full(count, np.inf)
        self.specs = PARAMS[autopilot]
        self.param_column = param_index(autopilot)
        self.params = np.tile(np.array([spec.default for spec in self.specs], dtype=float), (count, 1))

    def param(self, name: str) -> np.ndarray:
        """One parameter for every vehicle, ``(N,)``."""
        return self.params[:, self.param_column[name]]

    def set_mode(self, index: int, mode: ModeSpec, *, user: bool) -> None:
        self.modes[index] = mode
        self.behaviour[index] = int(mode.behaviour)
        if user:
            self.user_modes[index] = mode

    def behaviour_of(self, index: int) -> Behaviour:
        return Behaviour(int(self.behaviour[index]))

    def in_failsafe(self, index: int) -> bool:
        return bool(self.failsafe_cause[index])

    def clear_failsafe(self, index: int) -> None:
        self.failsafe_cause[index] = FailsafeCause.NONE
        self.failsafe_reaction[index] = Reaction.NONE
        self.failsafe_react_at_s[index] = np.inf
