"""Each update equation of the paper against hand-computed values."""

import numpy as np
import pytest

from gcs.swarm import (
    SIMULATION_PRESET,
    AlgorithmName,
    NegativeDistance,
    SwarmParams,
    clip_speed,
    force_field,
    integrate_position,
    next_velocity,
    pso_velocity,
)
from gcs.swarm.fields import close_pairs, grav_field, grav_field_magnitude, linear_field


def test_equation_1_pso_velocity_by_hand():
    params = SwarmParams(omega=0.5, theta1=2.0, theta2=3.0)
    v = np.array([[1.0, 0.0, -1.0]])
    x = np.array([[0.0, 0.0, 0.0]])
    p = np.array([[1.0, 2.0, 3.0]])
    g = np.array([2.0, 0.0, -2.0])
    r1 = np.array([[0.5, 0.25, 1.0]])
    r2 = np.array([[0.1, 0.2, 0.3]])
    # 0.5*v + 2*r1*(p-x) + 3*r2*(g-x)
    expected = np.array([[0.5 + 1.0 + 0.6, 0.0 + 1.0 + 0.0, -0.5 + 6.0 - 1.8]])
    np.testing.assert_allclose(pso_velocity(v, x, p, g, r1, r2, params), expected)


def test_equation_2_position_update():
    x = np.array([[1.0, 2.0, 3.0]])
    v = np.array([[0.5, -1.0, 2.0]])
    np.testing.assert_allclose(integrate_position(x, v, 0.1), [[1.05, 1.9, 3.2]])


def test_equation_5_linear_field_by_hand():
    # Two agents 0.1 m apart on x, S = 0.4: strength 0.3, pointing apart.
    x = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    np.testing.assert_allclose(linear_field(x, 0.4), [[-0.3, 0, 0], [0.3, 0, 0]], atol=1e-12)


def test_equation_5_linear_field_zero_beyond_safety_distance():
    x = np.array([[0.0, 0.0, 0.0], [0.0, 0.41, 0.0]])
    np.testing.assert_allclose(linear_field(x, 0.4), np.zeros((2, 3)))


def test_equation_4_field_sums_over_neighbours():
    # Agent 0 between two neighbours at 0.1 (left) and 0.3 (right) on x.
    x = np.array([[0.0, 0.0, 0.0], [-0.1, 0.0, 0.0], [0.3, 0.0, 0.0]])
    field = linear_field(x, 0.4)
    np.testing.assert_allclose(field[0], [0.3 - 0.1, 0.0, 0.0], atol=1e-12)


def test_equation_6_unit_vector_points_from_k_to_i():
    x = np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 0.0]])
    pairs = close_pairs(x, 10.0)
    by_pair = {
        (int(i), int(k)): (unit, distance)
        for i, k, unit, distance in zip(pairs.first, pairs.second, pairs.unit, pairs.distance_m, strict=True)
    }
    np.testing.assert_allclose(by_pair[0, 1][0], [0.6, 0.8, 0.0])
    np.testing.assert_allclose(by_pair[1, 0][0], [-0.6, -0.8, 0.0])
    assert by_pair[0, 1][1] == pytest.approx(5.0)


def test_equation_7_grav_field_by_hand():
    # d = 0.25 m, D = 0, p = 1.5: strength 0.25**-1.5 = 8.
    x = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.25]])
    field = grav_field(x, 0.4, 1.5, 0.0, 0.01)
    np.testing.assert_allclose(field, [[0, 0, -8.0], [0, 0, 8.0]])


def test_equation_7_contact_distance_shifts_the_field():
    # D = 0.1: gap 0.25 - 0.1 = 0.15, p = 2 -> 1 / 0.0225.
    strength = grav_field_magnitude(np.array([0.25]), 0.4, 2.0, 0.1, 0.01)
    assert strength[0] == pytest.approx(1 / 0.0225)


def test_equation_7_is_capped_and_points_apart_at_and_inside_contact():
    distances = np.array([0.0, 0.05, 0.1, 0.1005])
    strength = grav_field_magnitude(distances, 0.4, 1.5, 0.1, 0.01)
    assert np.all(np.isfinite(strength))
    np.testing.assert_allclose(strength[:3], 0.01**-1.5)
    x = np.array([[0.0, 0.0, 1.0], [0.05, 0.0, 1.0]])  # inside contact distance 0.1
    field = grav_field(x, 0.4, 1.5, 0.1, 0.01)
    assert field[0, 0] < 0 < field[1, 0]


