"""Neighbour search against brute force; contact onsets counted once."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from sim.collisions import ContactTracker
from sim.kernel.neighbours import neighbour_pairs


def brute_force_pairs(positions_m: np.ndarray, max_distance_m: float) -> set[tuple[int, int]]:
    index_a, index_b = np.triu_indices(len(positions_m), 1)
    distances_m = np.linalg.norm(positions_m[index_a] - positions_m[index_b], axis=-1)
    close = distances_m <= max_distance_m
    return set(zip(index_a[close].tolist(), index_b[close].tolist(), strict=True))


@settings(max_examples=150, deadline=None)
@given(
    positions_m=st.integers(0, 40).flatmap(lambda n: arrays(float, (n, 3), elements=st.floats(-5.0, 5.0, allow_nan=False))),
    max_distance_m=st.floats(0.0, 3.0),
)
def test_neighbour_pairs_match_brute_force(positions_m: np.ndarray, max_distance_m: float) -> None:
    index_a, index_b, distances_m = neighbour_pairs(positions_m, max_distance_m)
    assert np.all(index_a < index_b)
    assert set(zip(index_a.tolist(), index_b.tolist(), strict=True)) == brute_force_pairs(positions_m, max_distance_m)
    assert len(set(zip(index_a.tolist(), index_b.tolist(), strict=True))) == len(index_a)
    assert np.allclose(distances_m, np.linalg.norm(positions_m[index_a] - positions_m[index_b], axis=-1))


def test_neighbour_pairs_on_a_grid_and_in_a_plane() -> None:
    grid = np.array([(x, y, 1.0) for x in range(0, 30, 3) for y in range(0, 30, 3)], dtype=float)
    assert neighbour_pairs(grid, 2.9)[0].size == 0
    assert set(zip(*map(np.ndarray.tolist, neighbour_pairs(grid, 3.0)[:2]), strict=False)) == brute_force_pairs(grid, 3.0)
    spread = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [1e7, 0.0, 0.0]])  # coarse cells still exact
    assert neighbour_pairs(spread, 0.1)[0].tolist() == [0]


def test_a_lasting_contact_counts_once_and_a_new_one_again() -> None:
    tracker = ContactTracker(watch_distance_m=1.0)
    radii = np.array([0.1, 0.1, 0.1])
    apart = np.array([[0.0, 0, 0], [1.0, 0, 0], [5.0, 0, 0]])
    touching = np.array([[0.0, 0, 0], [0.15, 0, 0], [5.0, 0, 0]])
    assert tracker.update(apart, radii)[0].size == 0
    onset_a, onset_b, distance = tracker.update(touching, radii)
    assert (onset_a.tolist(), onset_b.tolist()) == ([0], [1])
    assert distance[0] == np.float64(0.15)
    for _ in range(5):
        assert tracker.update(touching, radii)[0].size == 0
    assert tracker.collision_count == 1
    tracker.update(apart, radii)
    tracker.update(touching, radii)
    assert tracker.collision_count == 2
    assert tracker.min_separation_m == np.float64(0.15)


def test_contact_matrix_is_symmetric_and_follows_radii() -> None:
    tracker = ContactTracker()
    positions = np.array([[0.0, 0, 0], [0.25, 0, 0], [0.5, 0, 0]])
    tracker.update(positions, np.array([0.1, 0.2, 0.1]))
    matrix = tracker.contact_matrix(3)
    assert matrix.tolist() == [[False, True, False], [True, False, True], [False, True, False]]
    assert tracker.contact_pairs[0].tolist() == [0, 1] and tracker.contact_pairs[1].tolist() == [1, 2]


def test_min_separation_is_infinite_until_a_pair_comes_within_watch() -> None:
    tracker = ContactTracker(watch_distance_m=0.5)
    tracker.update(np.array([[0.0, 0, 0], [2.0, 0, 0]]), np.array([0.05, 0.05]))
    assert tracker.min_separation_m == float("inf")
    tracker.update(np.array([[0.0, 0, 0], [0.3, 0, 0]]), np.array([0.05, 0.05]))
    assert tracker.min_separation_m == np.float64(0.3)


def test_a_pass_through_between_updates_is_a_crash() -> None:
    # The bodies swap places between two updates: neither sample touches, the motion does.
    tracker = ContactTracker(watch_distance_m=0.5)
    radii = np.array([0.05, 0.05])
    tracker.update(np.array([[0.0, 0, 0], [0.3, 0.0, 0]]), radii)
    onset_a, _, closest = tracker.update(np.array([[0.3, 0, 0], [0.0, 0.01, 0]]), radii)
    assert onset_a.tolist() == [0] and closest[0] < 0.1
    assert tracker.collision_count == 1
