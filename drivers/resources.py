"""The names of the objects a mission's drivers share through ``DriverContext.resources``."""

from __future__ import annotations

import enum


class Resource(str, enum.Enum):
    """A key of ``DriverContext.resources``; equal to (and hashed as) its plain name."""

    SIM_WORLD = "sim_world"  # the in-process SimWorld every sim driver of the mission flies in
    FLIGHT_LOG_PATH = "flight_log_path"  # the mission's flight log; drivers write their own logs (.tlog) beside it
    MAVLINK_LINKS = "mavlink_links"  # the MAVLink links vehicles share, by connection string
