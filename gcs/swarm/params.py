"""Hyperparameters of the swarm algorithms and the paper's presets."""

from __future__ import annotations

import enum
from dataclasses import dataclass, replace


class AlgorithmName(str, enum.Enum):
    """The four algorithms of the paper."""

    PSO = "pso"  # equations 1-2
    PSO_CA = "pso-ca"  # PSO with move-apart collision avoidance
    FFPSO_LIN = "ffpso-lin"  # equations 3-6
    FFPSO_GRAV = "ffpso-grav"  # equations 3-4, 6-7


@dataclass(frozen=True)
class SwarmParams:
    """Hyperparameters of equations 1-7.

    Velocities are in metres per second and the update runs once per control
    period ``dt_s``: equation 2 reads ``x(t+1) = x(t) + v(t+1) * dt_s``.

    Attributes:
        omega: inertia weight (eq. 1).
        theta1: cognitive weight, pull to the personal best (eq. 1).
        theta2: social weight, pull to the global best (eq. 1).
        theta3: force-field weight (eq. 3).
        safety_distance_m: S, beyond which a force field is zero (eqs. 5, 7)
            and within which PSO-CA moves agents apart.
        p: fall-off exponent of the GRAV field (eq. 7).
        contact_distance_m: D_ik = R_i + R_k, the same for every pair (eq. 7).
        grav_min_gap_m: the GRAV field's cap: the gap ``|r| - D`` is taken as
            at least this, so the field stays finite (at most
            ``grav_min_gap_m ** -p``) at and inside contact.
        speed_limit_mps: the norm of every output velocity is clipped to this.
        avoidance_speed_mps: PSO-CA's move-apart speed.
    """

    omega: float = 1.0
    theta1: float = 1.0
    theta2: float = 1.0
    theta3: float = 1.0
    safety_distance_m: float = 0.4
    p: float = 1.5
    contact_distance_m: float = 0.0
    grav_min_gap_m: float = 0.01
    speed_limit_mps: float = 1.0
    avoidance_speed_mps: float = 0.5

    def with_changes(self, **changes: float) -> SwarmParams:
        return replace(self, **changes)

    def from_per_step(self, rate_hz: float) -> SwarmParams:
        """These gains read per step (``x(t+1) = x(t) + v(t+1)``), as m/s gains for an update at ``rate_hz``.

        A per-step velocity is metres per step, ``rate_hz`` times smaller
        than the same motion in m/s, so each theta scales by ``rate_hz``
        (omega is a ratio of velocities and keeps its value). For example
        the paper's theta = 1 read per step at 10 Hz is theta = 10 /s here.
        """
        if not rate_hz > 0:
            raise ValueError(f"from_per_step: rate_hz must be > 0, got {rate_hz!r}")
        return replace(self, theta1=self.theta1 * rate_hz, theta2=self.theta2 * rate_hz, theta3=self.theta3 * rate_hz)


SIMULATION_PRESET = SwarmParams(omega=1.0, theta1=1.0, theta2=1.0, theta3=1.0, safety_distance_m=0.4, p=1.5, contact_distance_m=0.0)
"""Section IV-A: the ARGoS simulation study."""

LAB_PRESET = SwarmParams(omega=0.6, theta1=1.0, theta2=1.0, theta3=1.0, safety_distance_m=0.5, p=1.5, contact_distance_m=0.0)
"""Section IV-B: three Crazyflie 2.0 under motion capture."""

PRESETS: dict[str, SwarmParams] = {"simulation": SIMULATION_PRESET, "lab": LAB_PRESET}
