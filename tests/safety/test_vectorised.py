import tracemalloc

import numpy as np

from gcs.config.models import ArenaConfig
from gcs.safety import Command
from sim.kernel.neighbours import neighbour_pairs

from .builders import (
    exact_violations,
    make_supervisor,
    snapshot,
    violations_with_margin,
)


def test_a_thousand_vehicles_in_one_tick():
    supervisor = make_supervisor(arena=ArenaConfig(max_m=(40.0, 40.0, 10.0)))
    rng = np.random.default_rng(7)
    count = 1000
    fence = supervisor.fence
    positions = fence.low_m + rng.random((count, 3)) * (fence.high_m - fence.low_m)
    desired = rng.normal(0.0, 2.0, (count, 3))
    link_ok = rng.random(count) > 0.01
    decision = supervisor.filter(snapshot(positions, link_ok=link_ok), desired, supervisor.initial_state(count))

    assert decision.setpoints_mps.shape == (count, 3)
    assert np.all(np.isfinite(decision.setpoints_mps))
    assert np.all(np.linalg.norm(decision.setpoints_mps, axis=1) <= supervisor.safety.max_speed_mps + 1e-9)
    assert np.all(decision.commands[~link_ok] == Command.HOLD)
    after = positions + decision.setpoints_mps * supervisor.period_s
    assert np.all((after >= fence.low_m - 1e-9) & (after <= fence.high_m + 1e-9))
    column = supervisor.safety.downdraft
    created = violations_with_margin(after, column.radius_m, column.vertical_m) & ~exact_violations(
        positions, column.radius_m, column.vertical_m
    )
    assert not created.any()
    close = decision.state.close_pairs
    assert close.ndim == 1 and close.dtype == np.int64 and np.all(np.diff(close) > 0)
    first, second = decision.state.close_pair_indices()
    distances = np.linalg.norm(positions[first] - positions[second], axis=1)
    assert np.all(first < second) and np.all(distances < supervisor.separation_m)
    all_distances = np.linalg.norm(positions[:, None] - positions[None, :], axis=-1)
    assert close.size == int(np.sum(np.triu(all_distances < supervisor.separation_m, k=1)))


def test_ten_thousand_vehicles_in_one_tick_without_pairwise_matrices():
    """One (N, N) float array alone would take 800 MB here; the whole tick stays far below that."""
    count = 10_000
    supervisor = make_supervisor(arena=ArenaConfig(max_m=(101.0, 101.0, 3.6)))
    rng = np.random.default_rng(8)
    positions = np.column_stack([0.5 + rng.random((count, 2)) * 100.0, rng.uniform(1.0, 3.0, count)])
    desired = rng.normal(0.0, 1.0, (count, 3))
    shot = snapshot(positions, velocities_mps=rng.normal(0.0, 0.3, (count, 3)))
    state = supervisor.initial_state(count)
    tracemalloc.start()
    try:
        decision = supervisor.filter(shot, desired, state)
        _, peak_bytes = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak_bytes < 100e6

    assert np.all(np.isfinite(decision.setpoints_mps))
    after = positions + decision.setpoints_mps * supervisor.period_s
    column = supervisor.safety.downdraft
    created = pairs_in_violation(after, column, margin_m=1e-9) - pairs_in_violation(positions, column, margin_m=0.0)
    assert not created


def pairs_in_violation(positions_m, column, margin_m):
    """Pairs (either way round) in violation by more than ``margin_m``, from the simulator's neighbour search."""
    first, second, _ = neighbour_pairs(positions_m, float(np.hypot(column.radius_m, column.vertical_m)))
    offsets = positions_m[first] - positions_m[second]
    horizontal = np.hypot(offsets[:, 0], offsets[:, 1])
    height = np.abs(offsets[:, 2])
    inside = (horizontal < column.radius_m - margin_m) & (height > margin_m) & (height < column.vertical_m - margin_m)
    return set(zip(first[inside].tolist(), second[inside].tolist(), strict=True))