def test_coincident_agents_are_pushed_apart_without_nan():
    x = np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 1.0]])
    for field in (linear_field(x, 0.4), grav_field(x, 0.4, 1.5, 0.0, 0.01)):
        assert np.all(np.isfinite(field))
        np.testing.assert_allclose(field[0], -field[1])
        assert np.linalg.norm(field[0]) > 0


def test_equation_8_fitness_is_negative_distance():
    fitness = NegativeDistance(np.array([3.0, 5.0, 2.5])).evaluate(np.array([[3.0, 1.0, 5.5], [3.0, 5.0, 2.5]]))
    np.testing.assert_allclose(fitness, [-5.0, 0.0])


def test_equation_8_broadcasts_one_goal_per_run():
    goals = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    positions = np.zeros((2, 3, 3))
    np.testing.assert_allclose(NegativeDistance(goals).evaluate(positions), [[0, 0, 0], [-1, -1, -1]])


def test_equation_3_adds_theta3_times_field_to_pso():
    params = SwarmParams(omega=1.0, theta1=0.0, theta2=0.0, theta3=2.0, safety_distance_m=0.4, speed_limit_mps=100.0)
    x = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]])
    v = np.array([[0.1, 0.0, 0.0], [0.0, 0.0, 0.0]])
    out = next_velocity(AlgorithmName.FFPSO_LIN, v, x, x, np.zeros(3), params, np.random.default_rng(0))
    np.testing.assert_allclose(out, [[0.1 - 0.6, 0, 0], [0.6, 0, 0]], atol=1e-12)


def test_pso_has_no_field():
    params = SwarmParams(omega=1.0, theta1=0.0, theta2=0.0, speed_limit_mps=100.0)
    x = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]])
    v = np.array([[0.2, 0.0, 0.0], [0.0, 0.3, 0.0]])
    np.testing.assert_allclose(next_velocity(AlgorithmName.PSO, v, x, x, np.zeros(3), params, np.random.default_rng(0)), v)


def test_r1_r2_are_per_agent_per_component_and_seeded():
    params = SIMULATION_PRESET.with_changes(speed_limit_mps=1e6)
    x = np.zeros((4, 3))
    p = np.ones((4, 3))
    a = next_velocity(AlgorithmName.PSO, np.zeros((4, 3)), x, p, np.zeros(3), params, np.random.default_rng(7))
    b = next_velocity(AlgorithmName.PSO, np.zeros((4, 3)), x, p, np.zeros(3), params, np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)
    assert len(np.unique(a)) == a.size  # every agent and component drew its own r1


def test_speed_limit_clips_norm_and_keeps_direction():
    v = np.array([[3.0, 4.0, 0.0], [0.1, 0.0, 0.0]])
    out = clip_speed(v, 1.0)
    np.testing.assert_allclose(out, [[0.6, 0.8, 0.0], [0.1, 0.0, 0.0]])


def test_batch_and_single_swarm_agree():
    x = np.random.default_rng(1).uniform(0, 1, (2, 5, 3))
    for algorithm in (AlgorithmName.FFPSO_LIN, AlgorithmName.FFPSO_GRAV):
        batch = force_field(algorithm, x, SIMULATION_PRESET)
        for run in range(2):
            np.testing.assert_allclose(batch[run], force_field(algorithm, x[run], SIMULATION_PRESET))
    r1, r2 = np.random.default_rng(3).random((2, 2, 5, 3))
    g = x.mean(axis=1)
    batch = pso_velocity(x, x, x[:, ::-1], g, r1, r2, SIMULATION_PRESET)
    for run in range(2):
        single = pso_velocity(x[run], x[run], x[run, ::-1], g[run], r1[run], r2[run], SIMULATION_PRESET)
        np.testing.assert_allclose(batch[run], single)


@pytest.mark.parametrize("count", [300, 1200])
def test_neighbour_search_gives_the_all_pairs_fields(count):
    x = np.random.default_rng(count).uniform(0, 6, (count, 3))
    x[1] = x[0]  # a coincident pair too
    for field in (
        lambda search: linear_field(x, 0.4, neighbour_search=search),
        lambda search: grav_field(x, 0.4, 1.5, 0.0, 0.01, neighbour_search=search),
    ):
        np.testing.assert_allclose(field(True), field(False), rtol=1e-12, atol=1e-12)
