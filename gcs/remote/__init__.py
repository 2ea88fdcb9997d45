"""A console from elsewhere: the GCS's state published on Zenoh, and a console link that reads it.

- :mod:`gcs.remote.keys`: the key expressions under ``<prefix>/<mission>``.
- :mod:`gcs.remote.encode` / :mod:`gcs.remote.decode`: compact JSON for states, progress, events and the end, and back.
- :mod:`gcs.remote.publisher`: the mission's side, off the tick's critical path.
- :mod:`gcs.remote.access`: who may command (Zenoh access control from the operators).
- :mod:`gcs.remote.server`: the publisher and the command queryable on one session.
- :mod:`gcs.remote.link`: the console's side (``flysafe ui --connect``).
"""
