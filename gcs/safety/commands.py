"""The per-vehicle instruction the supervisor hands the mission loop, and the
operator's swarm-wide mode.

Both enums are ordered by severity: combining two instructions keeps the
larger value, so a latched ``LAND`` can never be weakened back to ``FLY`` and
``STOP`` (motors off) overrides everything.
"""

from __future__ import annotations

import enum


class Command(enum.IntEnum):
    """What the mission loop does with one vehicle this tick."""

    FLY = 0  # send the filtered velocity setpoint
    HOLD = 1  # hover in place (driver ``hold()``)
    LAND = 2  # land (driver ``land()``), latched
    STOP = 3  # emergency stop, motors off (driver ``emergency_stop()``), latched


class OperatorMode(enum.IntEnum):
    """The latched operator override of the whole swarm."""

    NONE = 0
    LAND_ALL = 2
    EMERGENCY_STOP = 3

    @property
    def command(self) -> Command:
        """The per-vehicle command this mode imposes (``FLY`` when none)."""
        return Command(int(self))
