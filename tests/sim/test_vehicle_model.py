"""The velocity models: bounds, convergence, shapes, the registry."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from sim.errors import SimConfigError
from sim.vehicle_model import (
    VEHICLE_MODELS,
    MultirotorParams,
    step_velocity,
    step_velocity_first_order,
    velocity_model,
)

PARAMS = MultirotorParams(max_speed_mps=2.0, max_accel_mps2=5.0, tau_s=0.2)
finite_vectors = arrays(float, (4, 3), elements=st.floats(-10.0, 10.0, allow_nan=False))


@settings(max_examples=200, deadline=None)
@given(v=finite_vectors, v_cmd=finite_vectors, dt_s=st.floats(1e-4, 0.5))
def test_first_order_respects_speed_and_acceleration_bounds(v: np.ndarray, v_cmd: np.ndarray, dt_s: float) -> None:
    v_start = np.clip(v, -1.0, 1.0)  # a state the controller can be in: within max speed
    v_next = step_velocity_first_order(v_start, v_cmd, dt_s, PARAMS)
    assert np.all(np.linalg.norm(v_next, axis=-1) <= PARAMS.max_speed_mps + 1e-9)
    assert np.all(np.linalg.norm(v_next - v_start, axis=-1) <= PARAMS.max_accel_mps2 * dt_s + 1e-9)


def test_first_order_converges_with_its_time_constant() -> None:
    dt_s = 0.001
    v = np.zeros((1, 3))
    target = np.array([[0.2, 0.0, 0.0]])  # small: the acceleration limit stays inactive
    for _ in range(round(PARAMS.tau_s / dt_s)):
        v = step_velocity_first_order(v, target, dt_s, PARAMS)
    assert v[0, 0] == pytest.approx(0.2 * (1 - np.exp(-1)), rel=1e-6)
    for _ in range(round(5 * PARAMS.tau_s / dt_s)):
        v = step_velocity_first_order(v, target, dt_s, PARAMS)
    assert v[0, 0] == pytest.approx(0.2, abs=2e-3)


def test_large_steps_are_acceleration_limited_and_linear() -> None:
    dt_s = 0.01
    v = np.zeros((1, 3))
    target = np.array([[0.0, 1.5, 0.0]])
    history = []
    for _ in range(10):
        v = step_velocity_first_order(v, target, dt_s, PARAMS)
        history.append(v[0, 1])
    assert np.allclose(np.diff(history), PARAMS.max_accel_mps2 * dt_s)


def test_setpoints_beyond_max_speed_are_clipped() -> None:
    v = np.zeros((2, 3))
    target = np.array([[10.0, 0.0, 0.0], [0.0, -3.0, 4.0]])
    for _ in range(500):
        v = step_velocity_first_order(v, target, 0.01, PARAMS)
    assert np.allclose(np.linalg.norm(v, axis=-1), PARAMS.max_speed_mps)
    assert np.allclose(v[1] / np.linalg.norm(v[1]), [0.0, -0.6, 0.8])


def test_stable_for_steps_longer_than_the_time_constant() -> None:
    v = np.zeros((1, 3))
    fast = PARAMS.with_changes(max_accel_mps2=1e6)
    for _ in range(5):
        v = step_velocity_first_order(v, np.array([[1.0, 0.0, 0.0]]), 1.0, fast)
        assert 0.0 <= v[0, 0] <= 1.0


def test_models_are_shape_agnostic_over_runs() -> None:
    rng = np.random.default_rng(4)
    v = rng.uniform(-1, 1, (5, 7, 3))
    v_cmd = rng.uniform(-3, 3, (5, 7, 3))
    for model in VEHICLE_MODELS.values():
        batched = model(v, v_cmd, 0.05, PARAMS)
        assert batched.shape == (5, 7, 3)
        per_run = np.stack([model(v[run], v_cmd[run], 0.05, PARAMS) for run in range(5)])
        assert np.allclose(batched, per_run)


def test_kinematic_model_follows_the_setpoint_at_once() -> None:
    params = PARAMS.with_changes(model="kinematic")
    v = step_velocity(np.zeros((2, 3)), np.array([[0.3, 0.0, 0.0], [0.0, 5.0, 0.0]]), 0.1, params)
    assert np.allclose(v, [[0.3, 0.0, 0.0], [0.0, 2.0, 0.0]])


def test_registry_selects_models_by_name() -> None:
    assert velocity_model("first_order") is step_velocity_first_order
    assert step_velocity(np.zeros((1, 3)), np.ones((1, 3)), 0.01, PARAMS).shape == (1, 3)
    with pytest.raises(SimConfigError, match="unknown vehicle model 'rocket'"):
        velocity_model("rocket")


@pytest.mark.parametrize("field, value", [("max_speed_mps", 0.0), ("tau_s", -1.0), ("max_accel_mps2", float("nan")), ("model", "rocket")])
def test_params_reject_bad_values_naming_the_field(field: str, value: object) -> None:
    with pytest.raises(SimConfigError, match=field if field != "model" else "unknown model"):
        MultirotorParams(**{field: value})
