"""A mission's random streams, all from its ``seed``: one function, so a dry run draws what the flight will."""

from __future__ import annotations

import numpy as np


def mission_generators(seed: int) -> tuple[np.random.Generator, np.random.Generator, np.random.Generator]:
    """The streams of start placement, the algorithm and the simulated world (independent children of ``seed``)."""
    placement, algorithm, world = np.random.default_rng(seed).spawn(3)
    return placement, algorithm, world
