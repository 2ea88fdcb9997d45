"""Flight modes of a simulated vehicle and which of them fly or arm the motors."""

from __future__ import annotations

import enum

import numpy as np


class VehicleMode(enum.IntEnum):
    """What a simulated vehicle is doing."""

    IDLE = 0  # on the floor, disarmed
    ARMED = 1  # on the floor, motors armed and idling
    TAKING_OFF = 2  # climbing to a target height
    VELOCITY = 3  # tracking a world-frame velocity setpoint
    HOLD = 4  # holding a position
    LANDING = 5  # descending; lands and disarms at the floor
    FALLING = 6  # motors off in the air (emergency stop, empty battery, crash)
    STOPPED = 7  # motors off on the floor after FALLING or an emergency stop; needs reset

    @property
    def airborne(self) -> bool:
        return bool(AIRBORNE[self])

    @property
    def armed(self) -> bool:
        return bool(ARMED[self])

    @property
    def controlled(self) -> bool:
        return bool(CONTROLLED[self])


def _table(*modes: VehicleMode) -> np.ndarray:
    table = np.zeros(len(VehicleMode), dtype=bool)
    table[[int(mode) for mode in modes]] = True
    table.flags.writeable = False
    return table


CONTROLLED = _table(VehicleMode.TAKING_OFF, VehicleMode.VELOCITY, VehicleMode.HOLD, VehicleMode.LANDING)
"""Modes flown by the velocity controller; index with an array of modes."""

ARMED = _table(VehicleMode.ARMED, VehicleMode.TAKING_OFF, VehicleMode.VELOCITY, VehicleMode.HOLD, VehicleMode.LANDING)
"""Modes with the motors running."""

AIRBORNE = _table(VehicleMode.TAKING_OFF, VehicleMode.VELOCITY, VehicleMode.HOLD, VehicleMode.LANDING, VehicleMode.FALLING)
"""Modes off the floor (or leaving / reaching it)."""
