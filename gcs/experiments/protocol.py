"""The simulation protocol of the paper's section IV-A, with every open choice made explicit.

What the paper fixes: a 10 x 10 x 5 m arena; random initial positions and
velocities; goal 1 at (3, 5, 2.5), goal 2 at (7, 5, 2.5) presented only once
goal 1 is found; at most 1,200 steps at 10 steps per second; swarm sizes 2 to
10; 500 runs each; omega = theta1 = theta2 = theta3 = 1, S = 0.4 m, p = 3/2,
D = 0.

What it leaves open, and what we chose:
- Vehicle dynamics: ``vehicle_model`` names a model of
  :mod:`sim.vehicle_model`, the same the simulator flies. Default
  ``"kinematic"``: the vehicle flies the commanded velocity at once (the
  particle of equation 2); ``"first_order"`` adds the multirotor's
  bounded-acceleration lag, integrated at ``physics_rate_hz``.
- Speed limit: 1 m/s on every commanded velocity (``SwarmParams.speed_limit_mps``).
- Collision radius: 0.05 m per vehicle (a Crazyflie-class body), so two
  vehicles touch when their centres are closer than 0.1 m.
- Crash: a *contact onset*, counted once: a pair whose centres come closer
  than the sum of their radii, having been apart. Motion between samples is
  taken as straight, and the closest approach along it is checked, so a pair
  that passes through contact within one step counts too. Pairs touching at
  the start are not counted until they have separated.
- Detection radius: a goal is found when a vehicle is within 0.25 m of it.
- Initial state: positions uniform in the arena inset by the collision
  radius; velocities of uniform random direction and a speed uniform in
  [0, speed limit].
- Arena walls: a vehicle stops at the box (its position is clamped to it).
- Velocity memory: ``v_i(t)`` in equation 1 is the velocity commanded at the
  previous step (what the live mission loop uses too).
- PSO-CA: see :func:`gcs.swarm.update.collision_avoidance` (move apart at
  0.5 m/s along the sum of unit vectors from close neighbours).
- Success: both goals found within 1,200 steps; for mean steps, a run that
  did not find both goals counts as 1,200 steps (censored; the success rate
  is reported beside it).
- The safety supervisor is not in the loop: the study measures the
  algorithms themselves.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from gcs.swarm.params import SIMULATION_PRESET, AlgorithmName, SwarmParams

PAPER_ALGORITHMS = (AlgorithmName.PSO, AlgorithmName.PSO_CA, AlgorithmName.FFPSO_LIN, AlgorithmName.FFPSO_GRAV)
PAPER_SIZES = tuple(range(2, 11))
PAPER_RUNS = 500


@dataclass(frozen=True)
class StudyProtocol:
    """Everything one simulated run depends on, apart from the algorithm, swarm size and seed."""

    arena_min_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    arena_max_m: tuple[float, float, float] = (10.0, 10.0, 5.0)
    goals_m: tuple[tuple[float, float, float], ...] = ((3.0, 5.0, 2.5), (7.0, 5.0, 2.5))
    max_steps: int = 1200
    rate_hz: float = 10.0
    detection_radius_m: float = 0.25
    collision_radius_m: float = 0.05
    vehicle_model: str = "kinematic"
    physics_rate_hz: float = 100.0
    params: SwarmParams = field(default_factory=lambda: SIMULATION_PRESET)

    @property
    def dt_s(self) -> float:
        return 1.0 / self.rate_hz

    def with_params(self, **changes: float) -> "StudyProtocol":
        return replace(self, params=self.params.with_changes(**changes))

    def with_changes(self, **changes: object) -> "StudyProtocol":
        return replace(self, **changes)
