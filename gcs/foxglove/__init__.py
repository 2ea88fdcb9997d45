"""Foxglove: the mission as a 3D scene, live over Foxglove's WebSocket protocol and in the flight log.

- :mod:`gcs.foxglove.topics`: topic and schema names (no SDK needed to read them).
- :mod:`gcs.foxglove.patch`: protobuf records encoded once, their numbers patched per tick (numpy).
- :mod:`gcs.foxglove.scene`: a tick as a ``foxglove.SceneUpdate`` and a ``foxglove.PosesInFrame``.
- :mod:`gcs.foxglove.metrics`: the per-tick plot message (minimum separation, best fitness).
- :mod:`gcs.foxglove.live`: the WebSocket server fed from the mission's ticks, off the loop's path.

See ``docs/foxglove.md``. This package file imports nothing, so the flight
log writer can use :mod:`gcs.foxglove.scene` without loading the live view.
"""
