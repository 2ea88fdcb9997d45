"""The decentralised model: gossip, partitions, latency, and equivalence with the centralised search."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcs.swarm.decentral import BestView, DecentralSwarm, gossip, heard_pairs
from gcs.swarm.network import NetworkModel, NetworkSetupError, Staleness, message_draw, partitions_of
from gcs.swarm.params import SIMULATION_PRESET, AlgorithmName
from gcs.swarm.search import SwarmSearch
from gcs.swarm.update import force_field

DT_S = 0.1
GOALS = np.array([[3.0, 5.0, 2.5], [7.0, 5.0, 2.5]])


def _line_positions(agents: int, spacing_m: float) -> np.ndarray:
    """Agents on a line along x, ``spacing_m`` apart (one run)."""
    position = np.zeros((1, agents, 3))
    position[0, :, 0] = np.arange(agents) * spacing_m
    return position


def _gossip_rounds(network: NetworkModel, agents: int, rounds: int, best_agent: int = 0) -> list[np.ndarray]:
    """Views' fitness after each round when only ``best_agent`` has a finite personal best."""
    position = _line_positions(agents, 1.0)
    swarm = DecentralSwarm(AlgorithmName.PSO, SIMULATION_PRESET, network, DT_S, np.random.default_rng(0))
    fitness = np.full((1, agents), -10.0)
    fitness[0, best_agent] = 5.0
    seen = []
    for step in range(rounds):
        personal = np.where(np.arange(agents) == best_agent, 5.0, -10.0 - step)[None]  # the others' bests get worse
        swarm.velocities(step, position, np.zeros_like(position), personal, position, np.zeros(1, dtype=int), np.random.default_rng(step))
        assert swarm.view is not None
        seen.append(swarm.view.fitness[0].copy())
    del fitness
    return seen


def test_gossip_spreads_the_best_within_the_diameter() -> None:
    """On a line where each agent hears only its neighbours, the best travels one hop per step."""
    agents = 6
    rounds = _gossip_rounds(NetworkModel(comm_radius_m=1.01), agents, agents)
    for step, fitness in enumerate(rounds):
        informed = fitness == 5.0
        assert informed.sum() == min(agents, step + 2)  # the source, plus one more hop each step
    assert np.all(rounds[agents - 2] == 5.0)  # diameter 5 hops: everyone knows after 5 rounds


def test_a_partition_never_spreads_across() -> None:
    network = NetworkModel(partitions=((0, 1, 2),))
    rounds = _gossip_rounds(network, 6, 20)
    assert np.all(rounds[-1][:3] == 5.0)
    assert np.all(rounds[-1][3:] < 5.0)


def test_latency_delays_the_best_by_whole_steps() -> None:
    network = NetworkModel(latency_s=0.2)
    assert network.delay_steps(DT_S) == 2
    rounds = _gossip_rounds(network, 3, 4)
    assert np.all(rounds[0][1:] < 5.0) and np.all(rounds[1][1:] < 5.0)
    assert np.all(rounds[2] == 5.0)


def test_total_loss_leaves_every_agent_alone() -> None:
    rounds = _gossip_rounds(NetworkModel(loss=1.0), 4, 5)
    assert rounds[-1][0] == 5.0 and np.all(rounds[-1][1:] < 5.0)


def test_gossip_keeps_the_view_on_a_tie_and_takes_a_better_heard_best() -> None:
    view = BestView(np.array([1.0, 1.0]), np.array([[0.0, 0, 0], [1.0, 1, 1]]))
    heard_fitness = np.array([[1.0], [2.0]])
    heard_position = np.array([[[9.0, 9, 9]], [[5.0, 5, 5]]])
    new = gossip(view, np.array([0.0, 0.0]), np.zeros((2, 3)), heard_fitness, heard_position, np.ones((2, 1), dtype=bool))
    np.testing.assert_array_equal(new.fitness, [1.0, 2.0])
    np.testing.assert_array_equal(new.position_m, [[0.0, 0, 0], [5.0, 5, 5]])


def test_stale_neighbours_are_dropped_and_reported() -> None:
    age = np.array([0.1, 0.5, 2.0, np.inf])
    staleness = Staleness.of(age, np.isfinite(age), bound_s=1.0)
    assert staleness.used == 2 and staleness.dropped == 1
    assert staleness.max_s == pytest.approx(0.5) and staleness.mean_s == pytest.approx(0.3)


