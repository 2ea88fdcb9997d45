import numpy as np
import pytest

from gcs.safety import Command
from gcs.safety.downdraft import (
    Column,
    PairConstraints,
    centre_directions,
    entry_geometry,
    outward_directions,
    violating_pairs,
)
from gcs.safety.rules import Rule

from .builders import PERIOD_S, events_of, exact_violations, make_supervisor, snapshot

COLUMN = {"enabled": True, "radius_m": 0.3, "vertical_m": 1.0}


def supervisor(**changes):
    settings = {"downdraft": COLUMN, "max_accel_mps2": 100.0, "max_speed_mps": 2.0}
    settings.update(changes)
    return make_supervisor(**settings)


def predicted(decision, positions):
    return np.asarray(positions, dtype=float) + decision.setpoints_mps * PERIOD_S


def violating_set(positions, column):
    pairs = violating_pairs(np.asarray(positions, dtype=float), column)
    return set(zip(pairs.first.tolist(), pairs.second.tolist(), strict=True))


def test_violation_means_inside_the_column_below():
    positions = np.array([[1.0, 1.0, 1.5], [1.1, 1.0, 1.0], [1.0, 1.0, 0.4], [1.5, 1.0, 1.2]])
    violating = violating_set(positions, Column(0.3, 1.0))
    assert (0, 1) in violating  # 0.1 m apart, 0.5 m below
    assert (0, 2) not in violating  # 1.1 m below: under the column
    assert (0, 3) not in violating  # 0.5 m aside: outside the radius
    assert (1, 2) in violating  # 0.1 m aside, 0.6 m below
    assert violating == {(0, 1), (1, 2)}


def test_violation_either_way_round_and_unknown_positions_take_no_part():
    positions = [[1.1, 1.0, 1.0], [1.0, 1.0, 1.5], [np.nan, np.nan, np.nan], [1.0, 1.05, 0.4]]
    assert violating_set(positions, Column(0.3, 1.0)) == {(0, 1), (0, 3)}


def test_equal_heights_are_not_a_violation():
    assert violating_set([[1.0, 1.0, 1.0], [1.0, 1.1, 1.0]], Column(0.3, 1.0)) == set()


def test_flying_over_a_lower_vehicle_is_stopped_at_the_column_edge():
    positions = [[1.0, 2.0, 1.5], [1.4, 2.0, 1.0]]
    # upper flies east toward the lower one's axis at 2 m/s: would end 0.1 m inside the radius
    decision = supervisor().filter(snapshot(positions), np.array([[2.0, 0.0, 0.0], [0.0, 0.0, 0.0]]), supervisor().initial_state(2))
    after = predicted(decision, positions)
    assert not exact_violations(after, 0.3, 1.0).any()
    # the lower one stays put, so the upper one may close the whole gap of 0.1 m, and no more
    assert after[0, 0] == pytest.approx(1.1, abs=1e-6)
    rules = {event.rule for event in events_of(decision, "safety_intervention")}
    assert Rule.DOWNDRAFT in rules
    assert decision.state.intervention_counts[Rule.DOWNDRAFT] >= 1


def test_descending_onto_a_column_is_stopped_at_the_column_top():
    positions = [[2.0, 2.0, 2.2], [2.1, 2.0, 1.0]]  # 1.2 m above, inside the radius
    decision = supervisor().filter(snapshot(positions), np.array([[0.0, 0.0, -2.0], [0.0, 0.0, 0.0]]), supervisor().initial_state(2))
    after = predicted(decision, positions)
    assert not exact_violations(after, 0.3, 1.0).any()
    assert after[0, 2] - after[1, 2] >= 1.0
    assert after[0, 2] - after[1, 2] == pytest.approx(1.0, abs=1e-6)


def test_climbing_into_a_column_from_below_is_stopped():
    positions = [[2.0, 2.0, 2.0], [2.0, 2.1, 0.8]]
    decision = supervisor().filter(snapshot(positions), np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.5]]), supervisor().initial_state(2))
    assert not exact_violations(predicted(decision, positions), 0.3, 1.0).any()


