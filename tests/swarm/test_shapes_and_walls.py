"""Shape errors instead of silent broadcasting; the velocity memory at walls; per-step gains."""

import numpy as np
import pytest

from gcs.swarm.params import LAB_PRESET, SIMULATION_PRESET, AlgorithmName
from gcs.swarm.update import (
    SwarmShapeError,
    next_velocity,
    pso_velocity,
    wall_velocity_memory,
)


def test_a_per_agent_global_best_raises_instead_of_broadcasting_to_n_n_3():
    x = np.zeros((4, 3))
    r = np.ones((4, 3))
    with pytest.raises(SwarmShapeError, match=r"global_best_m must be one point per swarm \(3,\), got \(4, 3\)"):
        pso_velocity(x, x, x, x, r, r, SIMULATION_PRESET)
    with pytest.raises(SwarmShapeError, match="personal_best_m"):
        next_velocity(AlgorithmName.PSO, x, x, np.zeros((4, 1, 3)), np.zeros(3), SIMULATION_PRESET, np.random.default_rng(0))
    with pytest.raises(SwarmShapeError, match="velocity_mps"):
        next_velocity(AlgorithmName.PSO, np.zeros((3, 3)), x, x, np.zeros(3), SIMULATION_PRESET, np.random.default_rng(0))
    batch = np.zeros((2, 4, 3))
    with pytest.raises(SwarmShapeError, match=r"\(2, 3\)"):
        next_velocity(AlgorithmName.PSO, batch, batch, batch, np.zeros((2, 4, 3)), SIMULATION_PRESET, np.random.default_rng(0))


def test_wall_memory_drops_only_the_component_a_wall_stopped():
    low, high = np.zeros(3), np.array([10.0, 10.0, 5.0])
    position = np.array([[0.0, 4.0, 5.0], [3.0, 10.0, 2.0], [5.0, 5.0, 2.5]])
    command = np.array([[-1.0, 0.5, 0.3], [0.2, -0.4, 0.1], [-1.0, 1.0, 1.0]])
    memory = wall_velocity_memory(command, position, low, high)
    # Agent 0: at x = 0 pushing out (dropped), at z = 5 pushing up (dropped), y kept.
    np.testing.assert_allclose(memory[0], [0.0, 0.5, 0.0])
    # Agent 1: at y = 10 but moving back in: nothing dropped.
    np.testing.assert_allclose(memory[1], command[1])
    np.testing.assert_allclose(memory[2], command[2])
    with pytest.raises(SwarmShapeError):
        wall_velocity_memory(command[:2], position, low, high)


def test_an_agent_at_a_wall_is_not_pinned_by_its_memory():
    """PSO with omega = 1 and no pull: the remembered push into the wall is gone after one step."""
    low, high = np.zeros(3), np.full(3, 10.0)
    x = np.array([[0.0, 5.0, 5.0]])
    v = np.array([[-1.0, 0.0, 0.0]])
    params = SIMULATION_PRESET.with_changes(theta1=0.0, theta2=0.0)
    pinned = next_velocity(AlgorithmName.PSO, v, x, x, x[0], params, np.random.default_rng(0))
    assert pinned[0, 0] == -1.0  # the old memory keeps pushing into the wall
    memory = wall_velocity_memory(pinned, np.clip(x + pinned * 0.1, low, high), low, high)
    freed = next_velocity(AlgorithmName.PSO, memory, x, x, x[0], params, np.random.default_rng(0))
    assert freed[0, 0] == 0.0


def test_per_step_gains_scale_thetas_by_the_rate():
    scaled = LAB_PRESET.from_per_step(10.0)
    assert (scaled.theta1, scaled.theta2, scaled.theta3) == (10.0, 10.0, 10.0)
    assert scaled.omega == LAB_PRESET.omega and scaled.safety_distance_m == LAB_PRESET.safety_distance_m
    with pytest.raises(ValueError, match="rate_hz"):
        LAB_PRESET.from_per_step(0.0)


def test_the_reflecting_rule_turns_the_blocked_component_back_into_the_room():
    low, high = np.zeros(3), np.array([10.0, 10.0, 5.0])
    position = np.array([[0.0, 4.0, 5.0], [3.0, 10.0, 2.0]])
    command = np.array([[-1.0, 0.5, 0.3], [0.2, -0.4, 0.1]])
    memory = wall_velocity_memory(command, position, low, high, reflect=True)
    np.testing.assert_array_equal(memory[0], [1.0, 0.5, -0.3])
    np.testing.assert_array_equal(memory[1], command[1])  # moving back in already: kept
