"""What planning a landing wave's spots costs: :func:`gcs.safety.landing_spots.plan_landing_spots`.

    .venv/bin/python bench/bench_landing_spots.py [--sizes 5,50,200] [--repeats 7]

For each wave size N the vehicles are spread about 1.5 m apart on a square
grid (heights 1.0-2.5 m, seeded jitter) over an arena sized for N, with N
vehicles already on the ground: every other one right below a vehicle of the
wave (it has to move), the rest in between. A low box (0.6 m square, 0.4 m
tall) stands under every fifth vehicle of the wave. The plan runs once as a
warm-up and then ``--repeats`` times; the median is printed with the number
of vehicles moved and the time per moved vehicle (the planner's loop is over
those, each tested as arrays of candidate spots).
"""

from __future__ import annotations

import argparse
import functools
import time

import numpy as np

from gcs.config.models import ArenaConfig, SafetyConfig
from gcs.obstacles import Box, ObstacleSet
from gcs.safety.geofence import Geofence
from gcs.safety.landing_spots import plan_landing_spots

SPACING_M = 1.5
CLEARANCE_M = 0.4  # the waves' conflict distance with the defaults (separation 0.4 m, column radius 0.3 m)
OBSTACLE_CLEARANCE_M = 0.2  # a 0.05 m vehicle plus the default margin


def scene(count: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, ObstacleSet, Geofence]:
    """The wave, the vehicles on the ground, the boxes and the fence for ``count`` vehicles."""
    per_row = int(np.ceil(np.sqrt(count)))
    side_m = per_row * SPACING_M + 1.0
    grid = (np.stack(np.meshgrid(np.arange(per_row), np.arange(per_row)), axis=-1).reshape(-1, 2)[:count] + 0.5) * SPACING_M + 0.5
    wave = np.concatenate([grid + rng.uniform(-0.2, 0.2, grid.shape), rng.uniform(1.0, 2.5, (count, 1))], axis=1)
    below = grid[::2] + rng.uniform(-0.1, 0.1, grid[::2].shape)
    between = grid[1::2] + SPACING_M / 2.0
    grounded = np.concatenate([below, between])[:count]
    boxes = [Box(f"box{index}", (x - 0.3, y - 0.3, 0.0), (x + 0.3, y + 0.3, 0.4)) for index, (x, y) in enumerate(wave[1::5, :2].tolist())]
    fence = Geofence.from_config(ArenaConfig(min_m=(0.0, 0.0, 0.0), max_m=(side_m + 1.0, side_m + 1.0, 3.0)), SafetyConfig())
    return wave, grounded, ObstacleSet.of(boxes), fence


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="5,50,200", help="wave sizes, comma-separated")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    rng = np.random.default_rng(7)
    print(f"{'N':>5} {'moved':>6} {'plan ms':>9} {'ms per moved':>13}")
    for count in (int(size) for size in args.sizes.split(",")):
        wave, grounded, boxes, fence = scene(count, rng)
        plan = functools.partial(
            plan_landing_spots, wave, [f"v{index}" for index in range(count)], fence=fence, clearance_m=CLEARANCE_M,
            grounded_m=grounded, obstacles=boxes, obstacle_clearance_m=OBSTACLE_CLEARANCE_M, move_margin_m=0.05,
        )  # fmt: skip
        spots = plan()
        times_s = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            plan()
            times_s.append(time.perf_counter() - start)
        median_ms = 1e3 * float(np.median(times_s))
        moved = int(spots.moved.sum())
        print(f"{count:>5} {moved:>6} {median_ms:>9.2f} {median_ms / max(moved, 1):>13.3f}")


if __name__ == "__main__":
    main()
