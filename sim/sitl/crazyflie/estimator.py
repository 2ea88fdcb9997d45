"""The state estimate of every SITL Crazyflie: what ``stateEstimate.*`` and ``kalman.varP*`` report.

A SITL Crazyflie has no positioning deck. Two cases, per vehicle:

- **truth** (the default): the estimate is the simulator's measured position
  (truth plus the world's pose noise), as if a perfect positioning system
  fed the estimator; ``kalman.varPX/Y/Z`` stay at :data:`TRUTH_VARIANCE_M2`.
- **external positioning** (the SITL started in the external-positioning
  profile, or a client selecting the Kalman estimator, ``stabilizer.estimator
  = 2``): only external poses (localization ``extpos`` / ``extpose``
  packets, as a motion-capture forwarder sends them) hold the estimate to
  the truth. Between them it drifts: each vehicle has a seeded bias
  velocity (standard deviation :data:`DRIFT_BIAS_MPS` per horizontal axis,
  :data:`DRIFT_BIAS_Z_MPS` vertically) plus a random walk of
  :data:`DRIFT_WALK_M_PER_SQRT_S` per square-root second, and the position
  variance grows by the walk's variance per second. An external pose is
  fused as a Kalman update per axis with the measurement variance
  ``locSrv.extPosStdDev ** 2``. ``kalman.resetEstimation`` puts the estimate
  at ``kalman.initialX/Y/Z`` with the firmware's initial standard deviations
  (100 m horizontally, 1 m vertically: ``kalman_core.c``), so it is useless
  until poses arrive. Typically, 10 s without poses leaves an estimate
  about half a metre off and a variance far above any "converged" threshold.

The simulated controller still flies on the truth: only what the vehicle
reports is wrong, which is what a GCS's pre-flight checks have to catch.
Everything is vectorised over the fleet; the generator is explicit.
"""

from __future__ import annotations

import math

import numpy as np

TRUTH_VARIANCE_M2 = 1e-6
DRIFT_BIAS_MPS = 0.05
DRIFT_BIAS_Z_MPS = 0.01
DRIFT_WALK_M_PER_SQRT_S = 0.02
STALE_FIX_S = 0.5
INITIAL_STD_DEV_M = np.array([100.0, 100.0, 1.0])
"""``stdDevInitialPosition_xy`` / ``_z`` of the firmware's Kalman filter."""


class FleetEstimator:
    """The position estimates of ``count`` vehicles (see the module docstring)."""

    def __init__(self, count: int, rng: np.random.Generator, *, external_positioning: bool = False) -> None:
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self._rng = rng
        self.profile_external = external_positioning
        self.external = np.full(count, external_positioning, dtype=bool)
        self.offset_m = np.zeros((count, 3))
        self.bias_mps = rng.normal(0.0, 1.0, (count, 3)) * np.array([DRIFT_BIAS_MPS, DRIFT_BIAS_MPS, DRIFT_BIAS_Z_MPS])
        self.variance_m2 = np.where(self.external[:, None], INITIAL_STD_DEV_M**2, TRUTH_VARIANCE_M2)
        self.fused = np.zeros(count, dtype=np.int64)
        self.fix_s = np.full(count, -math.inf)
        self._last_s: float | None = None

    def select_kalman(self, index: int, kalman: bool) -> None:
        """The client set ``stabilizer.estimator``: Kalman needs external poses (no deck here)."""
        external = kalman or self.profile_external
        if external and not self.external[index]:
            self.variance_m2[index] = INITIAL_STD_DEV_M**2
        elif not external:
            self.offset_m[index] = 0.0
            self.variance_m2[index] = TRUTH_VARIANCE_M2
        self.external[index] = external

    def reset(self, index: int, truth_m: np.ndarray, initial_m: np.ndarray) -> None:
        """``kalman.resetEstimation``: the estimate jumps to ``initial_m``, its variance to the initial one."""
        if self.external[index]:
            self.offset_m[index] = np.asarray(initial_m, dtype=float) - truth_m
            self.variance_m2[index] = INITIAL_STD_DEV_M**2

    def predict(self, now_s: float) -> None:
        """Drift every externally positioned estimate up to ``now_s``."""
        dt_s = 0.0 if self._last_s is None else max(now_s - self._last_s, 0.0)
        self._last_s = now_s
        if dt_s == 0.0 or not self.external.any():
            return
        drifting = self.external
        walk = self._rng.normal(0.0, DRIFT_WALK_M_PER_SQRT_S * math.sqrt(dt_s), self.offset_m.shape)
        self.offset_m[drifting] += (self.bias_mps * dt_s + walk)[drifting]
        self.variance_m2[drifting] += DRIFT_WALK_M_PER_SQRT_S**2 * dt_s + (self.bias_mps[drifting] * dt_s) ** 2

    def fuse(self, index: int, truth_m: np.ndarray, measured_m: np.ndarray, std_dev_m: float) -> None:
        """One external position of vehicle ``index``: a Kalman update of each axis."""
        if not self.external[index]:
            return
        measurement_var = max(float(std_dev_m), 1e-4) ** 2
        variance = self.variance_m2[index]
        gain = variance / (variance + measurement_var)
        estimate = truth_m + self.offset_m[index]
        estimate = estimate + gain * (np.asarray(measured_m, dtype=float) - estimate)
        self.offset_m[index] = estimate - truth_m
        self.variance_m2[index] = (1.0 - gain) * variance
        self.fused[index] += 1
        self.fix_s[index] = self._last_s if self._last_s is not None else 0.0

    def positions_m(self, truth_m: np.ndarray) -> np.ndarray:
        """The estimates ``(N, 3)`` for the measured positions ``truth_m``."""
        return truth_m + self.offset_m

    def velocities_mps(self, truth_mps: np.ndarray) -> np.ndarray:
        """The velocity estimates: those without a pose for :data:`STALE_FIX_S` carry their bias."""
        now_s = self._last_s if self._last_s is not None else 0.0
        stale = self.external & (now_s - self.fix_s > STALE_FIX_S)
        return truth_mps + np.where(stale[:, None], self.bias_mps, 0.0)
