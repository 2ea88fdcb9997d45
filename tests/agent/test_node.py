"""One agent's logic without a network: gossip from received states, latency, injected loss, local safety rules."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gcs.agent.messages import AgentCommand, StateMessage
from gcs.agent.node import AgentNode
from gcs.config.loader import load_mission
from gcs.config.models import MissionConfig

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sim-decentralised.yaml"
DT_S = 0.1


def _config(**network: object) -> MissionConfig:
    config = load_mission(EXAMPLE)
    settings = config.algorithm.decentralised.model_copy(update=network)
    return config.model_copy(update={"algorithm": config.algorithm.model_copy(update={"decentralised": settings})})


def _state(sender: int, step: int, position: tuple[float, float, float], fitness: float) -> bytes:
    at = np.array(position)
    return StateMessage(sender, step, step * DT_S, 0, at, np.zeros(3), at, fitness, at, fitness).encode()


def _tick(node: AgentNode, step: int, position=(1.0, 1.0, 1.0), fitness: float = -3.0):
    return node.tick(step, step * DT_S, 0, np.array(position), np.zeros(3), fitness)


def test_a_heard_better_best_becomes_the_view_the_step_after() -> None:
    node = AgentNode(_config(), "sim1")
    _tick(node, 0)
    node.receive(_state(1, 0, (4.0, 3.0, 1.5), -0.1))
    state, setpoint = _tick(node, 1)
    assert state.view_fitness == -0.1 and list(state.view_best_m) == [4.0, 3.0, 1.5]
    assert setpoint.heard == 1 and setpoint.command is AgentCommand.FLY
    assert setpoint.velocity_mps[0] > 0.0, "pulled towards the heard best"


def test_a_state_of_the_same_step_waits_for_the_next() -> None:
    node = AgentNode(_config(), "sim1")
    node.receive(_state(1, 3, (4.0, 3.0, 1.5), -0.1))
    assert _tick(node, 3)[0].view_fitness == -3.0
    assert _tick(node, 4)[0].view_fitness == -0.1


def test_latency_holds_a_state_until_it_is_due() -> None:
    node = AgentNode(_config(latency_ms=200.0), "sim1")
    node.receive(_state(1, 0, (4.0, 3.0, 1.5), -0.1))
    assert _tick(node, 1)[0].view_fitness == -3.0
    assert _tick(node, 2)[0].view_fitness == -0.1


def test_partitions_and_loss_drop_states_and_are_counted() -> None:
    node = AgentNode(_config(partitions=[["sim1"]]), "sim1")
    node.receive(_state(1, 0, (4.0, 3.0, 1.5), -0.1))
    assert node.counters.injected_drops == 1 and _tick(node, 1)[0].view_fitness == -3.0
    lossy = AgentNode(_config(loss=1.0), "sim1")
    lossy.receive(_state(1, 0, (4.0, 3.0, 1.5), -0.1))
    assert lossy.counters.injected_drops == 1


def test_malformed_payloads_are_counted_and_dropped() -> None:
    node = AgentNode(_config(), "sim1")
    node.receive(b"\x01\x02garbage")
    node.receive(_state(9, 0, (1.0, 1.0, 1.0), 0.0))  # no such vehicle
    node.receive(_state(2, 0, (1.0, 1.0, 1.0), 0.0), "flysafe/agents/sim2/state")  # sim3's index on sim2's key
    assert node.counters.malformed == 3 and node.counters.received == 0
    node.receive(_state(1, 0, (1.0, 1.0, 1.0), 0.0), "flysafe/agents/sim2/state")
    assert node.counters.received == 1


def test_stale_neighbours_are_dropped_from_the_field() -> None:
    node = AgentNode(_config(staleness_s=0.5), "sim1")
    node.receive(_state(1, 0, (1.1, 1.0, 1.0), -5.0))
    assert _tick(node, 1)[1].heard == 1
    setpoint = _tick(node, 20)[1]
    assert setpoint.heard == 0 and setpoint.stale_dropped == 1


def test_the_local_rules_keep_the_vehicle_in_the_fence() -> None:
    """A best heard far outside the fence's reach: the setpoint never leaves the arena's fence box."""
    node = AgentNode(_config(), "sim1")
    _tick(node, 0, position=(5.75, 3.0, 1.0))
    node.receive(_state(1, 0, (5.99, 3.0, 1.0), 10.0))
    setpoint = _tick(node, 1, position=(5.75, 3.0, 1.0))[1]
    fence_x_m = 6.0 - node.config.safety.geofence_margin_m
    assert 5.75 + setpoint.velocity_mps[0] * node.config.period_s <= fence_x_m + 1e-9
