"""The batched engine: determinism, masking of finished runs, crash counting."""

import numpy as np
import pytest

from gcs.experiments.batch import _count_contacts, run_batch
from gcs.experiments.protocol import StudyProtocol
from gcs.swarm.params import AlgorithmName
from sim.swept import closest_approach_m

PROTOCOL = StudyProtocol()


def test_same_seed_same_results_and_different_seed_differs():
    a = run_batch(PROTOCOL, AlgorithmName.FFPSO_GRAV, 4, 20, seed=5)
    b = run_batch(PROTOCOL, AlgorithmName.FFPSO_GRAV, 4, 20, seed=5)
    c = run_batch(PROTOCOL, AlgorithmName.FFPSO_GRAV, 4, 20, seed=6)
    np.testing.assert_array_equal(a.steps_to_goal, b.steps_to_goal)
    np.testing.assert_array_equal(a.crashes, b.crashes)
    assert not np.array_equal(a.steps_to_goal, c.steps_to_goal)


def test_finished_runs_stop_and_record_their_steps():
    result = run_batch(PROTOCOL, AlgorithmName.FFPSO_LIN, 6, 30, seed=2)
    found = result.found_all
    assert found.mean() > 0.9
    # A finished run stopped at the step it found the last goal; the others ran to the limit.
    np.testing.assert_array_equal(result.steps_run[found], result.steps_to_goal[found, -1])
    assert np.all(result.steps_run[~found] == PROTOCOL.max_steps)
    assert np.all(result.steps_to_goal[found, 0] <= result.steps_to_goal[found, 1])


def test_unfinished_runs_keep_partial_progress():
    short = PROTOCOL.with_changes(max_steps=40)
    result = run_batch(short, AlgorithmName.PSO, 3, 20, seed=1)
    assert np.all(result.steps_run[~result.found_all] == 40)
    assert np.all(result.steps_to_goal < 40)


def test_pso_crashes_and_the_safe_algorithms_do_not():
    pso = run_batch(PROTOCOL, AlgorithmName.PSO, 5, 40, seed=3)
    grav = run_batch(PROTOCOL, AlgorithmName.FFPSO_GRAV, 5, 40, seed=3)
    ca = run_batch(PROTOCOL, AlgorithmName.PSO_CA, 5, 40, seed=3)
    assert pso.crashes.mean() > 5
    assert grav.crashes.sum() == 0 and ca.crashes.sum() == 0
    assert grav.min_separation_m.min() > 2 * PROTOCOL.collision_radius_m


def test_first_order_model_runs_through_the_same_engine():
    protocol = PROTOCOL.with_changes(vehicle_model="first_order")
    result = run_batch(protocol, AlgorithmName.FFPSO_GRAV, 5, 10, seed=4)
    assert result.found_all.mean() > 0.5


def test_closest_approach_catches_a_pass_through():
    # Two agents swap places within one step: the end distances are large, the pass is not.
    start = np.array([[-0.3, 0.0, 0.0]])
    end = np.array([[0.3, 0.01, 0.0]])
    assert closest_approach_m(start, end)[0] == pytest.approx(0.005, abs=1e-6)
    # Moving apart: the closest point is the start.
    assert closest_approach_m(np.array([[0.2, 0, 0]]), np.array([[0.5, 0, 0]]))[0] == pytest.approx(0.2)


def test_a_contact_counts_once_per_onset():
    agents, contact_m = 2, 0.1
    crashes = np.zeros(1, dtype=np.int64)
    separation = np.full(1, 1.0)
    first, second = np.array([0, 1]), np.array([1, 0])
    active = np.array([0])
    keys = np.empty(0, dtype=np.int64)
    apart = np.array([[[0.0, 0, 0], [0.5, 0, 0]]])
    touching = np.array([[[0.0, 0, 0], [0.05, 0, 0]]])
    keys = _count_contacts(first, second, apart, touching, active, agents, contact_m, keys, crashes, separation)
    assert crashes[0] == 1
    keys = _count_contacts(first, second, touching, touching, active, agents, contact_m, keys, crashes, separation)
    assert crashes[0] == 1  # still touching: not a new crash
    keys = _count_contacts(first, second, touching, apart, active, agents, contact_m, keys, crashes, separation)
    keys = _count_contacts(first, second, apart, touching, active, agents, contact_m, keys, crashes, separation)
    assert crashes[0] == 2
    assert separation[0] == pytest.approx(0.05)


