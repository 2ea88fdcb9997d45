"""The agents' key expressions: ``flysafe/agents/<vehicle id>/{tick,state,setpoint}``."""

from __future__ import annotations

import re

PREFIX = "flysafe/agents"
_KEY_SAFE = re.compile(r"[A-Za-z0-9_.-]+")


class AgentKeyError(ValueError):
    """A vehicle id that cannot be part of a key expression."""


def check_vehicle_id(vehicle_id: str) -> str:
    if _KEY_SAFE.fullmatch(vehicle_id) is None:
        raise AgentKeyError(f"vehicle id {vehicle_id!r}: an agent's key needs letters, digits, '_', '.' or '-' only")
    return vehicle_id


def state_key(vehicle_id: str) -> str:
    return f"{PREFIX}/{check_vehicle_id(vehicle_id)}/state"


def tick_key(vehicle_id: str) -> str:
    return f"{PREFIX}/{check_vehicle_id(vehicle_id)}/tick"


def setpoint_key(vehicle_id: str) -> str:
    return f"{PREFIX}/{check_vehicle_id(vehicle_id)}/setpoint"


ALL_STATES = f"{PREFIX}/*/state"
ALL_SETPOINTS = f"{PREFIX}/*/setpoint"
