"""The series behind ``flysafe log plot``: checked against direct computations on small arrays."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from gcs.log import series
from gcs.log.series import events_per_bin, goal_distances, nearest_neighbour_distances, pairwise_distances


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(2024)


def positions(rng: np.random.Generator, ticks: int = 7, count: int = 5) -> np.ndarray:
    values = rng.uniform(0.0, 10.0, (ticks, count, 3))
    values[2, 1] = np.nan  # a vehicle whose pose is unknown at one tick
    return values


def test_pairwise_distances_match_each_pair(rng: np.random.Generator) -> None:
    values = positions(rng)
    distances = pairwise_distances(values)
    pairs = list(itertools.combinations(range(5), 2))
    assert distances.shape == (7, len(pairs))
    for column, (first, second) in enumerate(pairs):
        np.testing.assert_allclose(distances[:, column], np.linalg.norm(values[:, first] - values[:, second], axis=1))


@pytest.mark.parametrize("chunk_entries", [1, 50, 4_000_000])
def test_nearest_neighbour_is_the_smallest_pair_distance_in_any_block_size(
    rng: np.random.Generator, monkeypatch: pytest.MonkeyPatch, chunk_entries: int
) -> None:
    monkeypatch.setattr(series, "_MAX_CHUNK_ENTRIES", chunk_entries)
    values = positions(rng)
    nearest = nearest_neighbour_distances(values)
    for tick, vehicle in itertools.product(range(7), range(5)):
        others = [np.linalg.norm(values[tick, vehicle] - values[tick, other]) for other in range(5) if other != vehicle]
        finite = [value for value in others if np.isfinite(value)]
        expected = min(finite) if finite and np.isfinite(values[tick, vehicle]).all() else np.nan
        np.testing.assert_allclose(nearest[tick, vehicle], expected)


def test_goal_distance_follows_the_goal_index_and_is_nan_past_the_last_goal(rng: np.random.Generator) -> None:
    values = rng.uniform(0.0, 10.0, (4, 2, 3))
    goals = np.array([[1.0, 1.0, 1.0], [5.0, 5.0, 2.0]])
    distances = goal_distances(values, goals, np.array([0, 0, 1, 2]))
    np.testing.assert_allclose(distances[1], np.linalg.norm(values[1] - goals[0], axis=1))
    np.testing.assert_allclose(distances[2], np.linalg.norm(values[2] - goals[1], axis=1))
    assert np.isnan(distances[3]).all()


def test_events_per_bin_counts_each_rule_and_skips_events_without_a_time() -> None:
    events = [
        {"kind": "safety_intervention", "rule": "downdraft", "time_s": 0.2},
        {"kind": "safety_intervention", "rule": "downdraft", "time_s": 0.7},
        {"kind": "safety_intervention", "rule": "geofence", "time_s": 2.5},
        {"kind": "safety_intervention", "rule": "geofence", "time_s": None},
        {"kind": "phase", "time_s": 1.0},
    ]
    edges, counts = events_per_bin(events, "safety_intervention", "rule", end_s=3.0)
    np.testing.assert_allclose(edges, [0.0, 1.0, 2.0, 3.0])
    assert counts["downdraft"].tolist() == [2, 0, 0] and counts["geofence"].tolist() == [0, 0, 1]
    with pytest.raises(ValueError, match="bin_s"):
        events_per_bin(events, "safety_intervention", "rule", end_s=3.0, bin_s=0.0)
