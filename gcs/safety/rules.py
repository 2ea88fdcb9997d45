"""The names of the supervisor's setpoint rules, one enum shared by every module that names a rule."""

from __future__ import annotations

import enum


class Rule(enum.StrEnum):
    """A rule that can change a setpoint. Its value is the name the events, the flight log and the UI use.

    A ``StrEnum``: ``str(rule)`` and ``f"{rule}"`` give the value, so counts keyed by rule
    serialise to the same JSON keys as before and compare equal to the plain names.
    """

    SPEED_LIMIT = "speed_limit"
    ACCEL_LIMIT = "accel_limit"
    SEPARATION_GUARD = "separation_guard"
    GEOFENCE = "geofence"
    OBSTACLE = "obstacle"
    DOWNDRAFT = "downdraft"


RULES: tuple[Rule, ...] = tuple(Rule)
"""The rules that can change a setpoint, in the order they run (a supervisor
built with ``separation_guard=False`` runs all but ``separation_guard``, one
without obstacles all but ``obstacle``)."""

SHAPING_RULES: frozenset[Rule] = frozenset({Rule.SPEED_LIMIT, Rule.ACCEL_LIMIT})
"""The rules that only shape a command (clip speed or acceleration), as opposed to the protective ones."""
