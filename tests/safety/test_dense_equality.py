"""The candidate-pair supervisor gives the very setpoints, commands, events and
state of the dense ``(N, N)`` reference, on many random swarms.

The reference predates the separation guard, so these tests run the
supervisor with ``separation_guard=False``; the guard has its own tests
(``test_guard*.py``), including one that its result does not depend on the
pair search."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from gcs.safety import Supervisor, downdraft, pairs
from gcs.safety.downdraft import DowndraftFilter, PairConstraints

from . import dense_reference
from .equality import assert_same_decision, fly_both, random_case
from .test_properties import run, swarms


@pytest.fixture(params=["chosen", "neighbour search", "all pairs"])
def pair_search(request, monkeypatch):
    """Run with the search chosen by size, the neighbour search always, or all pairs always."""
    if request.param == "neighbour search":
        monkeypatch.setattr(pairs, "NEIGHBOUR_SEARCH_MIN_VEHICLES", 0)
    elif request.param == "all pairs":
        monkeypatch.setattr(pairs, "NEIGHBOUR_SEARCH_MIN_VEHICLES", 10**9)
    return request.param


@pytest.fixture
def solver_spy(monkeypatch):
    """Counts the fix-up rounds that added constraints and the ticks where the last resort stopped a vehicle."""
    seen = {"constraint_rounds": 0, "multi_round_ticks": 0, "last_resort_ticks": 0}
    original_apply = DowndraftFilter.apply
    original_add = PairConstraints.add_preserving
    original_stop = DowndraftFilter._stop_remaining
    rounds = []

    def apply(self, *args, **kwargs):
        rounds.clear()
        result = original_apply(self, *args, **kwargs)
        seen["multi_round_ticks"] += len(rounds) >= 2
        return result

    def add_preserving(self, geometry, *args, **kwargs):
        if geometry.row.size:
            rounds.append(geometry.row.size)
            seen["constraint_rounds"] += 1
        return original_add(self, geometry, *args, **kwargs)

    def stop_remaining(self, v, *args, **kwargs):
        result = original_stop(self, v, *args, **kwargs)
        seen["last_resort_ticks"] += bool(np.any(result != v))
        return result

    monkeypatch.setattr(DowndraftFilter, "apply", apply)
    monkeypatch.setattr(PairConstraints, "add_preserving", add_preserving)
    monkeypatch.setattr(DowndraftFilter, "_stop_remaining", stop_remaining)
    return seen


@pytest.mark.parametrize("seed", range(12))
def test_random_swarms_match_the_dense_reference(seed, pair_search):
    rng = np.random.default_rng([seed, 1])
    count = int(rng.integers(2, 40))
    case = random_case(rng, count, crowding=float(rng.choice([0.3, 1.0, 4.0])))
    fly_both(case, rng, ticks=4)


def test_crowded_swarms_match_and_run_every_fixup_path(solver_spy, pair_search):
    """Dense stacks where the constraint rounds and the last-resort stop both run."""
    for seed in range(10):
        rng = np.random.default_rng([seed, 2])
        case = random_case(rng, int(rng.integers(15, 45)), crowding=float(rng.choice([20.0, 60.0])))
        fly_both(case, rng, ticks=3, desired_scale_mps=4.0)
    assert solver_spy["constraint_rounds"] > 0
    assert solver_spy["multi_round_ticks"] > 0
    assert solver_spy["last_resort_ticks"] > 0


def test_a_larger_swarm_matches_with_the_neighbour_search():
    assert pairs.NEIGHBOUR_SEARCH_MIN_VEHICLES <= 300
    for seed, crowding in ((0, 1.0), (1, 8.0)):
        rng = np.random.default_rng([seed, 3])
        fly_both(random_case(rng, 300, crowding=crowding), rng, ticks=2)


def test_sparse_swarms_keep_the_exact_closest_approach():
    """No pair within any rule's reach: the closest approach still equals the all-pairs one."""
    for seed in range(6):
        rng = np.random.default_rng([seed, 4])
        case = random_case(rng, int(rng.integers(2, 12)), crowding=0.02)
        fly_both(case, rng, ticks=3, desired_scale_mps=0.5)


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(swarms(min_count=1, max_count=10))
def test_any_small_swarm_matches_the_dense_reference(swarm):
    supervisor, positions, velocities, desired, previous, airborne = swarm
    unguarded = Supervisor(supervisor.safety, supervisor.arena, supervisor.period_s, supervisor.separation_m, separation_guard=False)
    dense = dense_reference.Supervisor(supervisor.safety, supervisor.arena, supervisor.period_s, supervisor.separation_m)
    sparse_decision = run(unguarded, positions, velocities, desired, previous, airborne)
    dense_decision = run(dense, positions, velocities, desired, previous, airborne)
    assert_same_decision(sparse_decision, dense_decision)


