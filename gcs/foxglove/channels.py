"""The Foxglove channels' declarations (topic, schema, encodings), shared by the live server and the log."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

from foxglove.messages import PosesInFrame, SceneUpdate

from gcs.foxglove.metrics import METRICS_JSON_SCHEMA
from gcs.foxglove.topics import METRICS_SCHEMA, METRICS_TOPIC, POSES_SCHEMA, POSES_TOPIC, SCENE_SCHEMA, SCENE_TOPIC, VEHICLE_IDS_METADATA


@dataclass(frozen=True)
class ChannelSpec:
    """One channel as both MCAP and Foxglove's WebSocket protocol describe it."""

    topic: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes
    message_encoding: str
    metadata: dict[str, str] = field(default_factory=dict)


def foxglove_channels(vehicle_ids: tuple[str, ...]) -> tuple[ChannelSpec, ChannelSpec, ChannelSpec]:
    """The scene (protobuf), poses (protobuf) and metrics (JSON) channels of a mission with ``vehicle_ids``."""
    scene_schema, poses_schema = SceneUpdate.get_schema(), PosesInFrame.get_schema()
    if (scene_schema.name, poses_schema.name) != (SCENE_SCHEMA, POSES_SCHEMA):
        raise RuntimeError(f"the Foxglove SDK names its schemas {scene_schema.name!r} and {poses_schema.name!r}")
    return (
        ChannelSpec(SCENE_TOPIC, scene_schema.name, scene_schema.encoding, bytes(scene_schema.data), "protobuf"),
        ChannelSpec(
            POSES_TOPIC,
            poses_schema.name,
            poses_schema.encoding,
            bytes(poses_schema.data),
            "protobuf",
            {VEHICLE_IDS_METADATA: ",".join(vehicle_ids)},
        ),
        ChannelSpec(METRICS_TOPIC, METRICS_SCHEMA, "jsonschema", json.dumps(METRICS_JSON_SCHEMA, sort_keys=True).encode("utf-8"), "json"),
    )