def test_level_neighbours_may_not_separate_vertically_while_within_the_radius():
    positions = [[2.0, 2.0, 1.0], [2.2, 2.0, 1.0]]
    decision = supervisor().filter(snapshot(positions), np.array([[0.5, 0.0, 0.5], [0.0, 0.3, 0.0]]), supervisor().initial_state(2))
    after = predicted(decision, positions)
    assert not exact_violations(after, 0.3, 1.0).any()
    np.testing.assert_array_equal(decision.setpoints_mps[:, 2], [0.0, 0.0])


def test_a_vehicle_inside_a_column_is_moved_out_sideways():
    positions = [[2.0, 2.0, 1.5], [2.1, 2.0, 1.0]]  # vehicle 1 under vehicle 0, 0.1 m east of its axis
    desired = np.array([[0.0, 0.0, -1.0], [-0.5, 0.0, 1.0]])  # both want to close in
    decision = supervisor(return_speed_mps=0.4).filter(snapshot(positions), desired, supervisor().initial_state(2))
    upper, lower = decision.setpoints_mps
    assert lower[0] == pytest.approx(0.4) and upper[0] == pytest.approx(-0.4)
    assert lower[2] <= 0.0 and upper[2] >= 0.0
    assert decision.commands.tolist() == [Command.FLY, Command.FLY]


def test_a_vehicle_on_the_same_axis_moves_toward_the_fence_centre():
    positions = [[1.0, 2.0, 1.5], [1.0, 2.0, 1.0]]  # fence centre is (2, 2)
    decision = supervisor().filter(snapshot(positions), np.zeros((2, 3)), supervisor().initial_state(2))
    upper, lower = decision.setpoints_mps
    assert lower[0] > 0.0 and upper[0] < 0.0
    assert lower[1] == pytest.approx(0.0) and upper[1] == pytest.approx(0.0)


def test_a_grounded_vehicle_is_an_obstacle_the_airborne_one_leaves():
    positions = [[2.0, 2.0, 0.6], [2.0, 2.1, 0.0]]
    decision = supervisor().filter(
        snapshot(positions, airborne=[True, False]), np.array([[0.0, 0.2, -0.5], [0.0, 0.0, 0.0]]), supervisor().initial_state(2)
    )
    upper, grounded = decision.setpoints_mps
    assert upper[1] < 0.0 and upper[2] >= 0.0  # away from the grounded vehicle, never down onto it
    np.testing.assert_array_equal(grounded, np.zeros(3))


def test_a_link_lost_vehicle_still_counts_at_its_last_known_position():
    positions = [[1.0, 2.0, 1.5], [1.4, 2.0, 1.0]]
    decision = supervisor().filter(
        snapshot(positions, link_ok=[True, False]), np.array([[2.0, 0.0, 0.0], [0.0, 0.0, 0.0]]), supervisor().initial_state(2)
    )
    assert decision.commands.tolist() == [Command.FLY, Command.HOLD]
    assert not exact_violations(predicted(decision, positions), 0.3, 1.0).any()


def test_a_moving_obstacle_is_predicted_with_its_measured_velocity():
    positions = [[2.0, 2.0, 1.5], [2.5, 2.0, 1.0]]
    velocities = np.array([[0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])  # link lost, drifting west under vehicle 0
    decision = supervisor().filter(
        snapshot(positions, velocities_mps=velocities, link_ok=[True, False]), np.zeros((2, 3)), supervisor().initial_state(2)
    )
    # vehicle 0 cannot stop the obstacle, but it may not move toward it: it is asked to make room
    assert decision.setpoints_mps[0, 0] <= 0.0


def test_three_in_a_stack_all_leave_the_columns_and_nothing_new_is_created():
    positions = np.array([[2.0, 2.0, 1.8], [2.05, 2.0, 1.3], [2.0, 2.05, 0.9], [3.0, 3.0, 1.0]])
    desired = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [-2.0, -2.0, 1.0]])
    decision = supervisor().filter(snapshot(positions), desired, supervisor().initial_state(4))
    before = exact_violations(positions, 0.3, 1.0)
    after = exact_violations(predicted(decision, positions), 0.3, 1.0)
    assert not (after & ~before).any()
    assert np.all(np.isfinite(decision.setpoints_mps))


