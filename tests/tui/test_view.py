"""The operator's view: pushes in, lines and counters out; supervisor routine folded."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from drivers.events import CommandEvent, Event, FailsafeTriggered, LinkChanged, Severity, VehicleMessage
from drivers.state import FlightState, LinkCounter, LinkState, VehicleState
from gcs.events import Collision, GoalFound, MissionEnded, PhaseChanged
from gcs.mission.progress import MissionProgress, interventions_by_rule
from gcs.outcome import Outcome, Phase
from gcs.safety.events import SafetyIntervention
from gcs.safety.rules import Rule
from gcs.tui.view import LINES_PER_KIND, Level, OperatorView, folded_vehicles, level_of

ZERO = (0.0, 0.0, 0.0)


def intervention(vehicle_id: str, rule: Rule, time_s: float = 1.0) -> SafetyIntervention:
    return SafetyIntervention(time_s, vehicle_id, f"{rule} changed it", rule=rule, setpoint_before=ZERO, setpoint_after=ZERO)


def progress(step: int, interventions: dict[Rule, int] | None = None, time_s: float = 1.0) -> MissionProgress:
    return MissionProgress(time_s, step, 100, 0, 2, -1.5, 0.4, 0.002, interventions or {})


def test_states_are_kept_per_vehicle_with_a_version_each():
    view = OperatorView(["a", "b"])
    view.on_state(VehicleState("a", 1.0, position_m=(1.0, 2.0, 3.0), flight_state=FlightState.FLYING))
    view.on_state(VehicleState("a", 1.1, position_m=(1.1, 2.0, 3.0), flight_state=FlightState.FLYING))
    assert view.state_versions == {"a": 2, "b": 0}
    np.testing.assert_array_equal(view.states["a"].position_m, [1.1, 2.0, 3.0])
    view.on_state(VehicleState("c", 1.2))
    assert view.vehicle_ids == ("a", "b", "c"), "a vehicle the mission did not list still shows"


def test_setpoint_shaping_is_counted_but_not_logged():
    view = OperatorView(["a", "b"])
    for vehicle_id in ("a", "b"):
        view.on_event(intervention(vehicle_id, Rule.ACCEL_LIMIT))
        view.on_event(intervention(vehicle_id, Rule.SPEED_LIMIT))
    view.on_progress(progress(1, {Rule.ACCEL_LIMIT: 2, Rule.SPEED_LIMIT: 2}))
    assert view.interventions == {Rule.ACCEL_LIMIT: 2, Rule.SPEED_LIMIT: 2}
    assert list(view.lines) == []


def test_protective_rules_make_one_line_per_rule_and_tick_naming_the_first_vehicles():
    ids = [f"v{index}" for index in range(7)]
    view = OperatorView(ids)
    for vehicle_id in ids:
        view.on_event(intervention(vehicle_id, Rule.SEPARATION_GUARD))
    view.on_event(intervention("v3", Rule.GEOFENCE))
    view.on_progress(progress(1))
    texts = [(line.level, line.text) for line in view.lines]
    assert texts == [(Level.INFO, "separation_guard: v0, v1, v2, v3 +3"), (Level.WARNING, "geofence: v3")]
    view.on_progress(progress(2))
    assert len(view.lines) == 2, "a quiet tick writes nothing"


def test_phase_goals_and_outcome_follow_the_events():
    view = OperatorView(["a"])
    view.on_event(PhaseChanged(0.0, None, "phase search", Phase.SEARCH))
    view.on_event(GoalFound(3.0, "a", "a found goal 1 at step 30", 0, 30))
    assert (view.phase, view.goals_found, view.outcome) == (Phase.SEARCH, 1, None)
    view.on_event(MissionEnded(9.0, None, "mission success", Outcome.SUCCESS))
    assert view.outcome is Outcome.SUCCESS
    assert [line.level for line in view.lines] == [Level.INFO, Level.GOOD, Level.GOOD]


def test_levels_say_what_needs_the_operator():
    assert level_of(Collision(1.0, "a", "a touched b", "b", 0.09)) is Level.ERROR
    assert level_of(LinkChanged(1.0, "a", "lost", LinkState.CONNECTED, LinkState.LOST)) is Level.ERROR
    assert level_of(LinkChanged(1.0, "a", "back", LinkState.LOST, LinkState.CONNECTED)) is Level.INFO
    assert level_of(FailsafeTriggered(1.0, "a", "held")) is Level.WARNING
    assert level_of(VehicleMessage(1.0, "a", "Battery critical", severity=Severity.CRITICAL)) is Level.ERROR
    assert level_of(VehicleMessage(1.0, "a", "Takeoff detected", severity=Severity.INFO)) is Level.INFO
    assert level_of(MissionEnded(9.0, None, "mission timeout", Outcome.TIMEOUT)) is Level.WARNING


def test_new_lines_are_read_after_a_line_number_even_past_the_kept_window():
    view = OperatorView(["a"], log_lines=3)
    for index in range(5):
        view.note(float(index), Level.INFO, f"line {index}")
    assert view.last_line_number == 5
    assert [line.text for line in view.lines_after(3)] == ["line 3", "line 4"]
    assert [line.text for line in view.lines_after(0)] == ["line 2", "line 3", "line 4"]


def test_folded_vehicles_names_each_once():
    assert folded_vehicles(["a", "a", "b"]) == "a, b"
    assert folded_vehicles([]) == ""


def test_interventions_by_rule_counts_only_interventions():
    events = [intervention("a", Rule.DOWNDRAFT), intervention("b", Rule.DOWNDRAFT), Collision(1.0, "a", "x", "b", 0.1)]
    assert interventions_by_rule(events) == {Rule.DOWNDRAFT: 2}


def test_a_flood_of_one_kind_is_folded_after_a_few_lines_per_tick():
    ids = [f"v{index}" for index in range(40)]
    view = OperatorView(ids)
    for vehicle_id in ids:
        view.on_event(CommandEvent(1.0, vehicle_id, "armed", command="arm", outcome="ok"))
    assert len(view.lines) == LINES_PER_KIND
    view.on_event(PhaseChanged(2.0, None, "phase takeoff", Phase.TAKEOFF))
    texts = [line.text for line in view.lines]
    assert texts[LINES_PER_KIND:] == [f"command: {40 - LINES_PER_KIND} more", "phase takeoff"]
    view.on_event(CommandEvent(3.0, "v0", "reached", command="takeoff", outcome="reached"))
    assert view.lines[-1].text == "reached", "a new phase starts counting afresh"


@dataclass(frozen=True)
class BatteryLowLike(Event):
    """Stands for the supervisor's battery event: the view matches on ``kind`` alone."""

    kind: ClassVar[str] = "battery_low"


