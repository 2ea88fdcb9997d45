"""PSO-CA: agents within the safety distance suspend PSO and move apart until out of it."""

import numpy as np

from gcs.swarm import (
    AlgorithmName,
    SwarmParams,
    collision_avoidance,
    integrate_position,
    next_velocity,
)

PARAMS = SwarmParams(safety_distance_m=0.4, avoidance_speed_mps=0.5, speed_limit_mps=1.0)


def test_close_pair_moves_directly_apart_at_avoidance_speed():
    x = np.array([[0.0, 0.0, 1.0], [0.3, 0.0, 1.0], [5.0, 5.0, 1.0]])
    avoiding, v = collision_avoidance(x, PARAMS)
    assert avoiding.tolist() == [True, True, False]
    np.testing.assert_allclose(v[0], [-0.5, 0, 0])
    np.testing.assert_allclose(v[1], [0.5, 0, 0])
    np.testing.assert_allclose(v[2], 0.0)


def test_pso_update_is_suspended_while_avoiding_and_resumes_after():
    x = np.array([[0.0, 0.0, 1.0], [0.3, 0.0, 1.0]])
    global_best = np.array([10.0, 0.0, 1.0])  # PSO would pull both towards +x
    rng = np.random.default_rng(0)
    v = np.zeros_like(x)
    ticks_avoiding = 0
    for _ in range(20):
        avoiding, _ = collision_avoidance(x, PARAMS)
        v = next_velocity(AlgorithmName.PSO_CA, v, x, x, global_best, PARAMS, rng)
        if avoiding.any():
            ticks_avoiding += 1
            assert v[0, 0] < 0 < v[1, 0]  # straight apart, not towards the goal
        else:
            break
        x = integrate_position(x, v, 0.1)
    assert ticks_avoiding >= 1
    assert np.linalg.norm(x[0] - x[1]) >= 0.4
    v = next_velocity(AlgorithmName.PSO_CA, v, x, x, global_best, PARAMS, rng)
    assert np.all(v[:, 0] > 0)  # PSO again: both head for the global best


def test_symmetric_neighbours_fall_back_to_the_nearest():
    # Agent 0 exactly between two neighbours: the sum of unit vectors cancels.
    x = np.array([[0.0, 0.0, 1.0], [-0.2, 0.0, 1.0], [0.2, 0.0, 1.0]])
    avoiding, v = collision_avoidance(x, PARAMS)
    assert avoiding.all()
    assert np.linalg.norm(v[0]) == np.float64(0.5)
    assert np.all(np.isfinite(v))


def test_coincident_agents_separate():
    x = np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 1.0]])
    _, v = collision_avoidance(x, PARAMS)
    np.testing.assert_allclose(v[0], -v[1])
    assert np.linalg.norm(v[0]) > 0
