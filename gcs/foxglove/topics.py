"""The Foxglove topics, the same on the live server and in the flight log."""

from __future__ import annotations

SCENE_TOPIC = "/flysafe/scene"
"""``foxglove.SceneUpdate`` (protobuf): vehicles, downdraft columns, goals, the fence, the global best."""
POSES_TOPIC = "/flysafe/poses"
"""``foxglove.PosesInFrame`` (protobuf): every vehicle's pose, in the order of the channel's ``vehicle_ids``."""
METRICS_TOPIC = "/flysafe/metrics"
"""``flysafe.Metrics`` (JSON): one small message per tick to plot (minimum separation, best fitness)."""

SCENE_SCHEMA = "foxglove.SceneUpdate"
POSES_SCHEMA = "foxglove.PosesInFrame"
METRICS_SCHEMA = "flysafe.Metrics"

WORLD_FRAME = "world"
"""The frame of every entity and pose: the mission's world frame, ENU metres."""

VEHICLE_IDS_METADATA = "vehicle_ids"
"""Channel metadata key of the poses channel: the vehicle ids, comma-separated, in pose order."""
