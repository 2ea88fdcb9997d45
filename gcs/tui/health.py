"""Battery and link health of one vehicle as the operator sees it: a short text and its colour.

Thresholds come from the mission file: ``safety.battery`` (volts per cell and
charge fraction; a vehicle's ``battery_cells`` overrides ``cells``),
``safety.link.degraded_quality`` and ``preflight.min_link_quality``. No
Textual in here: these are plain functions of a :class:`VehicleState`.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from drivers.state import LinkState, VehicleState
from gcs.config.models import BatteryConfig, MissionConfig


class BatteryGrade(enum.IntEnum):
    """Where a battery stands against the mission's thresholds (higher is worse)."""

    UNKNOWN = 0
    OK = 1
    BELOW_TAKEOFF = 2
    LOW = 3
    CRITICAL = 4


BATTERY_STYLES = {
    BatteryGrade.UNKNOWN: "dim",
    BatteryGrade.OK: "green",
    BatteryGrade.BELOW_TAKEOFF: "yellow",
    BatteryGrade.LOW: "red",
    BatteryGrade.CRITICAL: "bold red",
}
LINK_GOOD_STYLE, LINK_FAIR_STYLE, LINK_BAD_STYLE = "green", "yellow", "bold red"
LINK_STATE_TEXT = {
    LinkState.CONNECTING: ("…", "yellow"),
    LinkState.LOST: ("LOST", "bold red reverse"),
    LinkState.DISCONNECTED: ("–", "dim"),
}


@dataclass(frozen=True)
class HealthThresholds:
    """The thresholds the table colours battery and link cells by.

    Args:
        battery: the mission's ``safety.battery``.
        cells_by_vehicle: cells in series per vehicle id, where a vehicle overrides ``battery.cells``.
        link_degraded_quality: below this link quality the link is bad (red).
        link_good_quality: at or above this it is good (green); in between, fair (yellow).
    """

    battery: BatteryConfig = field(default_factory=BatteryConfig)
    cells_by_vehicle: Mapping[str, int] = field(default_factory=dict)
    link_degraded_quality: float = 0.5
    link_good_quality: float = 0.8

    @classmethod
    def of_mission(cls, config: MissionConfig) -> HealthThresholds:
        """The thresholds of a mission file."""
        return cls(
            battery=config.safety.battery,
            cells_by_vehicle={vehicle.id: vehicle.battery_cells for vehicle in config.vehicles if vehicle.battery_cells is not None},
            link_degraded_quality=config.safety.link.degraded_quality,
            link_good_quality=max(config.preflight.min_link_quality, config.safety.link.degraded_quality),
        )

    def cells_of(self, vehicle_id: str) -> int:
        return self.cells_by_vehicle.get(vehicle_id, self.battery.cells)


def _below(value: float, threshold: float | None) -> bool:
    """A known reading below a threshold that is checked."""
    return threshold is not None and math.isfinite(value) and value < threshold


def battery_grade(v_per_cell: float, fraction: float, battery: BatteryConfig) -> BatteryGrade:
    """The worst threshold either measure is below (NaN: not measured; a ``None`` threshold: not checked)."""
    if not (math.isfinite(v_per_cell) or math.isfinite(fraction)):
        return BatteryGrade.UNKNOWN
    for grade, volts, share in (
        (BatteryGrade.CRITICAL, battery.critical_v_per_cell, battery.critical_fraction),
        (BatteryGrade.LOW, battery.low_v_per_cell, battery.low_fraction),
        (BatteryGrade.BELOW_TAKEOFF, battery.takeoff_v_per_cell, battery.takeoff_fraction),
    ):
        if _below(v_per_cell, volts) or _below(fraction, share):
            return grade
    return BatteryGrade.OK


def battery_cell(state: VehicleState, thresholds: HealthThresholds) -> tuple[str, str]:
    """``3.71V 85%`` (volts per cell, charge), either alone when only one is known, or ``–``; coloured by grade."""
    v_per_cell = state.battery_v / thresholds.cells_of(state.vehicle_id)
    fraction = state.battery_fraction
    parts = []
    if math.isfinite(v_per_cell):
        parts.append(f"{v_per_cell:.2f}V")
    if math.isfinite(fraction):
        parts.append(f"{100.0 * min(max(fraction, 0.0), 1.0):.0f}%")
    if not parts:
        return "–", BATTERY_STYLES[BatteryGrade.UNKNOWN]
    return " ".join(parts), BATTERY_STYLES[battery_grade(v_per_cell, fraction, thresholds.battery)]


def link_cell(state: VehicleState, thresholds: HealthThresholds) -> tuple[str, str]:
    """``98% 2%`` (link quality, packet loss) on a connected link, coloured by quality; ``LOST`` in red."""
    if state.link_state is not LinkState.CONNECTED:
        return LINK_STATE_TEXT[state.link_state]
    quality, loss = state.link_quality, state.packet_loss
    if not math.isfinite(quality) and math.isfinite(loss):
        quality = 1.0 - loss
    if not math.isfinite(quality):
        return "ok", ""
    quality = min(max(quality, 0.0), 1.0)
    text = f"{100.0 * quality:.0f}%"
    if math.isfinite(loss):
        text += f" {100.0 * min(max(loss, 0.0), 1.0):.0f}%"
    if quality < thresholds.link_degraded_quality:
        style = LINK_BAD_STYLE
    elif quality < thresholds.link_good_quality:
        style = LINK_FAIR_STYLE
    else:
        style = LINK_GOOD_STYLE
    return text, style
