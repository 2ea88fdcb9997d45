"""Topics of the flight log and the JSON Schema of each topic's messages.

The schemas travel inside the MCAP file (schema encoding ``jsonschema``), so
a reader that knows nothing of this project still knows the fields. The
Foxglove topics (:data:`FOXGLOVE_TOPICS`) carry Foxglove's well-known
protobuf schemas, declared in :mod:`gcs.foxglove.channels`.
"""

from __future__ import annotations

import json
from typing import Any

from gcs.foxglove.topics import METRICS_TOPIC, POSES_TOPIC, SCENE_TOPIC

FORMAT_NAME = "flysafe-flight-log"
FORMAT_VERSION = 1
"""Bumped when a message changes in a way old readers would misread."""

METADATA_NAME = "flysafe"
"""Name of the MCAP metadata record that identifies a FlySafe log."""

MESSAGE_ENCODING = "json"
SCHEMA_ENCODING = "jsonschema"

MISSION_TOPIC = "/flysafe/mission"
TICK_TOPIC = "/flysafe/tick"
EVENT_TOPIC = "/flysafe/event"
SUMMARY_TOPIC = "/flysafe/summary"

FOXGLOVE_TOPICS: tuple[str, ...] = (SCENE_TOPIC, POSES_TOPIC, METRICS_TOPIC)
"""Written beside the topics above for Foxglove's panels (:mod:`gcs.foxglove`); readers of this
package skip them. Their schemas are Foxglove's own (protobuf) and ``flysafe.Metrics`` (JSON)."""

_DRAFT = "https://json-schema.org/draft/2020-12/schema"

_NUMBER_OR_NULL: dict[str, Any] = {"type": ["number", "null"], "description": "null stands for NaN (not available)"}


def _vector(description: str) -> dict[str, Any]:
    return {
        "type": "object",
        "description": description,
        "properties": dict.fromkeys(("x", "y", "z"), _NUMBER_OR_NULL),
        "required": ["x", "y", "z"],
    }


MISSION_SCHEMA: dict[str, Any] = {
    "$schema": _DRAFT,
    "title": "flysafe.Mission",
    "description": "The validated mission configuration (the mission file with every default filled in).",
    "type": "object",
    "required": ["name", "seed", "arena", "vehicles", "goals"],
    "additionalProperties": True,
}

TICK_SCHEMA: dict[str, Any] = {
    "$schema": _DRAFT,
    "title": "flysafe.Tick",
    "description": "One tick of the mission loop. Positions and velocities are world ENU (x east, y north, z up), SI units.",
    "type": "object",
    "required": [
        "time_s",
        "step",
        "phase",
        "goal_index",
        "tick_duration_s",
        "global_best_position_m",
        "global_best_fitness",
        "vehicles",
    ],
    "properties": {
        "time_s": {**_NUMBER_OR_NULL, "description": "mission clock time, seconds"},
        "step": {"type": "integer", "description": "loop step counter, from 0"},
        "phase": {"type": "string", "description": "mission phase"},
        "goal_index": {"type": "integer", "description": "index of the goal being searched for"},
        "tick_duration_s": {**_NUMBER_OR_NULL, "description": "computation time of the tick, seconds"},
        "global_best_position_m": _vector("the swarm's best position so far, metres"),
        "global_best_fitness": {**_NUMBER_OR_NULL, "description": "fitness of the global best"},
        "vehicles": {
            "type": "array",
            "items": {
                "type": "object",
                "required": [
                    "id",
                    "position_m",
                    "velocity_mps",
                    "setpoint_desired_mps",
                    "setpoint_filtered_mps",
                    "command",
                    "fitness",
                    "personal_best_position_m",
                    "personal_best_fitness",
                ],
                "properties": {
                    "id": {"type": "string"},
                    "position_m": _vector("position, metres"),
                    "velocity_mps": _vector("velocity, metres per second"),
                    "setpoint_desired_mps": _vector("the algorithm's velocity, metres per second"),
                    "setpoint_filtered_mps": _vector("the velocity after the safety supervisor, metres per second"),
                    "command": {"type": "integer", "description": "the safety supervisor's Command value"},
                    "fitness": {**_NUMBER_OR_NULL, "description": "negative distance to the goal, metres"},
                    "personal_best_position_m": _vector("the vehicle's best position so far, metres"),
                    "personal_best_fitness": {**_NUMBER_OR_NULL, "description": "fitness of the personal best"},
                },
            },
        },
    },
}

EVENT_SCHEMA: dict[str, Any] = {
    "$schema": _DRAFT,
    "title": "flysafe.Event",
    "description": "A link change, vehicle message, failsafe, safety intervention or operator action. Fields beyond these depend on kind.",
    "type": "object",
    "required": ["kind", "time_s", "vehicle_id", "reason"],
    "properties": {
        "kind": {"type": "string", "description": "event type, e.g. link_changed, failsafe, command"},
        "time_s": {**_NUMBER_OR_NULL, "description": "mission clock time, seconds"},
        "vehicle_id": {"type": ["string", "null"], "description": "null for swarm-wide events"},
        "reason": {"type": "string"},
    },
    "additionalProperties": True,
}

SUMMARY_SCHEMA: dict[str, Any] = {
    "$schema": _DRAFT,
    "title": "flysafe.Summary",
    "description": "The mission's outcome, written once at the end (steps, goals found, collisions, ...).",
    "type": "object",
    "additionalProperties": True,
}

TOPIC_SCHEMAS: dict[str, dict[str, Any]] = {
    MISSION_TOPIC: MISSION_SCHEMA,
    TICK_TOPIC: TICK_SCHEMA,
    EVENT_TOPIC: EVENT_SCHEMA,
    SUMMARY_TOPIC: SUMMARY_SCHEMA,
}


def schema_bytes(schema: dict[str, Any]) -> bytes:
    """The schema as the UTF-8 JSON stored in the MCAP schema record."""
    return json.dumps(schema, sort_keys=True).encode("utf-8")
