"""The console's wire format: strict JSON out, the same typed values back, malformed samples a WireError."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from drivers.events import LinkChanged
from drivers.state import FlightState, LinkCounter, LinkState, VehicleState
from gcs.events import GoalFound, PhaseChanged
from gcs.mission.progress import MissionProgress
from gcs.mission.summary import RunSummary
from gcs.mission.timing import TickStats
from gcs.outcome import Outcome, Phase
from gcs.remote.decode import UnknownEvent, WireError, decode_events, decode_progress, decode_states, decode_summary
from gcs.remote.encode import STATE_FIELDS, encode_events, encode_progress, encode_state, encode_states, encode_summary
from gcs.remote.events import RemoteCommandRefused
from gcs.safety.events import SafetyIntervention
from gcs.safety.rules import Rule


def a_state(**changes) -> VehicleState:
    state = VehicleState(
        "cf2", 12.5, position_m=np.array([1.0, 2.0, 0.5]), velocity_mps=np.array([0.1, 0.0, -0.2]), battery_v=3.9,
        flight_state=FlightState.FLYING, link_state=LinkState.CONNECTED, armed=True, mode="offboard", link_quality=0.93,
        link_counters={LinkCounter.MALFORMED: 2, LinkCounter.LOST: 7}, firmware="px4 1.15",
    )  # fmt: skip
    return state.updated(**changes)


def test_states_go_as_strict_json_with_null_for_unknown_and_come_back_equal():
    state = a_state()  # battery_fraction and packet_loss unknown (NaN)
    payload = encode_states(13.0, [state, a_state(vehicle_id="cf3", position_m=np.full(3, np.nan))])
    assert b"NaN" not in payload
    record = json.loads(payload)
    assert record["time_s"] == 13.0 and len(record["states"][0]) == len(STATE_FIELDS)
    first, second = decode_states(payload)
    for name in STATE_FIELDS:
        sent, got = getattr(state, name), getattr(first, name)
        if isinstance(sent, np.ndarray):
            np.testing.assert_array_equal(got, sent)
        elif isinstance(sent, float) and math.isnan(sent):
            assert math.isnan(got), name
        else:
            assert got == sent, name
    assert second.vehicle_id == "cf3" and not second.has_position


@pytest.mark.parametrize(
    "payload, message",
    [
        (b"{not json", "states: not JSON"),
        (b'{"states": 3}', "states: expected"),
        (b'{"time_s": 1, "states": [["cf1", 1.0]]}', "state: expected a list of 15 values"),
    ],
)
def test_malformed_states_name_what_is_wrong(payload, message):
    with pytest.raises(WireError, match=message):
        decode_states(payload)


def test_a_state_with_a_bad_field_names_it():
    values = encode_state(a_state())
    values[STATE_FIELDS.index("flight_state")] = "cartwheeling"
    with pytest.raises(WireError, match="state of cf2: 'cartwheeling' is not a valid FlightState"):
        decode_states(json.dumps({"time_s": 0, "states": [values]}).encode())
    values = encode_state(a_state())
    values[STATE_FIELDS.index("position_m")] = [1, 2]
    with pytest.raises(WireError, match=r"state.position_m: expected 3 numbers"):
        decode_states(json.dumps({"time_s": 0, "states": [values]}).encode())


def test_progress_comes_back_with_its_rules():
    progress = MissionProgress(4.2, 17, 1200, 1, 2, -0.75, math.inf, 0.012, {Rule.SPEED_LIMIT: 3, Rule.GEOFENCE: 1})
    back = decode_progress(encode_progress(progress))
    assert back.interventions == {Rule.SPEED_LIMIT: 3, Rule.GEOFENCE: 1}
    assert math.isnan(back.min_separation_m)  # infinity goes as null: unknown
    assert (back.step, back.goal_index, back.global_best_fitness) == (17, 1, -0.75)
    with pytest.raises(WireError, match="progress: expected the fields"):
        decode_progress(b'{"step": 1}')


def test_events_come_back_as_their_own_classes_and_unknown_kinds_as_unknown_events():
    events = [
        PhaseChanged(1.0, None, "phase search", Phase.SEARCH),
        GoalFound(2.0, "cf1", "cf1 found goal 1", 0, 12, np.array([3.0, 5.0, 2.5])),
        SafetyIntervention(
            time_s=2.1, vehicle_id="cf2", reason="speed clipped", rule=Rule.SPEED_LIMIT, setpoint_before=(2, 0, 0), setpoint_after=(1, 0, 0)
        ),
        LinkChanged(2.2, "cf3", "link lost", LinkState.CONNECTED, LinkState.LOST),
        RemoteCommandRefused(2.3, None, "refused", "land all", "bench"),
    ]
    back = decode_events(encode_events(events))
    assert [type(event) for event in back] == [type(event) for event in events]
    assert back[0].phase is Phase.SEARCH
    np.testing.assert_array_equal(back[1].goal_m, [3.0, 5.0, 2.5])
    assert (
        back[2].rule is Rule.SPEED_LIMIT
        and back[2].setpoint_after == (1.0, 0.0, 0.0)
        and back[3].new is LinkState.LOST
        and back[4].console == "bench"
    )
    (unknown,) = decode_events(b'[{"kind": "from_the_future", "time_s": 3, "vehicle_id": "cf1", "reason": "new", "x": 1}]')
    assert isinstance(unknown, UnknownEvent) and unknown.remote_kind == "from_the_future" and unknown.fields == {"x": 1}
    with pytest.raises(WireError, match="event: expected a mapping"):
        decode_events(b"[1]")


def test_the_run_summary_comes_back_whole():
    summary = RunSummary(
        mission="m", algorithm="ffpso-grav", vehicles=5, outcome=Outcome.TIMEOUT, steps=15, mission_time_s=9.5, goals_total=2,
        steps_to_goal=[7], crashes=0, min_separation_m=0.61, interventions_by_rule={Rule.ACCEL_LIMIT: 4},
        events_by_kind={"phase": 7}, tick=TickStats(15, 0, 1.0, 1.0, 2.0, 3.0, 4.0, 1, 120.0, 0), notes=["a note"],
    )  # fmt: skip
    back = decode_summary(encode_summary(summary))
    assert back == summary
    assert back.format() == summary.format()
    with pytest.raises(WireError, match="end: "):
        decode_summary(b'{"mission": "m"}')
