"""The operator's terminal UI: :mod:`gcs.tui.view` (what the operator sees, pushed by the
mission), :mod:`gcs.tui.arena_map` (the top-down map) and :mod:`gcs.tui.app` (the Textual app)."""