@dataclass(frozen=True)
class BatteryCriticalLike(Event):
    kind: ClassVar[str] = "battery_critical"


@dataclass(frozen=True)
class LinkDegradedLike(Event):
    kind: ClassVar[str] = "link_degraded"


@dataclass(frozen=True)
class LinkRecoveredLike(Event):
    kind: ClassVar[str] = "link_recovered"


def test_battery_and_link_alarms_are_never_folded():
    ids = [f"v{index}" for index in range(40)]
    view = OperatorView(ids)
    for vehicle_id in ids:
        view.on_event(BatteryLowLike(1.0, vehicle_id, f"{vehicle_id} battery low: 3.45 V per cell"))
    assert len(view.lines) == 40, "every vehicle's alarm has its line"
    view.on_event(BatteryCriticalLike(1.1, "v3", "v3 battery critical: 3.2 V per cell"))
    view.on_event(LinkDegradedLike(1.2, "v4", "v4 link quality 0.30 for 1.0 s"))
    view.on_event(LinkRecoveredLike(2.0, "v4", "v4 link quality 0.95"))
    view.on_progress(progress(1, time_s=2.0))
    lines = list(view.lines)
    assert len(lines) == 43 and not any("more" in line.text for line in lines)
    assert [(line.level, line.alarm) for line in lines[-3:]] == [(Level.ERROR, True), (Level.WARNING, True), (Level.GOOD, False)]
    assert all(line.level is Level.WARNING and line.alarm for line in lines[:40])
    assert view.event_counts["battery_low"] == 40 and view.event_counts["link_recovered"] == 1
    assert level_of(BatteryCriticalLike(1.0, "a", "x")) is Level.ERROR


def test_link_errors_are_summed_over_the_swarm_across_reconnects():
    view = OperatorView(["a", "b"])
    view.on_state(VehicleState("a", 1.0, link_counters={LinkCounter.MALFORMED: 2, LinkCounter.LOST: 5}))
    view.on_state(VehicleState("b", 1.0, link_counters={LinkCounter.TRUNCATED: 1, LinkCounter.LOST: 1}))
    view.on_state(VehicleState("a", 1.1, link_counters={LinkCounter.MALFORMED: 3, LinkCounter.LOST: 5}))
    assert view.link_totals == {LinkCounter.MALFORMED: 3, LinkCounter.TRUNCATED: 1, LinkCounter.UNKNOWN: 0, LinkCounter.LOST: 6}
    view.on_state(VehicleState("a", 2.0, link_counters={LinkCounter.LOST: 2}))  # reconnected: its totals start again
    view.on_state(VehicleState("b", 2.0))  # a state with no counters takes nothing away
    assert view.link_totals == {LinkCounter.MALFORMED: 3, LinkCounter.TRUNCATED: 1, LinkCounter.UNKNOWN: 0, LinkCounter.LOST: 8}
    view.on_state(VehicleState("b", 2.1, link_counters={LinkCounter.UNKNOWN: 4}))
    assert view.link_totals[LinkCounter.UNKNOWN] == 4