def test_run_k_is_the_same_whether_10_or_500_runs_are_batched():
    small = run_batch(PROTOCOL, AlgorithmName.FFPSO_LIN, 3, 10, seed=21)
    large = run_batch(PROTOCOL, AlgorithmName.FFPSO_LIN, 3, 500, seed=21)
    np.testing.assert_array_equal(small.steps_to_goal, large.steps_to_goal[:10])
    np.testing.assert_array_equal(small.crashes, large.crashes[:10])
    np.testing.assert_array_equal(small.min_separation_m, large.min_separation_m[:10])


def test_one_run_at_a_time_reproduces_the_batch():
    batch = run_batch(PROTOCOL, AlgorithmName.PSO, 4, 12, seed=8)
    for k in (0, 5, 11):
        alone = run_batch(PROTOCOL, AlgorithmName.PSO, 4, 1, seed=8, first_run=k)
        np.testing.assert_array_equal(alone.steps_to_goal[0], batch.steps_to_goal[k])
        assert alone.crashes[0] == batch.crashes[k]


def test_pairs_touching_at_the_start_are_not_crashes():
    from gcs.experiments.batch import _initial_contacts

    position = np.array([[[1.0, 1.0, 1.0], [1.01, 1.0, 1.0], [5.0, 5.0, 2.0]], [[1.0, 1.0, 1.0], [3.0, 1.0, 1.0], [3.0, 1.0, 1.02]]])
    keys = _initial_contacts(position, contact_m=0.03)
    # Run 0: agents 0-1; run 1: agents 1-2, keyed as in _count_contacts.
    assert keys.tolist() == [(0 * 3 + 0) * 3 + 1, (1 * 3 + 1) * 3 + 2]
    crashes = np.zeros(2, dtype=np.int64)
    separation = np.full(2, 1.0)
    first, second = np.array([0, 4]), np.array([1, 5])
    _count_contacts(first, second, position, position, np.arange(2), 3, 0.03, keys, crashes, separation)
    assert crashes.tolist() == [0, 0]


def test_bad_batch_arguments_are_named():
    with pytest.raises(ValueError, match="swarm_size"):
        run_batch(PROTOCOL, AlgorithmName.PSO, 0, 5, seed=1)
    with pytest.raises(ValueError, match="runs"):
        run_batch(PROTOCOL, AlgorithmName.PSO, 3, 0, seed=1)


def test_safe_algorithms_do_not_crash_near_the_walls_and_are_not_pinned():
    from gcs.experiments.protocol import GOAL_SETS

    protocol = PROTOCOL.with_changes(goals_m=GOAL_SETS["corners"])
    for algorithm in (AlgorithmName.PSO_CA, AlgorithmName.FFPSO_GRAV):
        result = run_batch(protocol, algorithm, 5, 40, seed=12)
        assert result.crashes.sum() == 0
        assert result.found_all.mean() > 0.9


def test_crashes_at_walls_are_counted_apart():
    crashes = np.zeros(1, dtype=np.int64)
    at_walls = np.zeros(1, dtype=np.int64)
    separation = np.full(1, 1.0)
    low, high = np.zeros(3), np.full(3, 10.0)
    first, second = np.array([0, 2]), np.array([1, 3])
    apart = np.array([[[5.0, 5, 5], [5.5, 5, 5], [0.0, 2, 2], [0.5, 2, 2]]])
    touching = np.array([[[5.0, 5, 5], [5.05, 5, 5], [0.0, 2, 2], [0.05, 2, 2]]])
    keys = np.empty(0, dtype=np.int64)
    _count_contacts(first, second, apart, touching, np.array([0]), 4, 0.1, keys, crashes, separation, walls=(low, high, at_walls))
    assert crashes[0] == 2 and at_walls[0] == 1