def test_disabled_downdraft_changes_nothing():
    positions = [[2.0, 2.0, 1.5], [2.1, 2.0, 1.0]]
    decision = supervisor(downdraft={"enabled": False}).filter(snapshot(positions), np.zeros((2, 3)), supervisor().initial_state(2))
    np.testing.assert_array_equal(decision.setpoints_mps, np.zeros((2, 3)))


def test_outward_directions_are_antisymmetric_unit_vectors():
    positions = np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 0.5], [1.2, 1.3, 0.2], [1.2, 1.3, 0.2]])
    row, other = np.nonzero(~np.eye(4, dtype=bool))
    normals = outward_directions(entry_geometry(positions, row, other), centre_directions(positions, np.array([2.0, 2.0])))
    by_entry = {(a, b): normal for a, b, normal in zip(row.tolist(), other.tolist(), normals, strict=True)}
    for (a, b), normal in by_entry.items():
        np.testing.assert_allclose(normal, -by_entry[(b, a)])
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)
    # 0 above 1 on one axis: the lower one (1) heads for the fence centre, the upper one away from it
    np.testing.assert_allclose(by_entry[(1, 0)], np.array([1.0, 1.0]) / np.sqrt(2.0))
    # 2 and 3 coincide: the one with the smaller index counts as the lower
    np.testing.assert_allclose(by_entry[(2, 3)], centre_directions(positions, np.array([2.0, 2.0]))[2])


def test_enforce_scales_toward_zero_when_projection_cannot_satisfy_everything():
    constraints = PairConstraints(2)
    # vehicle 0 may not fly west at all
    constraints.add(
        np.array([0]), np.array([1]), np.array([[1.0, 0.0]]), np.array([True]), np.array([0.0]), np.array([-np.inf]), np.array([np.inf])
    )
    v = np.array([[-1.0, 0.5, 0.0], [0.0, 0.0, 0.0]])
    low = np.array([[0.0, -1.0, -1.0], [-1.0, -1.0, -1.0]])  # and not east either
    high = np.array([[0.0, 1.0, 1.0], [1.0, 1.0, 1.0]])
    result = constraints.enforce(v, low, high, iterations=2)
    assert result[0, 0] == 0.0
    assert result[0, 1] == pytest.approx(0.5)


def test_constraint_entries_stay_sorted_by_vehicle_then_partner():
    constraints = PairConstraints(4)
    none = np.full(3, np.inf)
    constraints.add(np.array([3, 0, 1]), np.array([0, 2, 3]), np.zeros((3, 2)), np.zeros(3, bool), np.zeros(3), -none, none)
    constraints.add(np.array([0, 3]), np.array([1, 1]), np.zeros((2, 2)), np.zeros(2, bool), np.zeros(2), -none[:2], none[:2])
    assert list(zip(constraints.row.tolist(), constraints.other.tolist(), strict=True)) == [(0, 1), (0, 2), (1, 3), (3, 0), (3, 1)]


def test_vertical_constraints_tighten_the_velocity_box_per_vehicle():
    constraints = PairConstraints(3)
    constraints.add(
        np.array([0, 0, 2]),
        np.array([1, 2, 0]),
        np.zeros((3, 2)),
        np.zeros(3, bool),
        np.zeros(3),
        np.array([-0.5, -0.2, -np.inf]),
        np.array([np.inf, 0.4, 0.0]),
    )
    low, high = constraints.velocity_box(np.full((3, 3), -1.0), np.full((3, 3), 1.0))
    np.testing.assert_array_equal(low[:, 2], [-0.2, -1.0, -1.0])
    np.testing.assert_array_equal(high[:, 2], [0.4, 1.0, 0.0])
    np.testing.assert_array_equal(low[:, :2], -1.0)
