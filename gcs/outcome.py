"""How a mission ended and the phases it goes through: one name each, shared by the runner, the events, the summary, the CLI and the UI.

Below :mod:`gcs.mission` and :mod:`gcs.events` alike, so both can type their fields with these enums."""

from __future__ import annotations

import enum


class Outcome(str, enum.Enum):
    """The ending of a mission. Only ``SUCCESS`` exits 0."""

    SUCCESS = "success"  # every goal found
    TIMEOUT = "timeout"  # loop.max_steps reached first
    ABORTED = "aborted"  # the operator (or a signal) asked to land
    FAILED = "failed"  # a driver, the mocap or the swarm failed
    LINK_LOST = "link_lost"  # no vehicle could be reached any more
    PREFLIGHT_FAILED = "preflight_failed"  # a preflight check failed: nothing armed


class Phase(str, enum.Enum):
    """The phases of a mission, in order."""

    IDLE = "idle"
    CONNECT = "connect"
    PREFLIGHT = "preflight"
    ARM = "arm"
    TAKEOFF = "takeoff"
    SEARCH = "search"
    LAND = "land"
    DONE = "done"
