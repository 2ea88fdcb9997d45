"""Per-run random streams: run k draws the same numbers however many runs share the batch."""

import numpy as np
import pytest

from gcs.swarm.params import SIMULATION_PRESET, AlgorithmName
from gcs.swarm.streams import RunStreams, run_keys
from gcs.swarm.update import next_velocity


def test_a_run_draws_the_same_numbers_in_any_batch_and_after_others_leave():
    small = RunStreams.for_runs(seed=11, runs=10)
    large = RunStreams.for_runs(seed=11, runs=500)
    np.testing.assert_array_equal(small.random((10, 4, 3)), large.random((500, 4, 3))[:10])
    large.select(np.arange(500) % 7 == 3)  # runs 3, 10, 17, ... stay
    small.select(np.array([3]))
    np.testing.assert_array_equal(small.random((1, 6)), large.random((len(large.keys), 6))[:1])


def test_first_run_offsets_the_streams():
    whole = RunStreams.for_runs(seed=5, runs=20).random((20, 8))
    part = RunStreams.for_runs(seed=5, runs=5, first_run=12).random((5, 8))
    np.testing.assert_array_equal(whole[12:17], part)


def test_streams_are_uniform_and_distinct():
    streams = RunStreams.for_runs(seed=1, runs=200)
    values = streams.random((200, 500))
    assert values.min() >= 0.0 and values.max() < 1.0
    assert abs(values.mean() - 0.5) < 0.005
    assert abs(values.var() - 1 / 12) < 0.002
    # Neighbouring runs are uncorrelated.
    assert abs(np.corrcoef(values[0], values[1])[0, 1]) < 0.15
    assert len(np.unique(run_keys(1, 0, 10_000))) == 10_000
    normal = RunStreams.for_runs(seed=2, runs=100).normal((100, 400))
    assert abs(normal.mean()) < 0.02 and abs(normal.std() - 1.0) < 0.02


def test_the_leading_axis_must_be_the_runs():
    streams = RunStreams.for_runs(seed=1, runs=3)
    with pytest.raises(ValueError, match="leading axis must be the 3 runs"):
        streams.random((4, 2))
    with pytest.raises(ValueError, match="1-D uint64"):
        RunStreams(np.arange(3))


def test_the_velocity_update_takes_run_streams():
    x = np.random.default_rng(0).uniform(0, 5, (6, 4, 3))
    a = next_velocity(AlgorithmName.PSO, np.zeros_like(x), x, x + 1, x.mean(axis=1), SIMULATION_PRESET, RunStreams.for_runs(3, 6))
    b = next_velocity(
        AlgorithmName.PSO, np.zeros_like(x[:2]), x[:2], x[:2] + 1, x[:2].mean(axis=1), SIMULATION_PRESET, RunStreams.for_runs(3, 2)
    )
    np.testing.assert_array_equal(a[:2], b)
