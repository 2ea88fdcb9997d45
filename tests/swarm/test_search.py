"""Bests, goal sequence and goal detection."""

import numpy as np

from gcs.swarm import (
    SIMULATION_PRESET,
    AlgorithmName,
    Bests,
    SwarmSearch,
    goal_found,
    update_bests,
)


def test_personal_and_global_bests_keep_the_maximum():
    x0 = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    bests = update_bests(Bests.empty(x0), np.array([-3.0, -1.0]), x0)
    x1 = np.array([[0.5, 0, 0], [2.0, 0, 0]])
    bests = update_bests(bests, np.array([-2.0, -4.0]), x1)
    np.testing.assert_allclose(bests.personal_fitness, [-2.0, -1.0])
    np.testing.assert_allclose(bests.personal_position_m, [[0.5, 0, 0], [1.0, 0, 0]])
    assert bests.global_fitness == -1.0
    np.testing.assert_allclose(bests.global_position_m, [1.0, 0, 0])


def test_invalid_agents_keep_their_bests():
    x = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    bests = update_bests(Bests.empty(x), np.array([-1.0, 0.0]), x, valid=np.array([True, False]))
    assert bests.personal_fitness[1] == -np.inf
    assert bests.global_fitness == -1.0


def test_goal_found_within_detection_radius_only():
    x = np.array([[3.0, 5.0, 2.7], [0.0, 0.0, 0.0]])
    assert goal_found(x, np.array([3.0, 5.0, 2.5]), 0.25)
    assert not goal_found(x, np.array([3.0, 5.0, 2.5]), 0.1)
    assert not goal_found(x, np.array([3.0, 5.0, 2.5]), 0.25, valid=np.array([False, True]))


def test_new_goal_resets_bests_and_records_the_step():
    goals = np.array([[1.0, 0.0, 0.0], [5.0, 0.0, 0.0]])
    search = SwarmSearch(AlgorithmName.PSO, SIMULATION_PRESET, goals, 0.25, np.random.default_rng(0))
    far = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    search.observe(0, far)
    assert search.goal_index == 0
    at_goal = np.array([[1.0, 0.1, 0.0], [0.0, 1.0, 0.0]])
    observation = search.observe(7, at_goal)
    assert observation.found_goal_index == 0
    assert search.found_steps() == [7]
    assert observation.goal_index == 1
    # Bests were rebuilt for goal 2: the fitness is the distance to (5, 0, 0).
    np.testing.assert_allclose(observation.fitness, -np.linalg.norm(at_goal - goals[1], axis=1))
    np.testing.assert_allclose(observation.bests.global_position_m, at_goal[0])
    observation = search.observe(8, np.array([[5.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))
    assert search.finished and search.found_steps() == [7, 8]


def test_search_converges_on_a_point_mass_swarm():
    rng = np.random.default_rng(2)
    x = rng.uniform(0, 10, (5, 3))
    v = np.zeros_like(x)
    goals = np.array([[3.0, 5.0, 2.5], [7.0, 5.0, 2.5]])
    search = SwarmSearch(AlgorithmName.FFPSO_GRAV, SIMULATION_PRESET, goals, 0.25, rng)
    for step in range(1200):
        search.observe(step, x)
        if search.finished:
            break
        v = search.desired_velocity(x, v)
        x = x + v * 0.1
    assert search.finished


def test_batch_of_runs_tracks_goals_per_run():
    goals = np.array([[1.0, 0.0, 0.0], [5.0, 0.0, 0.0]])
    search = SwarmSearch(AlgorithmName.PSO, SIMULATION_PRESET, goals, 0.25, np.random.default_rng(0), batch_shape=(3,))
    x = np.zeros((3, 2, 3))
    x[1, 0] = [1.0, 0.0, 0.0]  # run 1 is at goal 1
    observation = search.observe(4, x)
    assert observation.found.tolist() == [False, True, False]
    assert search.goal_index.tolist() == [0, 1, 0]
    assert search.found_at_step.tolist() == [[-1, -1], [4, -1], [-1, -1]]
    # Run 1's fitness is now for goal 2, the others' still for goal 1.
    np.testing.assert_allclose(observation.fitness[1], [-4.0, -5.0])
    np.testing.assert_allclose(observation.fitness[0], [-1.0, -1.0])
    search.select(np.array([True, True, False]))
    assert search.goal_index.tolist() == [0, 1]
    assert search.bests.personal_fitness.shape == (2, 2)


def test_a_reset_starts_the_runs_that_found_a_goal_as_new_and_keeps_the_others():
    from gcs.swarm.bests import Bests
    from gcs.swarm.search import _reset_where

    rng = np.random.default_rng(0)
    for shape, runs in (((5, 3), np.array(True)), ((4, 5, 3), np.array([True, False, True, False]))):
        x, y = rng.uniform(0, 1, shape), rng.uniform(0, 1, shape)
        old = Bests(rng.uniform(size=shape[:-1]), y, rng.uniform(size=shape[:-2]), rng.uniform(size=(*shape[:-2], 3)))
        fresh, new = Bests.empty(x), _reset_where(old, runs, x)
        for name, mask in (
            ("personal_fitness", runs[..., None]),
            ("personal_position_m", runs[..., None, None]),
            ("global_fitness", runs),
            ("global_position_m", runs[..., None]),
        ):
            expected = np.where(mask, getattr(fresh, name), getattr(old, name))
            np.testing.assert_array_equal(getattr(new, name), expected, err_msg=name)
