"""The per-vehicle rules, decided before any vehicle is steered.

In order: pose health and the lost link (:mod:`gcs.safety.health`: brake,
hold, land), the battery (:mod:`gcs.safety.battery`) and the link quality
(:mod:`gcs.safety.link`). Each only raises a vehicle's latched command, so
their order changes no command, only the order of the events. The result says
which vehicles may not be steered this tick and why, and carries the memory
the rules keep in :class:`~gcs.safety.state.SupervisorState`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from drivers.events import Event
from gcs.config.models import SafetyConfig
from gcs.safety.battery import BatteryMonitor
from gcs.safety.health import HealthMonitor
from gcs.safety.link import LinkMonitor
from gcs.safety.snapshot import SwarmSnapshot


class RuleMemory(Protocol):
    """The fields of :class:`~gcs.safety.state.SupervisorState` the per-vehicle rules read (read-only)."""

    @property
    def latched_commands(self) -> np.ndarray: ...

    @property
    def pose_stale(self) -> np.ndarray: ...

    @property
    def pose_braked(self) -> np.ndarray: ...

    @property
    def link_lost(self) -> np.ndarray: ...

    @property
    def battery_low_since_s(self) -> np.ndarray: ...

    @property
    def battery_alarm(self) -> np.ndarray: ...

    @property
    def link_low_since_s(self) -> np.ndarray: ...

    @property
    def link_degraded(self) -> np.ndarray: ...


@dataclass(frozen=True)
class VehicleVerdict:
    """One tick of the per-vehicle rules; arrays ``(N,)``."""

    latched_commands: np.ndarray  # int8, with every landing these rules latched
    braked: np.ndarray  # pose older than pose_brake_s (not yet stale): zero setpoint, command FLY
    stale: np.ndarray  # pose older than pose_timeout_s: HOLD
    link_hold: np.ndarray  # degraded link with degraded_action hold: HOLD
    link_lost: np.ndarray
    events: tuple[Event, ...]
    memory: Mapping[str, np.ndarray]  # the SupervisorState fields these rules keep

    @property
    def held(self) -> np.ndarray:
        """Vehicles these rules hold (or leave alone: no link) this tick; braked ones are not among them."""
        return self.stale | self.link_hold | self.link_lost


class VehicleRules:
    """Pose health, battery and link quality with the mission's :class:`SafetyConfig`."""

    def __init__(self, safety: SafetyConfig) -> None:
        self.health = HealthMonitor(safety.pose_timeout_s, safety.pose_loss_land_s, safety.pose_brake_s)
        self.battery = BatteryMonitor(safety.battery)
        self.link = LinkMonitor(safety.link)

    def update(self, snapshot: SwarmSnapshot, pose_age_s: np.ndarray, state: RuleMemory) -> VehicleVerdict:
        """The verdict for ``snapshot`` (``pose_age_s`` as input hygiene cleaned it) after ``state``."""
        ids, time_s, airborne = snapshot.vehicle_ids, snapshot.time_s, snapshot.airborne
        health = self.health.update(
            pose_age_s,
            airborne,
            snapshot.link_ok,
            state.pose_stale,
            state.link_lost,
            state.latched_commands,
            ids,
            time_s,
            previous_braked=state.pose_braked,
        )
        battery = self.battery.update(
            snapshot.battery_v_per_cell,
            snapshot.battery_fraction,
            airborne,
            state.battery_low_since_s,
            state.battery_alarm,
            health.latched_commands,
            ids,
            time_s,
        )
        link = self.link.update(
            snapshot.link_quality,
            airborne,
            snapshot.link_ok,
            state.link_low_since_s,
            state.link_degraded,
            battery.latched_commands,
            ids,
            time_s,
        )
        memory = {
            "pose_stale": health.stale,
            "pose_braked": health.braked,
            "link_lost": health.link_lost,
            "battery_low_since_s": battery.low_since_s,
            "battery_alarm": battery.alarm,
            "link_low_since_s": link.low_since_s,
            "link_degraded": link.degraded,
        }
        return VehicleVerdict(
            latched_commands=np.asarray(link.latched_commands, dtype=np.int8),
            braked=health.braked,
            stale=health.stale,
            link_hold=link.hold,
            link_lost=health.link_lost,
            events=health.events + battery.events + link.events,
            memory=memory,
        )
