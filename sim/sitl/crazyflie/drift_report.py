"""How far the SITL Crazyflie's estimate drifts, with and without external poses.

``python -m sim.sitl.crazyflie.drift_report [--count 10] [--seconds 10] [--pose-rate-hz 50] [--seed 1]``
runs :class:`~sim.sitl.crazyflie.estimator.FleetEstimator` for ``count``
vehicles standing still, on its own (no world, no sockets), once without
poses and once fed exact external positions at ``--pose-rate-hz``, at the
firmware's default ``locSrv.extPosStdDev`` (0.01 m), and prints the median
and largest estimate error and the median largest position variance.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import numpy as np

from sim.sitl.crazyflie.estimator import FleetEstimator

TICK_S = 0.01
EXT_POS_STD_DEV_M = 0.01


def drift(count: int, seconds: float, pose_rate_hz: float | None, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Errors (m) and largest variances (m^2) of ``count`` still vehicles after ``seconds``."""
    estimator = FleetEstimator(count, np.random.default_rng(seed), external_positioning=True)
    truth_m = np.zeros((count, 3))
    every = None if pose_rate_hz is None else max(1, round(1.0 / (pose_rate_hz * TICK_S)))
    for tick in range(round(seconds / TICK_S)):
        estimator.predict(tick * TICK_S)
        if every is not None and tick % every == 0:
            for index in range(count):  # one packet per vehicle, as they arrive
                estimator.fuse(index, truth_m[index], truth_m[index], EXT_POS_STD_DEV_M)
    errors_m = np.linalg.norm(estimator.positions_m(truth_m) - truth_m, axis=1)
    return errors_m, estimator.variance_m2.max(axis=1)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sim.sitl.crazyflie.drift_report", description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=10)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--pose-rate-hz", type=float, default=50.0)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    for rate_hz in (None, args.pose_rate_hz):
        errors_m, variances_m2 = drift(args.count, args.seconds, rate_hz, args.seed)
        label = "no poses" if rate_hz is None else f"poses at {rate_hz:g} Hz"
        print(
            f"{args.seconds:g} s, {label}: estimate error median {np.median(errors_m):.4f} m, max {errors_m.max():.4f} m; "
            f"largest variance median {np.median(variances_m2):.2e} m^2 ({args.count} vehicles, seed {args.seed})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
