"""Random starts outside keep-out footprints: never inside one, still spaced, and a clear error when the floor is full."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.placement import FloorFootprints, PlacementError, random_floor_positions

ARENA_MIN = np.array([0.0, 0.0, 0.0])
ARENA_MAX = np.array([10.0, 10.0, 4.0])
SPACING_M = 0.5
MARGIN_M = 0.4

coordinate = st.floats(0.0, 10.0, allow_nan=False)
footprint = st.tuples(coordinate, coordinate, st.floats(0.0, 3.0), st.floats(0.0, 3.0), st.floats(0.0, 1.0))


def footprints_of(items: list[tuple[float, float, float, float, float]]) -> FloorFootprints:
    """(x, y, width, depth, radius) -> rectangles grown by radius (width and depth 0 make a disc)."""
    return FloorFootprints.of(
        [((x, y), (x + width, y + depth), radius, f"fp{index}") for index, (x, y, width, depth, radius) in enumerate(items)]
    )


def outside_distance_m(points_xy: np.ndarray, keep_out: FloorFootprints) -> np.ndarray:
    """``(P, K)``: how far each point is from each footprint's rectangle, minus its radius (> 0: outside)."""
    gap = np.maximum(np.maximum(keep_out.low_m - points_xy[:, None], points_xy[:, None] - keep_out.high_m), 0.0)
    return np.hypot(gap[..., 0], gap[..., 1]) - keep_out.radius_m


@settings(max_examples=60, deadline=None)
@given(st.lists(footprint, min_size=1, max_size=6), st.integers(1, 12), st.integers(0, 2**32 - 1))
def test_no_start_falls_in_a_footprint_and_every_pair_keeps_the_spacing(items, count, seed):
    keep_out = footprints_of(items)
    try:
        positions = random_floor_positions(count, ARENA_MIN, ARENA_MAX, SPACING_M, MARGIN_M, np.random.default_rng(seed), keep_out)
    except PlacementError as error:
        assert "outside the obstacles" in str(error)
        return
    assert positions.shape == (count, 3) and np.all(positions[:, 2] == 0.0)
    assert np.all(outside_distance_m(positions[:, :2], keep_out) > 0.0)
    assert np.all((positions[:, :2] >= MARGIN_M) & (positions[:, :2] <= 10.0 - MARGIN_M))
    gaps = np.linalg.norm(positions[:, None, :2] - positions[None, :, :2], axis=-1)[np.triu_indices(count, 1)]
    assert np.all(gaps >= SPACING_M - 1e-9)


def test_the_same_seed_places_the_same_and_no_footprints_place_as_before():
    keep_out = footprints_of([(4.0, 0.0, 1.0, 10.0, 0.3)])
    first, second = (
        random_floor_positions(8, ARENA_MIN, ARENA_MAX, SPACING_M, MARGIN_M, np.random.default_rng(5), keep_out) for _ in range(2)
    )
    assert np.array_equal(first, second)
    plain = random_floor_positions(8, ARENA_MIN, ARENA_MAX, SPACING_M, MARGIN_M, np.random.default_rng(5))
    empty = random_floor_positions(8, ARENA_MIN, ARENA_MAX, SPACING_M, MARGIN_M, np.random.default_rng(5), FloorFootprints.of([]))
    assert np.array_equal(plain, empty)


def test_a_floor_the_footprints_fill_is_refused_naming_them():
    keep_out = FloorFootprints.of([((0.0, 0.0), (7.0, 10.0), 0.2, "obstacles[0] (hangar)"), ((9.0, 9.0), (9.0, 9.0), 0.1, "lamp")])
    with pytest.raises(PlacementError) as refused:
        random_floor_positions(40, ARENA_MIN, ARENA_MAX, SPACING_M, MARGIN_M, np.random.default_rng(0), keep_out)
    message = str(refused.value)
    assert message.startswith("40 vehicles 0.5 m apart do not fit on the 9.2 x 9.2 m floor outside the obstacles (obstacles[0] (hangar)")
    assert "room for" in message and "give initial positions" in message


def test_bad_footprints_are_refused():
    with pytest.raises(PlacementError, match="low <= high"):
        FloorFootprints.of([((2.0, 2.0), (1.0, 3.0), 0.1, "upside-down")])
    with pytest.raises(PlacementError, match="finite"):
        FloorFootprints.of([((np.nan, 2.0), (1.0, 3.0), 0.1, "nan")])
