"""Pose and link health: which vehicles the supervisor may steer at all.

A vehicle whose latest pose is older than ``pose_timeout_s`` is held; older
than ``pose_loss_land_s`` it is landed, and the landing is latched. Ages come
from the snapshot; when a pose row is malformed the age is counted from the
last valid pose the supervisor saw (infinite if it never saw one). A vehicle
without link is not steered (nothing would reach it) but keeps counting as an
obstacle at its last known position.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drivers.events import Event
from gcs.safety.commands import Command
from gcs.safety.events import LinkLostEvent, LinkRestored, PoseRecovered, PoseStale


@dataclass(frozen=True)
class HealthResult:
    stale: np.ndarray  # (N,) airborne and pose older than the timeout
    latched_commands: np.ndarray  # (N,) with pose-loss landings latched
    link_lost: np.ndarray  # (N,)
    events: tuple[Event, ...]


def _age_or_none(age_s: float) -> float | None:
    return float(age_s) if np.isfinite(age_s) else None


@dataclass(frozen=True)
class HealthMonitor:
    pose_timeout_s: float
    pose_loss_land_s: float

    def update(
        self,
        pose_age_s: np.ndarray,
        airborne: np.ndarray,
        link_ok: np.ndarray,
        previous_stale: np.ndarray,
        previous_link_lost: np.ndarray,
        latched_commands: np.ndarray,
        vehicle_ids: tuple[str, ...],
        time_s: float,
    ) -> HealthResult:
        stale = airborne & (pose_age_s > self.pose_timeout_s)
        pose_lost = airborne & (pose_age_s > self.pose_loss_land_s)
        newly_landed = pose_lost & (latched_commands < Command.LAND)
        latched = np.where(pose_lost, np.maximum(latched_commands, Command.LAND), latched_commands).astype(np.int8)
        newly_held = stale & ~previous_stale & ~pose_lost
        recovered = previous_stale & ~stale & airborne & (latched == Command.FLY)
        link_lost = ~link_ok
        events: list[Event] = []
        for index in np.flatnonzero(link_lost & ~previous_link_lost).tolist():
            events.append(LinkLostEvent(time_s, vehicle_ids[index], "link lost; the vehicle is now an obstacle only"))
        for index in np.flatnonzero(~link_lost & previous_link_lost).tolist():
            events.append(LinkRestored(time_s, vehicle_ids[index], "link restored"))
        for index in np.flatnonzero(newly_held).tolist():
            events.append(PoseStale(
                time_s, vehicle_ids[index],
                f"pose {pose_age_s[index]:.2f} s old, over pose_timeout_s {self.pose_timeout_s} s: holding",
                age_s=_age_or_none(pose_age_s[index]), action="hold",
            ))
        for index in np.flatnonzero(newly_landed).tolist():
            events.append(PoseStale(
                time_s, vehicle_ids[index],
                f"pose {pose_age_s[index]:.2f} s old, over pose_loss_land_s {self.pose_loss_land_s} s: landing",
                age_s=_age_or_none(pose_age_s[index]), action="land",
            ))
        for index in np.flatnonzero(recovered).tolist():
            events.append(PoseRecovered(
                time_s, vehicle_ids[index], "pose fresh again: flying on", age_s=float(pose_age_s[index]),
            ))
        return HealthResult(stale, latched, link_lost, tuple(events))
