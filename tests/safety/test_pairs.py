import numpy as np
import pytest

from gcs.safety.pairs import cross_pairs, pair_keys, pairs_of_keys, pairs_within
from gcs.safety.separation import closest_monitored_m


def brute_force_pairs(positions, radius_m):
    distances = np.linalg.norm(positions[:, None] - positions[None, :], axis=-1)
    first, second = np.nonzero(np.triu(distances <= radius_m, k=1))
    return first.tolist(), second.tolist()


@pytest.mark.parametrize("neighbour_search", [False, True])
def test_pairs_within_are_every_pair_within_the_radius_sorted_by_key(neighbour_search):
    rng = np.random.default_rng(0)
    for count, radius_m in ((2, 5.0), (40, 0.7), (300, 0.4), (300, 0.0)):
        positions = rng.random((count, 3)) * np.array([4.0, 4.0, 2.0])
        positions[rng.random(count) < 0.1] = np.nan
        positions[-1] = positions[0] if count > 2 else positions[-1]  # a coincident pair
        pairs = pairs_within(positions, radius_m, neighbour_search=neighbour_search)
        expected = brute_force_pairs(positions, radius_m)  # NaN distances compare False
        assert (pairs.first.tolist(), pairs.second.tolist()) == expected
        assert np.all(np.diff(pairs.keys) > 0)
        assert pairs.count == count and pairs.radius_m == radius_m


def test_pairs_within_rejects_a_negative_radius_and_handles_tiny_swarms():
    with pytest.raises(ValueError, match="radius_m"):
        pairs_within(np.zeros((3, 3)), -1.0)
    assert pairs_within(np.zeros((1, 3)), 1.0).size == 0
    assert pairs_within(np.zeros((0, 3)), 1.0).size == 0
    assert pairs_within(np.array([[0.0, 0.0, 0.0], [np.inf, 0.0, 0.0]]), 1e300).size == 0


def test_pair_keys_round_trip():
    first, second = np.array([0, 3, 7]), np.array([1, 9, 8])
    keys = pair_keys(first, second, 10)
    assert keys.tolist() == [1, 39, 78]
    back_first, back_second = pairs_of_keys(keys, 10)
    assert back_first.tolist() == first.tolist() and back_second.tolist() == second.tolist()


def test_cross_pairs_are_every_source_target_pair_within_the_radius():
    rng = np.random.default_rng(1)
    for sources_count, targets_count, radius_m in ((1, 50, 0.5), (30, 200, 0.8), (25, 25, 3.0), (10, 10, 0.0)):
        sources = rng.random((sources_count, 3)) * 4.0
        targets = rng.random((targets_count, 3)) * 4.0
        source_index, target_index, distances = cross_pairs(sources, targets, radius_m)
        all_distances = np.linalg.norm(sources[:, None] - targets[None, :], axis=-1)
        expected = set(zip(*(index.tolist() for index in np.nonzero(all_distances <= radius_m)), strict=True))
        assert set(zip(source_index.tolist(), target_index.tolist(), strict=True)) == expected
        assert len(source_index) == len(expected)
        np.testing.assert_allclose(distances, all_distances[source_index, target_index])


def brute_force_closest(positions, airborne):
    distances = np.linalg.norm(positions[:, None] - positions[None, :], axis=-1)
    np.fill_diagonal(distances, np.inf)
    monitored = (airborne[:, None] | airborne[None, :]) & np.isfinite(distances)
    return float(distances[monitored].min(initial=np.inf))


def test_closest_monitored_distance_is_exact_however_far_apart_the_swarm_is():
    rng = np.random.default_rng(2)
    for spread_m in (1.0, 30.0, 1000.0):
        for _ in range(10):
            count = int(rng.integers(2, 30))
            positions = rng.random((count, 3)) * spread_m
            positions[rng.random(count) < 0.1] = np.nan
            airborne = rng.random(count) < 0.5
            expected = brute_force_closest(positions, airborne)
            assert closest_monitored_m(positions, airborne, 0.5, np.inf) == expected


def test_closest_monitored_distance_ignores_grounded_pairs_and_stops_at_the_record():
    grounded = np.array([[x, 0.0, 0.0] for x in np.arange(0.0, 10.0, 0.1)])  # parked 0.1 m apart
    positions = np.vstack([grounded, [[5.0, 20.0, 3.0]]])
    airborne = np.zeros(len(positions), dtype=bool)
    airborne[-1] = True
    expected = float(np.linalg.norm(positions[-1] - grounded, axis=1).min())
    assert closest_monitored_m(positions, airborne, 0.5, np.inf) == expected
    assert closest_monitored_m(positions, airborne, 0.5, expected - 1e-6) == np.inf
    assert closest_monitored_m(positions, np.zeros(len(positions), dtype=bool), 0.5, np.inf) == np.inf
