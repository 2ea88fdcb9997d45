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
- Body (collision) radius: by default 0.015 m, half the side of the paper's
  "9 cm^2" vehicle, so two vehicles touch when their centres are closer
  than 0.03 m; the ``per-second`` and ``per-step`` readings use a real
  Crazyflie's 0.05 m.
- Crash: a *contact onset*, counted once: a pair whose centres come closer
  than the sum of their radii, having been apart. Motion between samples is
  taken as straight, and the closest approach along it is checked, so a pair
  that passes through contact within one step counts too. Pairs touching at
  the start are not counted until they have separated.
- Detection radius: a goal is found when a vehicle is within 0.25 m of it.
- Initial state: positions uniform in the arena inset by the collision
  radius; velocities of uniform random direction and a speed uniform in
  [0, speed limit].
- Units of equation 1 (``units``, see :class:`EquationUnits`): the paper
  writes ``x(t+1) = x(t) + v(t+1)``, a velocity in metres per *step*; the
  GCS flies velocities in metres per *second* with ``x += v dt``. Read
  per step, every theta acts ``rate_hz`` times as strongly as read per
  second. :data:`READINGS` names the readings compared in REPORT.md; the
  default (:data:`DEFAULT_READING`, per second with the paper's body) was
  chosen by measurement, see docs/paper-study.md.
- Arena walls: a vehicle stops at the box (its position is clamped to it).
- Velocity memory (``walls``, see :class:`WallRule`): ``v_i(t)`` in
  equation 1 is the velocity commanded at the previous step, with the
  component a wall blocked reversed (:func:`gcs.swarm.update.wall_velocity_memory`
  with ``reflect``, PSO's reflecting boundary): the wall turns the vehicle
  back into the room. Dropping that component instead (``WallRule.STOP``)
  strands a swarm whose agents and bests all lie on one face of the box;
  docs/paper-study.md has the measurement.
- PSO-CA: see :func:`gcs.swarm.update.collision_avoidance` (move apart at
  0.5 m/s along the sum of unit vectors from close neighbours).
- Success: both goals found within 1,200 steps; for mean steps, a run that
  did not find both goals counts as 1,200 steps (censored; the success rate
  is reported beside it).
- The safety supervisor is not in the loop: the study measures the
  algorithms themselves. With ``obstacles`` (beyond the paper), its obstacle
  rule is (``obstacle_rule``, see :mod:`gcs.experiments.obstacle_course`),
  and the study counts what the algorithm alone would have entered.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field, replace
from typing import Any

from gcs.obstacles import ObstacleSet, Shape
from gcs.swarm.params import SIMULATION_PRESET, AlgorithmName, SwarmParams

PAPER_ALGORITHMS = (AlgorithmName.PSO, AlgorithmName.PSO_CA, AlgorithmName.FFPSO_LIN, AlgorithmName.FFPSO_GRAV)
PAPER_SIZES = tuple(range(2, 11))
PAPER_RUNS = 500


class WallRule(str, enum.Enum):
    """What equation 1 remembers as ``v_i(t)`` for a vehicle that a wall of the arena stopped.

    ``REFLECT``: the command with the blocked component reversed (the default).
    ``STOP``: the command with the blocked component dropped (what the vehicle flew).
    ``COMMAND``: the command as given (the first rule, kept for comparison; it pins agents to walls).
    """

    REFLECT = "reflect"
    STOP = "stop"
    COMMAND = "command"


class EquationUnits(str, enum.Enum):
    """How the paper's equation 2 is read.

    ``PER_SECOND``: velocities are m/s and ``x(t+1) = x(t) + v(t+1) dt``
    (the live GCS's convention); the thetas act as given.
    ``PER_STEP``: ``x(t+1) = x(t) + v(t+1)`` literally, a velocity in metres
    per step; in m/s this is every theta multiplied by ``rate_hz``
    (``1 / dt``), the inertia weight unchanged.
    """

    PER_SECOND = "per-second"
    PER_STEP = "per-step"


@dataclass(frozen=True)
class StudyProtocol:
    """Everything one simulated run depends on, apart from the algorithm, swarm size and seed."""

    arena_min_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    arena_max_m: tuple[float, float, float] = (10.0, 10.0, 5.0)
    goals_m: tuple[tuple[float, float, float], ...] = ((3.0, 5.0, 2.5), (7.0, 5.0, 2.5))
    max_steps: int = 1200
    rate_hz: float = 10.0
    detection_radius_m: float = 0.25
    collision_radius_m: float = 0.015
    vehicle_model: str = "kinematic"
    physics_rate_hz: float = 100.0
    params: SwarmParams = field(default_factory=lambda: SIMULATION_PRESET)
    units: EquationUnits = EquationUnits.PER_SECOND
    walls: WallRule = WallRule.REFLECT
    obstacles: tuple[Shape, ...] = ()  # beyond the paper: boxes and vertical cylinders (gcs.obstacles)
    obstacle_margin_m: float = 0.15  # the vehicles keep out of each obstacle grown by the body radius plus this (the mission's default)
    obstacle_rule: bool = True  # the supervisor's obstacle rule filters the commands (False: the algorithm alone)

    def __post_init__(self) -> None:
        low, high = self.arena_min_m, self.arena_max_m
        if len(low) != 3 or len(high) != 3 or not all(a < b for a, b in zip(low, high, strict=True)):
            raise ValueError(f"StudyProtocol: arena_min_m {low} must lie below arena_max_m {high} on every axis")
        if not self.goals_m:
            raise ValueError("StudyProtocol.goals_m: at least one goal is needed")
        for index, goal in enumerate(self.goals_m):
            if len(goal) != 3 or not all(a <= g <= b for a, g, b in zip(low, goal, high, strict=True)):
                raise ValueError(f"StudyProtocol.goals_m[{index}] = {goal}: must be x,y,z inside the arena {low}-{high}")
        if self.max_steps < 1 or self.rate_hz <= 0 or self.detection_radius_m <= 0 or self.collision_radius_m <= 0:
            raise ValueError("StudyProtocol: max_steps, rate_hz, detection_radius_m and collision_radius_m must be > 0")
        if self.obstacle_margin_m < 0:
            raise ValueError(f"StudyProtocol.obstacle_margin_m must be >= 0, got {self.obstacle_margin_m}")
        zones = self.obstacle_set.inflated(self.collision_radius_m + self.obstacle_margin_m)
        for index, goal in enumerate(self.goals_m):
            if inside := zones.containing(goal):
                raise ValueError(f"StudyProtocol.goals_m[{index}] = {goal}: inside the obstacle {zones.shapes[inside[0]].name}")
        object.__setattr__(self, "units", EquationUnits(self.units))
        object.__setattr__(self, "walls", WallRule(self.walls))

    @property
    def obstacle_set(self) -> ObstacleSet:
        return ObstacleSet.of(self.obstacles)

    @property
    def dt_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def algorithm_params(self) -> SwarmParams:
        """The hyperparameters in the GCS's m/s convention under this protocol's reading of equation 2."""
        return self.params if self.units is EquationUnits.PER_SECOND else self.params.from_per_step(self.rate_hz)

    def with_params(self, **changes: float) -> StudyProtocol:
        return replace(self, params=self.params.with_changes(**changes))

    def with_changes(self, **changes: Any) -> StudyProtocol:
        return replace(self, **changes)


PAPER_BODY_RADIUS_M = 0.015
"""Half the side of the paper's "9 cm^2" vehicle (a 3 cm square)."""

CRAZYFLIE_BODY_RADIUS_M = 0.05
"""A real Crazyflie 2.x: 92 mm motor to motor, so about 0.05 m to the propeller tips."""

READINGS: dict[str, StudyProtocol] = {
    "per-second-paper-body": StudyProtocol(units=EquationUnits.PER_SECOND, collision_radius_m=PAPER_BODY_RADIUS_M),
    "per-second": StudyProtocol(units=EquationUnits.PER_SECOND, collision_radius_m=CRAZYFLIE_BODY_RADIUS_M),
    "per-step": StudyProtocol(units=EquationUnits.PER_STEP, collision_radius_m=CRAZYFLIE_BODY_RADIUS_M),
    "per-step-paper-body": StudyProtocol(units=EquationUnits.PER_STEP, collision_radius_m=PAPER_BODY_RADIUS_M),
}
"""The readings of the paper's protocol compared in REPORT.md: units of equation 2 x body size."""

DEFAULT_READING = "per-second-paper-body"
"""The study's default, chosen by measurement (docs/paper-study.md): it is ``StudyProtocol()``."""

READING_NOTES: dict[str, str] = {
    "per-second-paper-body": "v in m/s (x += v dt), theta as given; body radius 0.015 m (the paper's 9 cm^2 vehicle)",
    "per-second": "v in m/s (x += v dt), theta as given; body radius 0.05 m (a real Crazyflie)",
    "per-step": "eq. 2 literally (x += v per step): every theta x rate_hz; body radius 0.05 m",
    "per-step-paper-body": "eq. 2 literally (x += v per step): every theta x rate_hz; body radius 0.015 m",
}

GOAL_SETS: dict[str, tuple[tuple[float, float, float], ...]] = {
    "paper": ((3.0, 5.0, 2.5), (7.0, 5.0, 2.5)),
    "near-walls": ((2.0, 2.0, 1.0), (8.0, 8.0, 4.0)),
    "corners": ((8.0, 2.0, 4.0), (1.0, 9.0, 1.0)),
    "high-low": ((5.0, 5.0, 4.5), (5.0, 5.0, 0.5)),
}
"""Named goal sequences: the paper's, and held-out ones near the walls, in opposite corners, high then low."""


class GoalSpecError(ValueError):
    """A --goals value that names no goal set and is not ``x,y,z;x,y,z``."""


def parse_goals(text: str) -> tuple[str, tuple[tuple[float, float, float], ...]]:
    """``(name, goals)`` from a goal-set name or ``"x,y,z;x,y,z"`` (the name is then the text itself)."""
    text = text.strip()
    if text in GOAL_SETS:
        return text, GOAL_SETS[text]
    goals = []
    for index, part in enumerate(filter(None, (item.strip() for item in text.split(";")))):
        try:
            values = tuple(float(value) for value in part.split(","))
        except ValueError:
            raise GoalSpecError(f"--goals {text!r}: goal {index + 1} ({part!r}) must be three numbers x,y,z") from None
        if len(values) != 3:
            raise GoalSpecError(f"--goals {text!r}: goal {index + 1} ({part!r}) has {len(values)} numbers, expected x,y,z")
        goals.append((values[0], values[1], values[2]))
    if not goals:
        raise GoalSpecError(f"--goals {text!r}: expected a goal set ({', '.join(GOAL_SETS)}) or x,y,z;x,y,z")
    return text, tuple(goals)
