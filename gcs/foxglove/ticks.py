"""A tick record as the three Foxglove channels' messages: scene, poses, metrics."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import TYPE_CHECKING

from gcs.config.models import MissionConfig
from gcs.foxglove.metrics import tick_metrics
from gcs.foxglove.scene import SceneEncoder

if TYPE_CHECKING:
    from gcs.log.records import TickRecord

SEARCH_RADIUS_SEPARATIONS = 4.0
"""Large swarms look for their closest pair within this many separation distances."""


@dataclass(frozen=True)
class TickMessages:
    """One tick's messages, encoded, and the tick's time in nanoseconds."""

    time_ns: int
    scene: bytes
    poses: bytes
    metrics: bytes


class TickEncoder:
    """Encodes the tick records of one mission for Foxglove."""

    def __init__(self, config: MissionConfig) -> None:
        self.scene = SceneEncoder(config)
        self.vehicle_ids = self.scene.vehicle_ids
        self._search_radius_m = SEARCH_RADIUS_SEPARATIONS * config.separation_m

    def encode(self, record: TickRecord) -> TickMessages:
        frame = self.scene.encode_tick(record)
        metrics = json.dumps(tick_metrics(record, self._search_radius_m), separators=(",", ":"), allow_nan=False).encode("utf-8")
        return TickMessages(frame.time_ns, frame.scene, frame.poses, metrics)
