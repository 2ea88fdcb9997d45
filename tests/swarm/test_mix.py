"""One algorithm per swarm: a mixed batch gives every swarm its own algorithm's velocities, bit for bit."""

import numpy as np
import pytest

from gcs.swarm.mix import AlgorithmMix
from gcs.swarm.params import SIMULATION_PRESET, AlgorithmName
from gcs.swarm.update import SwarmShapeError, next_velocity

ORDER = (AlgorithmName.PSO, AlgorithmName.FFPSO_GRAV, AlgorithmName.PSO_CA, AlgorithmName.FFPSO_LIN)


class Fixed:
    """A random source that hands out given numbers (the same r1, r2 for the mixed and the single batches)."""

    def __init__(self, numbers: np.ndarray) -> None:
        self.numbers = numbers

    def random(self, size: tuple[int, ...]) -> np.ndarray:
        assert tuple(size) == self.numbers.shape
        return self.numbers


def _close_swarms(runs_per_algorithm: int, agents: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(3)
    shape = (len(ORDER) * runs_per_algorithm, agents, 3)
    # Packed into 0.6 m so that many pairs sit within the 0.4 m safety distance.
    position = rng.uniform(0.0, 0.6, shape)
    position[:, 1] = position[:, 0]  # coincident agents take the fixed-direction path
    velocity = rng.uniform(-1.0, 1.0, shape)
    personal = rng.uniform(0.0, 3.0, shape)
    best = rng.uniform(0.0, 3.0, (shape[0], 3))
    return position, velocity, personal, best


def test_each_swarm_of_a_mixed_batch_gets_exactly_its_own_algorithms_velocities():
    runs, agents = 3, 5
    position, velocity, personal, best = _close_swarms(runs, agents)
    coefficients = np.random.default_rng(9).random((len(ORDER) * runs, agents, 6))

    mix = AlgorithmMix.of(ORDER, [runs] * len(ORDER))
    mixed = next_velocity(mix, velocity, position, personal, best, SIMULATION_PRESET, Fixed(coefficients))
    for index, algorithm in enumerate(ORDER):
        rows = slice(index * runs, (index + 1) * runs)
        alone = next_velocity(
            algorithm, velocity[rows], position[rows], personal[rows], best[rows], SIMULATION_PRESET, Fixed(coefficients[rows])
        )
        np.testing.assert_array_equal(mixed[rows], alone, err_msg=algorithm.value)
    # The algorithms really differ on these swarms, so the equality above is not vacuous.
    assert not np.array_equal(mixed[:runs], mixed[runs : 2 * runs])


def test_a_mix_must_match_the_batch_and_name_known_algorithms():
    position, velocity, personal, best = _close_swarms(1, 3)
    with pytest.raises(SwarmShapeError, match="AlgorithmMix of 2 swarms"):
        next_velocity(
            AlgorithmMix.of([AlgorithmName.PSO], [2]), velocity, position, personal, best, SIMULATION_PRESET, np.random.default_rng(0)
        )
    with pytest.raises(ValueError, match="codes must lie in"):
        AlgorithmMix(np.array([0, 7]))
    mix = AlgorithmMix.of([AlgorithmName.PSO_CA, AlgorithmName.PSO], [2, 1])
    assert mix.mask(AlgorithmName.PSO).tolist() == [False, False, True]
    assert mix.select(np.array([True, False, True])).mask(AlgorithmName.PSO_CA).tolist() == [True, False]
