"""Property tests of the force fields."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gcs.swarm import AlgorithmName, SwarmParams, force_field, next_velocity

positions = st.integers(2, 8).flatmap(
    lambda n: arrays(np.float64, (n, 3), elements=st.floats(-5, 5, allow_nan=False, allow_infinity=False))
)


@settings(max_examples=200, deadline=None)
@given(positions, st.floats(0.5, 3.0), st.floats(0.0, 0.3), st.floats(1e-4, 0.1))
def test_grav_field_is_finite_for_all_inputs(x, p, contact_m, min_gap_m):
    params = SwarmParams(safety_distance_m=0.4, p=p, contact_distance_m=contact_m, grav_min_gap_m=min_gap_m)
    field = force_field(AlgorithmName.FFPSO_GRAV, x, params)
    assert np.all(np.isfinite(field))


@settings(max_examples=100, deadline=None)
@given(positions)
def test_pair_fields_are_antisymmetric(x):
    params = SwarmParams(safety_distance_m=0.4)
    for algorithm in (AlgorithmName.FFPSO_LIN, AlgorithmName.FFPSO_GRAV):
        field = force_field(algorithm, x[:2], params)
        np.testing.assert_allclose(field[0], -field[1], rtol=1e-9, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(positions, st.sampled_from(list(AlgorithmName)), st.integers(0, 2**32 - 1))
def test_output_is_finite_and_speed_limited(x, algorithm, seed):
    params = SwarmParams(speed_limit_mps=1.0)
    v = next_velocity(algorithm, np.zeros_like(x), x, x, x.mean(axis=0), params, np.random.default_rng(seed))
    assert np.all(np.isfinite(v))
    assert np.all(np.linalg.norm(v, axis=-1) <= 1.0 + 1e-9)
