"""Phases, outcomes and rule names are enums in the code and the same plain strings in records and JSON."""

from __future__ import annotations

import json

from gcs.events import MissionEnded, PhaseChanged
from gcs.mission.summary import RunSummary
from gcs.mission.timing import TickStats
from gcs.outcome import Outcome, Phase
from gcs.safety.rules import Rule


def _summary(outcome: Outcome) -> RunSummary:
    return RunSummary(
        mission="m", algorithm="ffpso-grav", vehicles=2, outcome=outcome, steps=10, mission_time_s=1.0, goals_total=2,
        steps_to_goal=[4], crashes=0, min_separation_m=0.5, interventions_by_rule={Rule.GEOFENCE: 3, Rule.SPEED_LIMIT: 1},
        events_by_kind={}, tick=TickStats(10, 0, 1.0, 1.0, 1.0, 1.0, 1.0, 0, 0.0, 0),
    )  # fmt: skip


def test_phase_and_outcome_events_record_the_plain_names():
    phase = PhaseChanged(1.0, None, "phase search", Phase.SEARCH).to_record()
    ended = MissionEnded(2.0, None, "mission timeout", Outcome.TIMEOUT).to_record()
    assert (phase["phase"], ended["outcome"]) == ("search", "timeout")
    assert type(phase["phase"]) is str and type(ended["outcome"]) is str


def test_the_summary_record_and_its_json_keep_the_plain_names():
    record = _summary(Outcome.LINK_LOST).to_record()
    assert record["outcome"] == "link_lost" and type(record["outcome"]) is str
    assert all(type(rule) is str for rule in record["interventions_by_rule"])
    assert json.loads(json.dumps(record, default=str))["interventions_by_rule"] == {"geofence": 3, "speed_limit": 1}


def test_the_printed_summary_names_the_outcome_and_rules_as_written_in_the_log():
    text = _summary(Outcome.SUCCESS).format()
    assert "outcome      success after 10 steps" in text
    assert "geofence 3, speed_limit 1" in text
    assert "Outcome." not in text and "Rule." not in text
