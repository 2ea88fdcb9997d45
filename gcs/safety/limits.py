"""Speed and acceleration limits on velocity setpoints, shapes ``(..., N, 3)``."""

from __future__ import annotations

import numpy as np

from sim.vector_math import clip_norm

__all__ = ["clip_norm", "limit_acceleration", "limit_speed"]


def limit_speed(v_mps: np.ndarray, max_speed_mps: float) -> np.ndarray:
    """The setpoints with their speed (norm) clipped to ``max_speed_mps``."""
    return clip_norm(v_mps, max_speed_mps)


def limit_acceleration(v_mps: np.ndarray, previous_mps: np.ndarray, max_accel_mps2: float, period_s: float) -> np.ndarray:
    """The setpoints moved at most ``max_accel_mps2 * period_s`` away from the previous ones.

    The step is a norm clip of the change, so the result lies on the segment
    between the previous and the requested setpoint: when both are within a
    speed limit, so is the result.
    """
    return previous_mps + clip_norm(v_mps - previous_mps, max_accel_mps2 * period_s)