def test_the_old_memory_rule_is_kept_for_comparison():
    from gcs.experiments.protocol import GOAL_SETS

    protocol = PROTOCOL.with_changes(goals_m=GOAL_SETS["near-walls"])
    new = run_batch(protocol, AlgorithmName.PSO, 4, 30, seed=3)
    old = run_batch(protocol.with_changes(walls="command"), AlgorithmName.PSO, 4, 30, seed=3)
    assert not np.array_equal(new.steps_to_goal, old.steps_to_goal)
    assert new.wall_crashes is not None and np.all(new.wall_crashes <= new.crashes)


def test_a_mixed_batch_gives_each_algorithm_the_results_it_gets_alone():
    from gcs.experiments.batch import BatchPart, run_mixed_batch

    parts = [BatchPart(algorithm, 6, seed=40 + index) for index, algorithm in enumerate(AlgorithmName)]
    short = PROTOCOL.with_changes(max_steps=300)
    mixed = run_mixed_batch(short, 4, parts)
    for part, result in zip(parts, mixed, strict=True):
        alone = run_batch(short, part.algorithm, 4, part.runs, part.seed)
        assert result.algorithm is part.algorithm
        for name in ("steps_to_goal", "crashes", "min_separation_m", "steps_run", "wall_crashes"):
            np.testing.assert_array_equal(getattr(result, name), getattr(alone, name), err_msg=f"{part.algorithm.value}: {name}")
    assert mixed[0].crashes.sum() > 0, "PSO crashes here, so the crash counts are compared on real onsets"


def test_a_swarm_all_on_one_face_of_the_box_is_stranded():
    from gcs.experiments.batch import swarm_on_one_face

    low, high = np.full(3, 0.015), np.array([9.985, 9.985, 4.985])
    ceiling = np.array([[[2.9, 5.0, 4.985], [3.1, 5.1, 4.985], [3.0, 4.9, 4.985]]])
    corner_and_floor = np.array([[[0.015, 5.0, 0.015], [3.0, 0.015, 0.015], [3.0, 5.0, 0.015]]])
    two_walls = np.array([[[0.015, 5.0, 2.0], [3.0, 0.015, 2.0], [3.0, 5.0, 4.985]]])
    inside = ceiling - np.array([0.0, 0.0, 1e-6])
    positions = np.concatenate([ceiling, corner_and_floor, two_walls, inside])
    assert swarm_on_one_face(positions, low, high).tolist() == [True, True, False, False]


def test_a_swarm_stranded_on_the_ceiling_under_the_stop_rule_is_freed_by_the_reflecting_rule():
    """Run 372 of the default study's FFPSO-LIN N = 5 cell: on the ceiling above goal 1 for 900 steps under ``stop``."""
    from gcs.experiments.protocol import WallRule
    from gcs.experiments.study import cell_seed

    seed = cell_seed(1, AlgorithmName.FFPSO_LIN, 5)
    stopped = run_batch(PROTOCOL.with_changes(walls=WallRule.STOP), AlgorithmName.FFPSO_LIN, 5, 1, seed, first_run=372)
    reflected = run_batch(PROTOCOL, AlgorithmName.FFPSO_LIN, 5, 1, seed, first_run=372)
    assert stopped.stranded is not None and stopped.stranded[0] and not stopped.found_all[0]
    assert stopped.crashes[0] >= 5 and stopped.crashes[0] == stopped.wall_crashes[0]
    assert reflected.stranded is not None and not reflected.stranded[0] and reflected.found_all[0]
