"""Pose and link health: which vehicles the supervisor may steer at all.

Three steps by pose age, for airborne vehicles:

* older than ``pose_brake_s`` (default 0.25 s): *braked*. A stale position
  gives setpoints computed for where the vehicle no longer is, and it would
  carry on at its last velocity until ``pose_timeout_s``; so from the first
  tick its pose is this old its setpoint is zero, with command FLY (a zero
  velocity setpoint, not a mode change: the next fresh pose lets it fly on
  with no HOLD / FLY commands toggled by a late packet), and the others treat
  it as an obstacle at its last position. Event ``PoseStale`` with
  ``action="brake"`` at onset, ``PoseRecovered`` when the pose is fresh again.
  The default is 2.5 periods of the default 10 Hz loop: one pose may be late
  or lost (an age of up to two periods is ordinary jitter at 10 Hz telemetry)
  but not two in a row, and at the default 1 m/s speed bound a vehicle flies
  at most 0.25 m unseen, half the default 0.5 m separation. It must be below
  ``pose_timeout_s`` (the config validator checks) and should be above the
  slowest pose source's period, or the vehicle is braked between poses.
* older than ``pose_timeout_s``: held (command HOLD).
* older than ``pose_loss_land_s``: landed, and the landing is latched.

Ages come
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
    braked: np.ndarray  # (N,) airborne, pose older than pose_brake_s but not stale
    stale: np.ndarray  # (N,) airborne and pose older than the timeout
    latched_commands: np.ndarray  # (N,) with pose-loss landings latched
    link_lost: np.ndarray  # (N,)
    events: tuple[Event, ...]


def _age_or_none(age_s: float) -> float | None:
    return float(age_s) if np.isfinite(age_s) else None


def _stale_events(
    starting: np.ndarray,
    pose_age_s: np.ndarray,
    limit_name: str,
    limit_s: float,
    doing: str,
    action: str,
    vehicle_ids: tuple[str, ...],
    time_s: float,
) -> list[PoseStale]:
    """One :class:`PoseStale` per vehicle whose pose just grew older than ``limit_s``."""
    return [
        PoseStale(
            time_s,
            vehicle_ids[index],
            f"pose {pose_age_s[index]:.2f} s old, over {limit_name} {limit_s} s: {doing}",
            age_s=_age_or_none(pose_age_s[index]),
            action=action,
        )
        for index in np.flatnonzero(starting).tolist()
    ]


@dataclass(frozen=True)
class HealthMonitor:
    pose_timeout_s: float
    pose_loss_land_s: float
    pose_brake_s: float = float("inf")  # no brake unless given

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
        previous_braked: np.ndarray | None = None,
    ) -> HealthResult:
        if previous_braked is None:
            previous_braked = np.zeros(airborne.shape, dtype=bool)
        stale = airborne & (pose_age_s > self.pose_timeout_s)
        braked = airborne & (pose_age_s > self.pose_brake_s) & ~stale
        newly_braked = braked & ~previous_braked & ~previous_stale
        pose_lost = airborne & (pose_age_s > self.pose_loss_land_s)
        newly_landed = pose_lost & (latched_commands < Command.LAND)
        latched = np.where(pose_lost, np.maximum(latched_commands, Command.LAND), latched_commands).astype(np.int8)
        newly_held = stale & ~previous_stale & ~pose_lost
        recovered = (previous_stale | previous_braked) & ~stale & ~braked & airborne & (latched == Command.FLY)
        link_lost = ~link_ok
        events: list[Event] = [
            *(
                LinkLostEvent(time_s, vehicle_ids[index], "link lost; the vehicle is now an obstacle only")
                for index in np.flatnonzero(link_lost & ~previous_link_lost).tolist()
            ),
            *(
                LinkRestored(time_s, vehicle_ids[index], "link restored")
                for index in np.flatnonzero(~link_lost & previous_link_lost).tolist()
            ),
            *_stale_events(newly_braked, pose_age_s, "pose_brake_s", self.pose_brake_s, "braking", "brake", vehicle_ids, time_s),
            *_stale_events(newly_held, pose_age_s, "pose_timeout_s", self.pose_timeout_s, "holding", "hold", vehicle_ids, time_s),
            *_stale_events(newly_landed, pose_age_s, "pose_loss_land_s", self.pose_loss_land_s, "landing", "land", vehicle_ids, time_s),
            *(
                PoseRecovered(time_s, vehicle_ids[index], "pose fresh again: flying on", age_s=float(pose_age_s[index]))
                for index in np.flatnonzero(recovered).tolist()
            ),
        ]
        return HealthResult(braked, stale, latched, link_lost, tuple(events))
