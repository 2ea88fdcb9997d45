"""The obstacle field: equations 5 and 7 between an agent and an obstacle's surface.

Beyond the paper. An obstacle pushes an agent the way another agent does
in FFPSO (equation 4), along the obstacle's outward normal ``n`` at the
agent (:meth:`gcs.obstacles.ObstacleSet.distance_and_normal`), with the
gap ``d`` to the obstacle's surface in place of the distance between two
agents:

- FFPSO-LIN (as equation 5): ``(S - d) n`` within the safety distance S;
- FFPSO-GRAV (as equation 7): ``max(d, grav_min_gap_m) ** -p n`` within S,
  capped like the agent field (the contact distance is already in the
  obstacle's inflation).

Summed over obstacles and weighted by ``theta3`` in equation 3. PSO and
PSO-CA get no obstacle field: they are the paper's baselines, and the
supervisor's obstacle rule alone keeps them out. Inside an obstacle
(``d < 0``) the field points out through the nearest face at its cap.
"""

from __future__ import annotations

import numpy as np

from gcs.obstacles import ObstacleSet
from gcs.swarm.fields import grav_field_magnitude, linear_field_magnitude
from gcs.swarm.params import SwarmParams


def obstacle_field(position_m: np.ndarray, obstacles: ObstacleSet, params: SwarmParams, grav: np.ndarray | bool) -> np.ndarray:
    """The obstacle field per agent ``(..., N, 3)``; ``grav`` (broadcast to ``(..., N)``) picks GRAV over LIN."""
    gap_m, normal = obstacles.distance_and_normal(position_m)  # (..., N, M), (..., N, M, 3)
    safety_m = params.safety_distance_m
    linear = linear_field_magnitude(gap_m, safety_m)
    gravity = grav_field_magnitude(gap_m, safety_m, params.p, 0.0, params.grav_min_gap_m)
    magnitude = np.where(np.asarray(grav)[..., None], gravity, linear)
    return np.sum(magnitude[..., None] * normal, axis=-2)
