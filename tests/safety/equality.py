"""Random swarms flown through the candidate-pair supervisor and the dense reference side by side."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.config.models import ArenaConfig, BreachAction, LinkAction
from gcs.safety import Supervisor

from . import dense_reference
from .builders import make_safety, snapshot


@dataclass(frozen=True)
class Case:
    """One random flight: the settings, and the swarm's first tick."""

    sparse: Supervisor
    dense: dense_reference.Supervisor
    positions_m: np.ndarray
    velocities_mps: np.ndarray
    airborne: np.ndarray
    link_ok: np.ndarray
    pose_age_s: np.ndarray
    battery_v_per_cell: np.ndarray
    link_quality: np.ndarray


def random_case(rng: np.random.Generator, count: int, *, crowding: float) -> Case:
    """A swarm of ``count`` vehicles; ``crowding`` scales the density (1: about one vehicle per 2 m^3)."""
    period_s = float(rng.choice([0.05, 0.1, 0.25]))
    radius_m = float(rng.uniform(0.1, 0.6))
    vertical_m = float(rng.uniform(0.3, 1.5))
    safety = make_safety(
        max_speed_mps=float(rng.uniform(0.3, 3.0)),
        max_accel_mps2=float(rng.uniform(0.5, 20.0)),
        geofence_margin_m=float(rng.uniform(0.0, 0.3)),
        return_speed_mps=float(rng.uniform(0.1, 1.0)),
        breach_action=list(BreachAction)[int(rng.integers(len(BreachAction)))],
        floor_m=float(rng.uniform(0.0, 0.3)),
        downdraft={"enabled": bool(rng.random() < 0.9), "radius_m": radius_m, "vertical_m": vertical_m},
        battery={"low_for_s": float(rng.uniform(0.0, 1.0))},
        link={"degraded_for_s": float(rng.uniform(0.0, 0.5)), "degraded_action": list(LinkAction)[int(rng.integers(len(LinkAction)))]},
    )
    volume_m3 = 2.0 * count / crowding
    height_m = float(np.clip(volume_m3 ** (1 / 3), 1.5, 4.0))
    side_m = max(float(np.sqrt(volume_m3 / height_m)), 1.5)
    arena = ArenaConfig(min_m=(0.0, 0.0, 0.0), max_m=(side_m, side_m, height_m))
    separation_m = float(rng.uniform(0.2, 1.0))
    options = {
        "separation_hysteresis_m": float(rng.uniform(0.0, 0.1)),
        "max_fixup_rounds": int(rng.integers(1, 9)),
        "projection_iterations": int(rng.integers(0, 7)),
    }
    if rng.random() < 0.5:
        options["escape_speed_mps"] = float(rng.uniform(0.1, 1.5))
    # the reference predates the separation guard: compare with the guard switched off
    sparse = Supervisor(safety, arena, period_s, separation_m, separation_guard=False, **options)
    dense = dense_reference.Supervisor(safety, arena, period_s, separation_m, **options)

    low, high = np.array(arena.min_m), np.array(arena.max_m)
    positions = low + rng.random((count, 3)) * (high - low)
    if rng.random() < 0.5:  # some stacked pairs: one vehicle just under another
        stacked = rng.random(count) < 0.3
        donors = rng.integers(0, count, count)
        drop = rng.uniform(0.05, vertical_m, count)
        offset = rng.normal(0.0, radius_m / 2.0, (count, 2))
        under = positions[donors] - np.column_stack([-offset, drop])
        positions = np.where(stacked[:, None], under, positions)
    velocities = rng.normal(0.0, 0.5, (count, 3))
    link_ok = rng.random(count) < 0.92
    # a few link-lost vehicles drifting fast, each predicted to end up just over or under another one
    aimed = rng.random(count) < 0.08
    targets = rng.integers(0, count, count)
    landing = positions[targets] + np.column_stack([rng.normal(0.0, radius_m, (count, 2)), rng.uniform(-vertical_m, vertical_m, count)])
    velocities = np.where(aimed[:, None], (landing - positions) / period_s, velocities)
    link_ok &= ~aimed
    positions[rng.random(count) < 0.03] = np.nan  # never seen
    return Case(
        sparse=sparse,
        dense=dense,
        positions_m=positions,
        velocities_mps=velocities,
        airborne=rng.random(count) < 0.9,
        link_ok=link_ok,
        pose_age_s=np.where(rng.random(count) < 0.05, rng.uniform(0.0, 3.0, count), 0.0),
        battery_v_per_cell=np.where(rng.random(count) < 0.2, np.nan, rng.uniform(3.4, 4.2, count)),
        link_quality=np.where(rng.random(count) < 0.2, np.nan, rng.uniform(0.3, 1.0, count)),
    )


def assert_same_decision(sparse, dense) -> None:
    np.testing.assert_array_equal(sparse.setpoints_mps, dense.setpoints_mps)
    np.testing.assert_array_equal(sparse.commands, dense.commands)
    assert sparse.events == dense.events
    assert_same_state(sparse.state, dense.state)


def assert_same_state(sparse, dense) -> None:
    count = sparse.vehicle_count
    first, second = sparse.close_pair_indices()
    close = np.zeros((count, count), dtype=bool)
    close[first, second] = close[second, first] = True
    np.testing.assert_array_equal(close, dense.close_pairs)
    assert np.all(np.diff(sparse.close_pairs) > 0), "close pair keys are sorted and unique"
    assert sparse.min_separation_m == dense.min_separation_m
    assert dict(sparse.intervention_counts) == dict(dense.intervention_counts)
    for name in (
        "setpoints_mps",
        "latched_commands",
        "breached",
        "pose_stale",
        "link_lost",
        "last_pose_time_s",
        "last_positions_m",
        "malformed",
        "pose_braked",
        "battery_low_since_s",
        "battery_alarm",
        "link_low_since_s",
        "link_degraded",
    ):
        np.testing.assert_array_equal(getattr(sparse, name), getattr(dense, name), err_msg=name)
    assert sparse.dropped_inputs == dense.dropped_inputs
    assert sparse.operator_mode == dense.operator_mode


def fly_both(case: Case, rng: np.random.Generator, ticks: int, desired_scale_mps: float = 2.0) -> int:
    """Fly ``ticks`` ticks through both supervisors, checking every decision; returns the vehicle count."""
    count = case.positions_m.shape[0]
    sparse_state = case.sparse.initial_state(count)
    dense_state = case.dense.initial_state(count)
    positions = case.positions_m.copy()
    velocities = case.velocities_mps.copy()
    period_s = case.sparse.period_s
    for tick in range(ticks):
        shot = snapshot(
            positions,
            time_s=tick * period_s,
            velocities_mps=velocities,
            pose_age_s=case.pose_age_s,
            link_ok=case.link_ok,
            airborne=case.airborne,
            battery_v_per_cell=case.battery_v_per_cell - 0.02 * tick,  # draining: some cross low, a few critical
            link_quality=np.clip(case.link_quality + rng.normal(0.0, 0.2, count), 0.0, 1.0),
        )
        desired = rng.normal(0.0, desired_scale_mps, (count, 3))
        sparse = case.sparse.filter(shot, desired, sparse_state)
        dense = case.dense.filter(shot, desired, dense_state)
        assert_same_decision(sparse, dense)
        sparse_state, dense_state = sparse.state, dense.state
        flying = sparse.commands == 0
        velocities = np.where(flying[:, None], sparse.setpoints_mps, velocities) + rng.normal(0.0, 0.05, (count, 3))
        positions = positions + velocities * period_s
    return count
