"""pymavlink, set up for MAVLink 2 with the ArduPilot dialect (a superset of common).

Every module of the driver imports pymavlink through here. The environment
variable is set before ``mavutil`` is first imported, and every connection
gets its own MAVLink 2 encoder from the v2.0 dialect module itself, so
nothing depends on pymavlink's process-wide defaults.
"""

from __future__ import annotations

import enum
import os

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

__all__ = ["MavResult", "mavlink", "mavutil", "new_encoder"]

GCS_TYPE = mavlink.MAV_TYPE_GCS
AUTOPILOT_COMPONENT = mavlink.MAV_COMP_ID_AUTOPILOT1
FORCE_DISARM_MAGIC = 21196
"""param2 of MAV_CMD_COMPONENT_ARM_DISARM forcing a disarm in flight (PX4, ArduPilot)."""


def new_encoder(file: object, system_id: int, component_id: int) -> mavlink.MAVLink:
    """A MAVLink 2 encoder / parser that writes to ``file`` and drops bad input as BAD_DATA."""
    encoder = mavlink.MAVLink(file, srcSystem=system_id, srcComponent=component_id)
    encoder.robust_parsing = True
    return encoder


class MavResult(enum.IntEnum):
    """MAV_RESULT: how a vehicle answered a command (COMMAND_ACK.result)."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
    IN_PROGRESS = 5
    CANCELLED = 6
    COMMAND_LONG_ONLY = 7
    COMMAND_INT_ONLY = 8
    UNSUPPORTED_MAV_FRAME = 9

    @classmethod
    def of(cls, value: int) -> MavResult | int:
        try:
            return cls(value)
        except ValueError:
            return value

    def __str__(self) -> str:
        return f"MAV_RESULT_{self.name}"
