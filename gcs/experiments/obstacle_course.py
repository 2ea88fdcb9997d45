"""Obstacles in the batched engine: start outside them, the supervisor's obstacle rule, and counting entries.

A run's vehicles keep out of each obstacle grown by the body radius
(``StudyProtocol.collision_radius_m``) plus ``StudyProtocol.obstacle_margin_m``:
the *zone*. The algorithm's obstacle field acts from the zone's surface (as
in a mission). Each step:

- ``would_enter``: the vehicles outside every zone whose command, flown for
  one step, would end inside one: what the algorithm alone would do;
- with ``StudyProtocol.obstacle_rule`` (the default) the command goes
  through the supervisor's obstacle rule (:class:`gcs.safety.obstacles.ObstacleExclusion`)
  as a mission's supervisor applies it: braking at ``OBSTACLE_BRAKE_MPS2``
  with a response time of one step plus the vehicle's
  (:data:`gcs.safety.supervisor.GUARD_VEHICLE_RESPONSE_S`);
- ``entries``: the vehicles whose body touches an obstacle at the end of
  the step having been clear at its start (a contact onset, like a crash).

Starts: each agent takes the first of :data:`START_CANDIDATES` uniform draws
that lies outside every zone (the draws are per run, so a run's start does
not depend on the batch it is in).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.obstacles import ObstacleSet
from gcs.safety.obstacles import ObstacleExclusion
from gcs.safety.supervisor import GUARD_VEHICLE_RESPONSE_S
from gcs.swarm.streams import RunStreams

START_CANDIDATES = 8
OBSTACLE_BRAKE_MPS2 = 4.0
"""The braking deceleration of the rule in the study: the supervisor's default ``max_accel_mps2``."""


@dataclass(frozen=True)
class ObstacleCourse:
    """The obstacles of a study protocol as the batched engine uses them."""

    zones: ObstacleSet
    bodies: ObstacleSet
    exclusion: ObstacleExclusion | None

    @classmethod
    def of(
        cls, obstacles: ObstacleSet, body_radius_m: float, margin_m: float, dt_s: float, rule: bool, exit_speed_mps: float
    ) -> ObstacleCourse:
        exclusion = (
            ObstacleExclusion(
                obstacles, np.array(body_radius_m + margin_m), dt_s, OBSTACLE_BRAKE_MPS2, dt_s + GUARD_VEHICLE_RESPONSE_S, exit_speed_mps
            )
            if rule
            else None
        )
        return cls(obstacles.inflated(body_radius_m + margin_m), obstacles.inflated(body_radius_m), exclusion)

    def starts(self, streams: RunStreams, low_m: np.ndarray, high_m: np.ndarray, agents: int) -> np.ndarray:
        """Start positions ``(R, agents, 3)`` outside every zone (where one of the candidates is)."""
        candidates = streams.uniform(low_m, high_m, (streams.runs, START_CANDIDATES, agents, 3))
        clear = ~self.zones.inside(candidates)  # (R, K, N)
        first = np.argmax(clear, axis=1)  # the first clear candidate (0 if none is)
        return np.take_along_axis(candidates, first[:, None, :, None], axis=1)[:, 0]

    def would_enter(self, position_m: np.ndarray, command_mps: np.ndarray, dt_s: float) -> np.ndarray:
        """Per run ``(R,)``: vehicles outside every zone that the command would fly into one within a step."""
        ahead = self.zones.inside(position_m + command_mps * dt_s)
        return np.sum(ahead & ~self.zones.inside(position_m), axis=-1)

    def filter(self, position_m: np.ndarray, command_mps: np.ndarray) -> np.ndarray:
        """The commands through the obstacle rule (unchanged without it)."""
        if self.exclusion is None:
            return command_mps
        bounds = self.exclusion.bounds(position_m)
        wanted = np.where(bounds.inside[..., None], bounds.exit_mps, command_mps)
        return np.clip(wanted, bounds.low_mps, bounds.high_mps)

    def touching(self, position_m: np.ndarray) -> np.ndarray:
        """``(R, N)`` vehicles whose body is inside an obstacle."""
        return self.bodies.inside(position_m)
