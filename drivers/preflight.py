"""What a driver checks of its own vehicle before arming (firmware, estimator).

The GCS's preflight (:mod:`gcs.mission.preflight`) adds the checks every
vehicle shares (connected, battery, fence, downdraft, link quality) and runs
a driver's :meth:`~drivers.base.Driver.preflight` for what only the protocol
knows.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass


class CheckName(str, enum.Enum):
    """The preflight checks, in the order the table shows them."""

    CONNECTED = "connected"
    FIRMWARE = "firmware"
    SUPERVISOR = "supervisor"  # the vehicle's own arming checks (Crazyflie supervisor: can arm, not locked / tumbled)
    BATTERY = "battery"
    ESTIMATE = "estimate"
    MOCAP = "mocap"
    FENCE = "fence"
    DOWNDRAFT = "downdraft"
    LINK = "link"


@dataclass(frozen=True)
class CheckResult:
    """One check of one vehicle: passed or not, and what was seen."""

    check: CheckName
    passed: bool
    detail: str = ""