@pytest.mark.parametrize("obstacle_speed_mps", [0.3, 3.0])
def test_reach_pairs_hold_every_pair_any_bounded_setpoint_can_put_in_violation(obstacle_speed_mps):
    """Brute force over all pairs: whatever the setpoints within the speed bound, no entering pair is missing.

    Slow obstacles: the reach pairs come from the near pairs; fast ones: from the search around their predictions.
    """
    rng = np.random.default_rng(5)
    column = downdraft.Column(0.4, 1.2)
    period_s = 0.25
    checked = 0
    for _ in range(30):
        count = 60
        positions = rng.random((count, 3)) * np.array([3.0, 3.0, 2.0])
        steered = rng.random(count) < 0.7
        obstacle_v = rng.normal(0.0, obstacle_speed_mps, (count, 3))
        filt = DowndraftFilter(column, period_s=period_s, escape_speed_mps=0.5, max_speed_mps=1.5)
        v = rng.normal(0.0, 1.0, (count, 3))
        near = pairs.pairs_within(positions, filt.near_radius_m(v, positions, obstacle_v, steered))
        reach = filt.reach_pairs(v, positions, obstacle_v, steered, near)
        listed = set(reach.keys.tolist())
        bound = max(1.5, float(np.linalg.norm(v[steered], axis=1).max()))
        for _ in range(5):  # setpoints anywhere within the bound, many right at it
            direction = rng.normal(size=(count, 3))
            length = bound * np.minimum(rng.random((count, 1)) * 2.0, 1.0)
            trial = direction / np.linalg.norm(direction, axis=1, keepdims=True) * length
            predicted = positions + np.where(steered[:, None], trial, obstacle_v) * period_s
            everything = dense_reference.downdraft.violations_of(predicted, column)
            first, second = np.nonzero(np.triu(everything, k=1) & (steered[:, None] | steered[None, :]))
            keys = (first * count + second).tolist()
            checked += len(keys)
            assert set(keys) <= listed
    assert checked > 100


def test_constraint_solver_matches_the_dense_one_including_exact_ties():
    """Normals and bounds from small sets make equal slacks common: the first partner wins, as in the dense solver."""
    rng = np.random.default_rng(6)
    angles = np.arange(8) * np.pi / 4.0
    directions = np.column_stack([np.cos(angles), np.sin(angles)])
    ties = 0
    for _ in range(200):
        count = 6
        chosen = rng.random((count, count)) < 0.5
        np.fill_diagonal(chosen, False)
        row, other = np.nonzero(chosen)
        normal = directions[rng.integers(0, 8, row.size)]
        half_plane = rng.random(row.size) < 0.8
        bound = rng.choice([0.0, -0.25, -0.5], row.size)
        z_low = np.where(rng.random(row.size) < 0.3, rng.choice([0.0, -0.5], row.size), -np.inf)
        z_high = np.where(rng.random(row.size) < 0.3, rng.choice([0.0, 0.5], row.size), np.inf)
        dense = dense_reference.downdraft.PairConstraints(np.zeros((count, count, 2)))
        dense.normals[row, other] = normal
        dense.half_plane[row, other] = half_plane
        dense.bound_mps[row, other] = bound
        dense.z_low_mps[row, other] = z_low
        dense.z_high_mps[row, other] = z_high
        sparse = PairConstraints(count)
        shuffled = rng.permutation(row.size)  # the store sorts its entries itself
        sparse.add(
            row[shuffled], other[shuffled], normal[shuffled], half_plane[shuffled], bound[shuffled], z_low[shuffled], z_high[shuffled]
        )
        v = rng.choice([-1.0, 0.0, 1.0], (count, 3))
        low, high = -np.full((count, 3), 2.0), np.full((count, 3), rng.choice([0.5, 2.0]))
        slack = dense.slack(v)
        row_minimum = slack.min(axis=1, keepdims=True)
        ties += int(np.sum((np.sum(slack == row_minimum, axis=1) > 1) & (row_minimum[:, 0] < 0.0)))
        for iterations in (0, 1, 3):
            np.testing.assert_array_equal(sparse.enforce(v, low, high, iterations), dense.enforce(v, low, high, iterations))
    assert ties > 10
