"""FlySafe GCS: swarm algorithms, safety supervisor, mission loop, config, flight log, CLI, TUI."""