def test_heard_pairs_give_the_centralised_field_when_everyone_is_heard() -> None:
    rng = np.random.default_rng(4)
    position = rng.uniform(0.0, 0.6, (2, 5, 3))
    everyone = np.broadcast_to(position[:, None, :, :], (2, 5, 5, 3))
    usable = np.broadcast_to(~np.eye(5, dtype=bool), (2, 5, 5))
    index = np.arange(5)
    pairs = heard_pairs(position, everyone, usable, index, index, SIMULATION_PRESET.safety_distance_m)
    for algorithm in (AlgorithmName.FFPSO_LIN, AlgorithmName.FFPSO_GRAV):
        central = force_field(algorithm, position, SIMULATION_PRESET)
        mine = force_field(algorithm, position[..., None, :], SIMULATION_PRESET, pairs)[..., 0, :]
        np.testing.assert_allclose(mine, central, atol=1e-12)


def test_an_agent_with_no_neighbours_has_no_pairs() -> None:
    pairs = heard_pairs(np.zeros((1, 3)), np.zeros((1, 0, 3)), np.zeros((1, 0), dtype=bool), np.array([0]), np.zeros(0, dtype=int), 0.4)
    assert len(pairs.first) == 0 and pairs.agent_shape == (1, 1)


def test_coincident_heard_neighbours_are_pushed_apart() -> None:
    position = np.zeros((2, 3))
    pairs = heard_pairs(position, np.zeros((2, 1, 3)), np.ones((2, 1), dtype=bool), np.array([0, 1]), np.array([[1], [0]]), 0.4)
    np.testing.assert_array_equal(pairs.unit, [[1.0, 0, 0], [-1.0, 0, 0]])


@pytest.mark.parametrize("algorithm", list(AlgorithmName))
def test_with_everyone_heard_at_once_the_velocities_are_the_centralised_ones(algorithm: AlgorithmName) -> None:
    """Range inf, no loss, no latency: the same velocities as SwarmSearch for the same random draws."""
    runs, agents, steps = 3, 5, 40
    start = np.random.default_rng(11).uniform([2.0, 4.0, 2.0], [3.0, 5.0, 2.6], (runs, agents, 3))
    central = SwarmSearch(algorithm, SIMULATION_PRESET, GOALS, 0.25, np.random.default_rng(5), batch_shape=(runs,))
    local = SwarmSearch(algorithm, SIMULATION_PRESET, GOALS, 0.25, np.random.default_rng(99), batch_shape=(runs,))
    model = DecentralSwarm(algorithm, SIMULATION_PRESET, NetworkModel(), DT_S, np.random.default_rng(0))
    rng = np.random.default_rng(5)
    position_c, position_d = start.copy(), start.copy()
    velocity_c, velocity_d = np.zeros_like(start), np.zeros_like(start)
    for step in range(steps):
        central.observe(step, position_c)
        observed = local.observe(step, position_d)
        velocity_c = central.desired_velocity(position_c, velocity_c)
        velocity_d = model.velocities(
            step, position_d, velocity_d, observed.bests.personal_fitness, observed.bests.personal_position_m, observed.goal_index, rng
        )
        np.testing.assert_allclose(velocity_d, velocity_c, rtol=0, atol=1e-9)
        assert model.view is not None and central.bests is not None
        np.testing.assert_allclose(model.view.position_m, np.broadcast_to(central.bests.global_position_m[:, None], (runs, agents, 3)))
        position_c = position_c + velocity_c * DT_S
        position_d = position_d + velocity_d * DT_S
    assert model.counters.sent == runs * agents * steps
    assert model.counters.delivered == runs * agents * (agents - 1) * steps


def test_network_settings_are_checked() -> None:
    with pytest.raises(NetworkSetupError, match="loss"):
        NetworkModel(loss=1.5)
    with pytest.raises(NetworkSetupError, match="latency_s"):
        NetworkModel(latency_s=-1.0)
    with pytest.raises(NetworkSetupError, match="more than one group"):
        NetworkModel(partitions=((0, 1), (1, 2)))
    with pytest.raises(NetworkSetupError, match="unknown vehicle ids"):
        partitions_of([["a", "z"]], ["a", "b"])
    assert partitions_of([["b"], ["a"]], ["a", "b"]) == ((1,), (0,))
    assert NetworkModel(latency_s=0.05).delay_steps(DT_S) == 1
    assert NetworkModel().delay_steps(DT_S) == 0
    assert math.isinf(NetworkModel().comm_radius_m)


def test_one_kept_message_follows_range_partition_and_loss() -> None:
    network = NetworkModel(comm_radius_m=2.0, partitions=((0,),), loss=0.5)
    assert network.keep(0.7, 1, 2, 1.0)
    assert not network.keep(0.2, 1, 2, 1.0)
    assert not network.keep(0.7, 1, 2, 3.0)
    assert not network.keep(0.7, 0, 2, 1.0)
    assert message_draw(1, 2, 3, 4) == message_draw(1, 2, 3, 4) != message_draw(1, 2, 3, 5)
