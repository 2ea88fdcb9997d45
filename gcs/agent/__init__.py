"""Decentralised FFPSO: one agent process per vehicle (docs/decentralised.md).

- :mod:`gcs.agent.messages`: the wire format (struct, versioned);
- :mod:`gcs.agent.node`: one agent's bests, gossip, velocity and local safety rules (no I/O);
- :mod:`gcs.agent.keys`: the key expressions;
- :mod:`gcs.agent.link`: the Zenoh session, publishers and subscribers;
- :mod:`gcs.agent.process`: the agent process (``python -m gcs.agent``);
- :mod:`gcs.agent.fleet`: the GCS's side: starts the agents, ticks them, collects setpoints, notices a lost one.
"""
