"""plan_waves: staggered takeoff and landing."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from gcs.safety import SafetyInputError, SafetySetupError, conflict_distance_m, landing_waves, plan_waves, takeoff_waves


def brute_conflicts(positions_m, distance_m):
    """(N, N) bool of horizontal distance <= distance_m, off the diagonal: the test's own all-pairs check."""
    offsets = positions_m[:, None, :2] - positions_m[None, :, :2]
    close = np.hypot(offsets[..., 0], offsets[..., 1]) <= distance_m
    np.fill_diagonal(close, False)
    return close


def wave_of(waves, count):
    index = np.full(count, -1)
    for number, members in enumerate(waves):
        index[members] = number
    return index


def test_no_conflict_is_one_wave_and_an_empty_swarm_has_none():
    positions = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    assert [wave.tolist() for wave in takeoff_waves(positions, 0.3, 0.5)] == [[0, 1, 2]]
    assert plan_waves(np.zeros((0, 3)), 0.3, 0.5) == []


def test_a_row_at_close_spacing_takes_off_in_two_alternating_waves():
    positions = np.array([[0.3 * index, 0.0, 0.0] for index in range(6)])
    assert [wave.tolist() for wave in takeoff_waves(positions, 0.3, 0.5)] == [[0, 2, 4], [1, 3, 5]]


def test_landing_puts_the_lower_of_each_conflicting_pair_first():
    positions = np.array([[0.0, 0.0, 1.5], [0.2, 0.0, 1.0], [5.0, 5.0, 2.0], [0.1, 0.1, 1.2]])
    assert [wave.tolist() for wave in landing_waves(positions, 0.3, 0.5)] == [[1, 2], [3], [0]]


def test_the_conflict_distance_is_the_larger_one_and_inclusive():
    assert conflict_distance_m(0.3, 0.5) == 0.5 and conflict_distance_m(0.8, 0.5) == 0.8
    on_the_edge = np.array([[0.0, 0.0, 1.0], [0.5, 0.0, 1.0]])
    assert len(takeoff_waves(on_the_edge, 0.3, 0.5)) == 2


def test_bad_input_is_refused_with_what_is_wrong():
    with pytest.raises(SafetyInputError, match=r"vehicle rows \[1\]"):
        plan_waves(np.array([[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0]]), 0.3, 0.5)
    with pytest.raises(SafetyInputError, match=r"shape \(N, 3\)"):
        plan_waves(np.zeros((3, 2)), 0.3, 0.5)
    with pytest.raises(SafetySetupError, match="column_radius_m"):
        plan_waves(np.zeros((1, 3)), 0.0, 0.5)


swarms = st.integers(1, 60).flatmap(
    lambda count: hnp.arrays(float, (count, 3), elements=st.floats(0.0, 3.0, allow_nan=False, allow_infinity=False))
)
WAVE_SETTINGS = settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


@WAVE_SETTINGS
@given(positions=swarms, radius_m=st.floats(0.05, 1.0), separation_m=st.floats(0.05, 1.0), lower_first=st.booleans())
def test_no_two_conflicting_vehicles_share_a_wave_and_every_vehicle_is_in_exactly_one(positions, radius_m, separation_m, lower_first):
    waves = plan_waves(positions, radius_m, separation_m, lower_first=lower_first)
    count = positions.shape[0]
    members = np.concatenate(waves)
    assert sorted(members.tolist()) == list(range(count))  # each exactly once
    assert all(wave.size > 0 and np.all(np.diff(wave) > 0) for wave in waves)
    close = brute_conflicts(positions, max(radius_m, separation_m))
    number = wave_of(waves, count)
    first, second = np.nonzero(close)
    assert np.all(number[first] != number[second])
    if lower_first:
        lower = positions[first, 2] < positions[second, 2]
        assert np.all(number[first[lower]] < number[second[lower]])
    else:  # maximal waves: a vehicle that waits conflicts with some vehicle of every earlier wave
        for vehicle in range(count):
            earlier = number < number[vehicle]
            assert set(number[close[vehicle] & earlier].tolist()) == set(range(number[vehicle]))
