"""The battery rule: low (held for low_for_s) and critical (at once) land one vehicle, the others fly on."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from drivers.state import FlightState, LinkState, VehicleState
from gcs.config.models import BatteryConfig
from gcs.safety import BatteryMeasure, Command, SwarmSnapshot
from gcs.safety.battery import BatteryAlarm, BatteryMonitor

from .builders import events_of, make_supervisor, snapshot

PERIOD_S = 0.1
POSITIONS = [[1.0, 1.0, 1.0], [3.0, 3.0, 1.0]]


def fly(supervisor, volts, fractions=None, airborne=None):
    """Ticks of two hovering vehicles with the given volts per cell (and fractions) per tick."""
    state = supervisor.initial_state(2)
    decisions = []
    for tick, reading in enumerate(volts):
        decision = supervisor.filter(
            snapshot(
                POSITIONS,
                time_s=PERIOD_S * tick,
                battery_v_per_cell=reading,
                battery_fraction=None if fractions is None else fractions[tick],
                airborne=None if airborne is None else airborne[tick],
            ),
            np.full((2, 3), 0.2),
            state,
        )
        state = decision.state
        decisions.append(decision)
    return decisions


def test_low_must_hold_for_low_for_s_then_that_vehicle_alone_lands_with_one_event():
    supervisor = make_supervisor(battery={"low_v_per_cell": 3.5, "low_for_s": 0.3})
    decisions = fly(supervisor, [[3.4, 3.9]] * 6)
    assert [decision.commands.tolist()[0] for decision in decisions] == [Command.FLY] * 3 + [Command.LAND] * 3
    assert all(decision.commands[1] == Command.FLY and decision.setpoints_mps[1, 0] > 0.0 for decision in decisions)
    lows = [events_of(decision, "battery_low") for decision in decisions]
    assert [len(found) for found in lows] == [0, 0, 0, 1, 0, 0]
    (event,) = lows[3]
    assert (event.vehicle_id, event.measure, event.reading, event.threshold) == ("v0", BatteryMeasure.V_PER_CELL, 3.4, 3.5)
    assert event.to_record()["measure"] == "v_per_cell"
    np.testing.assert_array_equal(decisions[3].setpoints_mps[0], np.zeros(3))


def test_a_sag_shorter_than_low_for_s_does_nothing_and_the_timer_restarts():
    supervisor = make_supervisor(battery={"low_v_per_cell": 3.5, "low_for_s": 0.3})
    sag = [[3.4, 3.9], [3.4, 3.9], [3.6, 3.9], [3.4, 3.9], [3.4, 3.9], [3.4, 3.9], [3.4, 3.9]]
    decisions = fly(supervisor, sag)
    assert [decision.commands.tolist()[0] for decision in decisions] == [Command.FLY] * 6 + [Command.LAND]
    assert np.isnan(decisions[2].state.battery_low_since_s[0])  # back above low: the timer is off
    assert decisions[3].state.battery_low_since_s[0] == pytest.approx(0.3)


def test_critical_lands_at_once_and_low_then_critical_reports_each_once():
    supervisor = make_supervisor(battery={"low_v_per_cell": 3.5, "critical_v_per_cell": 3.3, "low_for_s": 0.1})
    decisions = fly(supervisor, [[3.2, 3.45], [3.2, 3.45], [3.2, 3.2], [3.1, 3.1]])
    assert decisions[0].commands.tolist() == [Command.LAND, Command.FLY]
    assert decisions[1].commands.tolist() == [Command.LAND, Command.LAND]
    criticals = [(event.time_s, event.vehicle_id) for decision in decisions for event in events_of(decision, "battery_critical")]
    lows = [(event.time_s, event.vehicle_id) for decision in decisions for event in events_of(decision, "battery_low")]
    assert criticals == [(0.0, "v0"), (pytest.approx(0.2), "v1")]
    assert lows == [(pytest.approx(0.1), "v1")]
    assert decisions[-1].state.battery_alarm.tolist() == [BatteryAlarm.CRITICAL, BatteryAlarm.CRITICAL]


def test_fraction_counts_too_and_unknown_or_unset_measures_are_not_checked():
    supervisor = make_supervisor(battery={"low_fraction": None, "critical_fraction": 0.1})
    decisions = fly(supervisor, [[np.nan, np.nan]] * 2, fractions=[[0.05, 0.15], [0.05, 0.15]])
    assert decisions[0].commands.tolist() == [Command.LAND, Command.FLY]
    (event,) = events_of(decisions[0], "battery_critical")
    assert (event.measure, event.reading, event.threshold) == (BatteryMeasure.FRACTION, 0.05, 0.1)
    assert events_of(decisions[1], "battery_low") == []


def test_disabled_rule_and_grounded_vehicles_are_not_checked():
    disabled = make_supervisor(battery={"enabled": False})
    assert [decision.commands.tolist() for decision in fly(disabled, [[3.0, 3.0]] * 3)] == [[Command.FLY, Command.FLY]] * 3
    grounded = fly(make_supervisor(), [[3.0, 3.0]] * 3, airborne=[[False, True]] * 3)
    assert grounded[0].commands.tolist() == [Command.HOLD, Command.LAND]
    assert [event.vehicle_id for event in events_of(grounded[0], "battery_critical")] == ["v1"]


def test_volts_per_cell_come_from_the_vehicle_states_and_their_cell_counts():
    states = [
        VehicleState("a", 0.0, position_m=(1.0, 1.0, 1.0), battery_v=7.0, flight_state=FlightState.FLYING, link_state=LinkState.CONNECTED),
        VehicleState("b", 0.0, position_m=(3.0, 3.0, 1.0), battery_v=9.6, flight_state=FlightState.FLYING, link_state=LinkState.CONNECTED),
    ]
    shot = SwarmSnapshot.from_vehicle_states(0.0, states, cells=[2, 3])
    np.testing.assert_allclose(shot.battery_v_per_cell, [3.5, 3.2])
    assert np.all(np.isnan(shot.battery_fraction)) and np.all(np.isnan(shot.link_quality))
    supervisor = make_supervisor()
    decision = supervisor.filter(shot, np.zeros((2, 3)), supervisor.initial_state(2))
    assert decision.commands.tolist() == [Command.FLY, Command.LAND]  # 3.5 is not below low 3.5; 3.2 is below critical 3.3


# ------------------------------------------------------------------ properties

readings = st.one_of(st.just(float("nan")), st.floats(2.8, 4.3))
fraction_readings = st.one_of(st.just(float("nan")), st.floats(0.0, 1.0))
ticks = st.lists(st.tuples(readings, fraction_readings, st.booleans(), st.sampled_from(list(Command))), min_size=1, max_size=40)


@settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(ticks=ticks, low_for_s=st.floats(0.0, 1.0), period_s=st.sampled_from([0.05, 0.1, 0.25]))
def test_battery_rule_never_weakens_a_latched_command_and_critical_always_lands(ticks, low_for_s, period_s):
    settings_ = BatteryConfig(low_for_s=low_for_s)
    monitor = BatteryMonitor(settings_)
    since, alarm = np.full(1, np.nan), np.zeros(1, dtype=np.int8)
    counts = {"battery_low": 0, "battery_critical": 0}
    below_low_since = None
    for tick, (volts, fraction, airborne, latched_before) in enumerate(ticks):
        time_s = tick * period_s
        before = np.array([latched_before], dtype=np.int8)
        result = monitor.update(np.array([volts]), np.array([fraction]), np.array([airborne]), since, alarm, before, ("v0",), time_s)
        since, alarm = result.low_since_s, result.alarm
        latched = int(result.latched_commands[0])
        assert latched >= latched_before  # never weakened
        critical = airborne and (volts < settings_.critical_v_per_cell or fraction < settings_.critical_fraction)
        low = airborne and (volts < settings_.low_v_per_cell or fraction < settings_.low_fraction)
        below_low_since = (time_s if below_low_since is None else below_low_since) if low else None
        if critical:
            assert latched >= Command.LAND
        acted = critical or (low and time_s - below_low_since >= low_for_s)
        if latched > latched_before:
            assert acted and latched == Command.LAND  # it lands for a reason, and only lands
        for event in result.events:
            counts[event.kind] += 1
            assert event.reading < event.threshold
    assert counts["battery_low"] <= 1 and counts["battery_critical"] <= 1


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(volts=st.lists(st.tuples(readings, readings), min_size=1, max_size=25))
def test_in_the_supervisor_a_battery_landing_stays_latched_and_the_other_vehicle_flies_on(volts):
    decisions = fly(make_supervisor(battery={"low_for_s": 0.2}), [list(pair) for pair in volts])
    latched = np.array([decision.state.latched_commands for decision in decisions])
    assert np.all(np.diff(latched, axis=0) >= 0)
    for decision, (first, second) in zip(decisions, volts, strict=True):
        critical = np.array([first, second]) < 3.3
        assert np.all(decision.commands[critical] == Command.LAND)
        flying = decision.commands == Command.FLY
        assert np.all(decision.setpoints_mps[~flying] == 0.0)
