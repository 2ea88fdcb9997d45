import json

import numpy as np

from gcs.config.models import BreachAction
from gcs.safety import (
    GeofenceBreach,
    LinkLostEvent,
    LinkRestored,
    MalformedInput,
    OperatorAction,
    PoseRecovered,
    PoseStale,
    SafetyIntervention,
    SeparationWarning,
)
from gcs.safety.events import as_vector3
from gcs.safety.rules import Rule

EVENTS = [
    SafetyIntervention(
        1.0, "a", "speed", rule=Rule.SPEED_LIMIT, setpoint_before=as_vector3(np.array([2.0, 0.0, 0.0])), setpoint_after=(1.0, 0.0, 0.0)
    ),
    GeofenceBreach(1.0, "a", "out", position_m=(4.0, 1.0, 1.0), action=BreachAction.RETURN),
    SeparationWarning(1.0, "a", "close", other_id="b", distance_m=0.3),
    PoseStale(1.0, "a", "old", age_s=0.7, action="hold"),
    PoseRecovered(1.0, "a", "fresh", age_s=0.0),
    LinkLostEvent(1.0, "a", "lost"),
    LinkRestored(1.0, "a", "back"),
    OperatorAction(1.0, None, "operator", action="land_all", vehicle_ids=("a", "b")),
    MalformedInput(1.0, "a", "bad", fields=("desired",)),
]


def test_every_event_kind_serialises_to_strict_json():
    kinds = set()
    for event in EVENTS:
        record = event.to_record()
        text = json.dumps(record, allow_nan=False)
        assert json.loads(text)["kind"] == event.kind
        kinds.add(event.kind)
    assert len(kinds) == len(EVENTS)


def test_records_carry_plain_values():
    record = EVENTS[1].to_record()
    assert record == {
        "kind": "geofence_breach",
        "time_s": 1.0,
        "vehicle_id": "a",
        "reason": "out",
        "position_m": [4.0, 1.0, 1.0],
        "action": "return",
    }


def test_a_rule_is_recorded_by_its_plain_name():
    record = EVENTS[0].to_record()
    assert record["rule"] == "speed_limit" and type(record["rule"]) is str
    assert json.loads(json.dumps(record))["rule"] == "speed_limit"


def test_events_compare_by_value():
    first = SafetyIntervention(1.0, "a", "x", rule=Rule.GEOFENCE, setpoint_before=(1.0, 0.0, 0.0), setpoint_after=(0.0, 0.0, 0.0))
    second = SafetyIntervention(1.0, "a", "x", rule=Rule.GEOFENCE, setpoint_before=(1.0, 0.0, 0.0), setpoint_after=(0.0, 0.0, 0.0))
    assert first == second and hash(first) == hash(second)
