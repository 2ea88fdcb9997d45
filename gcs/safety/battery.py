"""Battery rule: a vehicle whose battery runs low leaves the search and lands; the others go on.

Readings come per vehicle in the snapshot: volts per cell and the charge
fraction (0..1). A NaN reading is unknown and is not checked; a threshold set
to ``null`` in the mission file is not checked either. A vehicle is *below* a
threshold when either measure is below it (strictly).

* ``critical`` (``critical_v_per_cell`` / ``critical_fraction``): the vehicle
  lands at once, the first tick it is seen below (LAND, latched). Event
  :class:`~gcs.safety.events.BatteryCritical`.
* ``low`` (``low_v_per_cell`` / ``low_fraction``): it must stay below for
  ``low_for_s`` before it acts, because a battery's voltage sags under load (a
  climb or a hard brake) and comes back; the timer restarts whenever the
  reading is back at or above ``low`` or unknown. Then the vehicle lands
  (LAND, latched). Event :class:`~gcs.safety.events.BatteryLow`.

Only airborne vehicles are checked, in every airborne phase (takeoff, search,
landing); on the ground the preflight's ``takeoff_*`` thresholds apply. The
alarm a vehicle reached (:class:`BatteryAlarm`) is remembered and never
lowered, so each event is emitted at most once per vehicle (a vehicle landed
for ``low`` that then falls below ``critical`` gets one ``BatteryCritical``
too), and a latched command is only ever raised (``np.maximum``), never
weakened. When both measures are below, the event names the voltage.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from drivers.events import Event
from gcs.config.models import BatteryConfig
from gcs.safety.commands import Command
from gcs.safety.events import BatteryCritical, BatteryLow, BatteryMeasure


class BatteryAlarm(enum.IntEnum):
    """The battery alarm a vehicle has reached (ordered: it only ever goes up)."""

    NONE = 0
    LOW = 1
    CRITICAL = 2


@dataclass(frozen=True)
class BatteryResult:
    latched_commands: np.ndarray  # (N,) int8, with battery landings latched
    low_since_s: np.ndarray  # (N,) when the reading went below ``low``, NaN while it is not
    alarm: np.ndarray  # (N,) int8 BatteryAlarm
    events: tuple[Event, ...]


def _below(reading: np.ndarray, threshold: float | None) -> np.ndarray:
    """``reading < threshold``; False where the reading is NaN or there is no threshold."""
    if threshold is None:
        return np.zeros(reading.shape, dtype=bool)
    with np.errstate(invalid="ignore"):
        return np.asarray(reading < threshold)


@dataclass(frozen=True)
class BatteryMonitor:
    """The battery rule with the mission's :class:`BatteryConfig`."""

    settings: BatteryConfig

    def ground_alarm(self, v_per_cell: np.ndarray, fraction: np.ndarray) -> np.ndarray:
        """``(N,)`` the alarm each vehicle's battery would raise in the air now (low or critical; no hold time).

        For a vehicle on the ground that is to take off (a spare): the rule itself checks only airborne
        vehicles, and a battery already under the low threshold must not go up. An unknown reading (NaN)
        raises nothing, as in the air.
        """
        settings = self.settings
        if not settings.enabled:
            return np.full(np.shape(v_per_cell), BatteryAlarm.NONE, dtype=np.int8)
        critical = _below(v_per_cell, settings.critical_v_per_cell) | _below(fraction, settings.critical_fraction)
        low = _below(v_per_cell, settings.low_v_per_cell) | _below(fraction, settings.low_fraction)
        return np.where(critical, BatteryAlarm.CRITICAL, np.where(low, BatteryAlarm.LOW, BatteryAlarm.NONE)).astype(np.int8)

    def update(
        self,
        v_per_cell: np.ndarray,
        fraction: np.ndarray,
        airborne: np.ndarray,
        low_since_s: np.ndarray,
        alarm: np.ndarray,
        latched_commands: np.ndarray,
        vehicle_ids: tuple[str, ...],
        time_s: float,
    ) -> BatteryResult:
        """One tick of the rule; arrays ``(N,)``."""
        settings = self.settings
        if not settings.enabled:
            return BatteryResult(latched_commands, np.full(airborne.shape, np.nan), alarm, ())
        critical_v = airborne & _below(v_per_cell, settings.critical_v_per_cell)
        critical_f = airborne & _below(fraction, settings.critical_fraction)
        low_v = airborne & _below(v_per_cell, settings.low_v_per_cell)
        low_f = airborne & _below(fraction, settings.low_fraction)
        low = low_v | low_f
        since = np.where(low, np.where(np.isnan(low_since_s), time_s, low_since_s), np.nan)
        with np.errstate(invalid="ignore"):
            low_held = low & (time_s - since >= settings.low_for_s)
        level = np.where(critical_v | critical_f, BatteryAlarm.CRITICAL, np.where(low_held, BatteryAlarm.LOW, BatteryAlarm.NONE))
        new_alarm = np.maximum(alarm, level).astype(np.int8)
        latched = np.where(level > BatteryAlarm.NONE, np.maximum(latched_commands, Command.LAND), latched_commands).astype(np.int8)

        events: list[Event] = []
        for index in np.flatnonzero((new_alarm == BatteryAlarm.CRITICAL) & (alarm < BatteryAlarm.CRITICAL)).tolist():
            by_voltage = bool(critical_v[index])
            events.append(
                self._event(
                    BatteryCritical,
                    index,
                    vehicle_ids,
                    time_s,
                    by_voltage,
                    v_per_cell,
                    fraction,
                    settings.critical_v_per_cell if by_voltage else settings.critical_fraction,
                    "landing now",
                )
            )
        for index in np.flatnonzero((new_alarm == BatteryAlarm.LOW) & (alarm < BatteryAlarm.LOW)).tolist():
            by_voltage = bool(low_v[index])
            events.append(
                self._event(
                    BatteryLow,
                    index,
                    vehicle_ids,
                    time_s,
                    by_voltage,
                    v_per_cell,
                    fraction,
                    settings.low_v_per_cell if by_voltage else settings.low_fraction,
                    f"for {settings.low_for_s:g} s: leaving the search to land",
                )
            )
        return BatteryResult(latched, since, new_alarm, tuple(events))

    @staticmethod
    def _event(
        kind: type[BatteryLow | BatteryCritical],
        index: int,
        vehicle_ids: tuple[str, ...],
        time_s: float,
        by_voltage: bool,
        v_per_cell: np.ndarray,
        fraction: np.ndarray,
        threshold: float | None,
        consequence: str,
    ) -> Event:
        measure = BatteryMeasure.V_PER_CELL if by_voltage else BatteryMeasure.FRACTION
        reading = float(v_per_cell[index] if by_voltage else fraction[index])
        limit = float(threshold if threshold is not None else np.nan)
        unit = " V/cell" if by_voltage else ""
        name = "critical" if kind is BatteryCritical else "low"
        return kind(
            time_s,
            vehicle_ids[index],
            f"battery {reading:.3g}{unit} below {name} {limit:g}{unit} {consequence}",
            measure=measure,
            reading=reading,
            threshold=limit,
        )
