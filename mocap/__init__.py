"""Motion capture over Zenoh: pose wire format, transport, mocap hub, bridges.

- :mod:`mocap.schema`: the versioned 76-byte pose record, key expressions.
- :mod:`mocap.transport`: Zenoh settings, pose publisher and subscriber.
- :mod:`mocap.hub`: latest pose per body for the mission loop, with checks and statistics.
- :mod:`mocap.bridge`: motion-capture systems (libmotioncapture or the mock) to Zenoh.
- :mod:`mocap.service`: a hub fed by a Zenoh subscriber.
- :mod:`mocap.simulated`: a simulated motion-capture system (true poses in, camera-like poses out).
- :mod:`mocap.meeting`: where that system meets the GCS of a simulated mission.
- :mod:`mocap.shutdown`: a stop a signal handler can request, a teardown bounded in time.

Imports nothing else of the project; ``zenoh`` and ``motioncapture`` only
where they are spoken, lazily.
"""
