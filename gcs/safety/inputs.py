"""Input hygiene: malformed numbers are counted and dropped, never trusted.

* a non-finite position is replaced by the vehicle's last known one (NaN if
  none: the vehicle then takes part in no pairwise rule);
* a NaN or negative pose age, or a non-finite position, makes the age count
  from the last valid pose the supervisor saw (``+inf`` if it never saw one);
  an age of ``+inf`` is a valid way to say "no pose yet", and with it a
  non-finite position is expected, not malformed. An age a hair below
  zero (down to ``-POSE_AGE_TOLERANCE_S``) is floating-point rounding of
  ``now - stamp`` for a pose stamped this instant: it is taken as zero, while
  a stamp really in the future is refused;
* a non-finite measured velocity is taken as zero;
* a non-finite desired velocity is taken as zero (hover).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.safety.events import MalformedInput
from gcs.safety.snapshot import SwarmSnapshot

POSE_AGE_TOLERANCE_S = 1e-6
"""Pose ages down to minus this are rounding (taken as 0 s); below it, a future stamp (malformed)."""


@dataclass(frozen=True)
class CleanInputs:
    positions_m: np.ndarray  # (N, 3), NaN where never known
    velocities_mps: np.ndarray  # (N, 3)
    pose_age_s: np.ndarray  # (N,), >= 0, +inf where never known
    desired_mps: np.ndarray  # (N, 3)
    last_pose_time_s: np.ndarray  # (N,)
    malformed: np.ndarray  # (N,) bool: some input of the vehicle was dropped
    events: tuple[MalformedInput, ...]


def clean_inputs(
    snapshot: SwarmSnapshot,
    desired_mps: np.ndarray,
    last_positions_m: np.ndarray,
    last_pose_time_s: np.ndarray,
    previous_malformed: np.ndarray,
) -> CleanInputs:
    time_s = snapshot.time_s
    position_ok = np.all(np.isfinite(snapshot.positions_m), axis=1)
    raw_age = snapshot.pose_age_s
    age_ok = ~np.isnan(raw_age) & (raw_age >= -POSE_AGE_TOLERANCE_S)
    age = np.where(age_ok, np.maximum(raw_age, 0.0), raw_age)
    velocity_ok = np.all(np.isfinite(snapshot.velocities_mps), axis=1)
    desired_ok = np.all(np.isfinite(desired_mps), axis=1)
    pose_ok = position_ok & age_ok

    pose_time = np.where(pose_ok, time_s - np.where(age_ok, age, 0.0), last_pose_time_s)
    with np.errstate(invalid="ignore"):
        age_from_memory = time_s - last_pose_time_s
    clean_age = np.where(pose_ok, age, np.where(np.isnan(age_from_memory), np.inf, age_from_memory))
    clean_age = np.maximum(clean_age, 0.0)
    positions = np.where(position_ok[:, None], snapshot.positions_m, last_positions_m)
    velocities = np.where(velocity_ok[:, None], snapshot.velocities_mps, 0.0)
    desired = np.where(desired_ok[:, None], desired_mps, 0.0)

    position_as_said = position_ok | np.isposinf(raw_age)  # no pose yet: no position either
    checks = (("position", position_as_said), ("pose_age", age_ok), ("velocity", velocity_ok), ("desired", desired_ok))
    malformed = ~(position_as_said & age_ok & velocity_ok & desired_ok)
    events = tuple(
        MalformedInput(
            time_s,
            snapshot.vehicle_ids[index],
            "malformed input dropped: " + ", ".join(name for name, ok in checks if not ok[index]),
            fields=tuple(name for name, ok in checks if not ok[index]),
        )
        for index in np.flatnonzero(malformed & ~previous_malformed).tolist()
    )
    return CleanInputs(positions, velocities, clean_age, desired, pose_time, malformed, events)
