import numpy as np
import pytest

from .builders import events_of, make_supervisor, snapshot


def fly(supervisor, frames, airborne=None):
    state = supervisor.initial_state(len(frames[0]))
    decisions = []
    for tick, positions in enumerate(frames):
        decision = supervisor.filter(snapshot(positions, time_s=0.1 * tick, airborne=airborne), np.zeros((len(positions), 3)), state)
        state = decision.state
        decisions.append(decision)
    return decisions


def test_warning_on_entry_only_with_distance_and_pair():
    supervisor = make_supervisor(downdraft={"enabled": False}, separation_m=0.5)
    frames = [[[1.0, 1.0, 1.0], [1.0 + gap, 1.0, 1.0]] for gap in (0.8, 0.4, 0.3, 0.45)]
    decisions = fly(supervisor, frames)
    warnings = [events_of(decision, "separation_warning") for decision in decisions]
    assert [len(found) for found in warnings] == [0, 1, 0, 0]
    (warning,) = warnings[1]
    assert (warning.vehicle_id, warning.other_id) == ("v0", "v1")
    assert warning.distance_m == pytest.approx(0.4)
    assert decisions[-1].state.min_separation_m == pytest.approx(0.3)
    first, second = decisions[-1].state.close_pair_indices()
    assert (first.tolist(), second.tolist()) == ([0], [1])
    assert decisions[-1].state.close_pairs.tolist() == [0 * 2 + 1]


def test_hysteresis_stops_flicker_and_a_real_exit_rearms():
    supervisor = make_supervisor(downdraft={"enabled": False}, separation_m=0.5)  # default hysteresis 0.02 m
    gaps = (0.49, 0.505, 0.49, 0.6, 0.45)
    decisions = fly(supervisor, [[[1.0, 1.0, 1.0], [1.0 + gap, 1.0, 1.0]] for gap in gaps])
    assert [len(events_of(decision, "separation_warning")) for decision in decisions] == [1, 0, 0, 0, 1]


def test_two_grounded_vehicles_side_by_side_are_not_monitored():
    supervisor = make_supervisor(separation_m=0.5)
    (decision,) = fly(supervisor, [[[1.0, 1.0, 0.0], [1.2, 1.0, 0.0]]], airborne=[False, False])
    assert events_of(decision, "separation_warning") == []
    assert decision.state.min_separation_m == float("inf")


def test_an_airborne_vehicle_close_to_a_grounded_one_is_monitored():
    supervisor = make_supervisor(downdraft={"enabled": False}, separation_m=0.5, floor_m=0.0, geofence_margin_m=0.0)
    (decision,) = fly(supervisor, [[[1.0, 1.0, 0.3], [1.2, 1.0, 0.0]]], airborne=[True, False])
    assert len(events_of(decision, "separation_warning")) == 1


def test_many_pairs_at_once_each_warn_once():
    supervisor = make_supervisor(downdraft={"enabled": False}, separation_m=0.5)
    (decision,) = fly(supervisor, [[[1.0, 1.0, 1.0], [1.2, 1.0, 1.0], [1.0, 1.2, 1.0], [3.0, 3.0, 1.0]]])
    pairs = {(event.vehicle_id, event.other_id) for event in events_of(decision, "separation_warning")}
    assert pairs == {("v0", "v1"), ("v0", "v2"), ("v1", "v2")}
