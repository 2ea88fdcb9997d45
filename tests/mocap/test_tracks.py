"""The vectorised per-body table: rounds for repeated bodies, checks and statistics."""

from __future__ import annotations

import numpy as np

from mocap.tracks import ACCEPTED, JUMP, OUT_OF_ORDER, BodyTable

QUAT = np.array([1.0, 0.0, 0.0, 0.0])


def batch(slots, stamps_ns, xs, seqs, receive_s):
    count = len(slots)
    positions = np.zeros((count, 3))
    positions[:, 0] = xs
    return (
        np.array(slots, dtype=np.intp),
        np.array(stamps_ns, dtype=np.int64),
        positions,
        np.tile(QUAT, (count, 1)),
        np.full(count, np.nan),
        np.array(seqs, dtype=np.int64),
        np.array(receive_s, dtype=float),
    )


def table() -> BodyTable:
    t = BodyTable(max_speed_mps=1.0, jump_tolerance_m=0.01, rate_alpha=0.5, capacity=2)
    for _ in range(3):
        t.add()  # slots 1..3, growing past the initial capacity
    return t


def test_repeated_bodies_in_one_batch_are_taken_in_arrival_order():
    t = table()
    ms = 1_000_000
    # slot 1: 0 m, then 0.005 m (fine), then 1 m (jump vs the 0.005 m pose), then 0.015 m (fine vs 0.005 m)
    # slot 2: a pose, then the same stamp again (out of order)
    outcome = t.accept(
        *batch(
            slots=[1, 2, 1, 1, 2, 1],
            stamps_ns=[0, 0, 10 * ms, 20 * ms, 0, 30 * ms],
            xs=[0.0, 5.0, 0.005, 1.0, 5.0, 0.015],
            seqs=[0, 0, 1, 2, 1, 3],
            receive_s=[0.0, 0.0, 0.01, 0.02, 0.03, 0.03],
        )
    )
    assert outcome.tolist() == [ACCEPTED, ACCEPTED, ACCEPTED, JUMP, OUT_OF_ORDER, ACCEPTED]
    assert t.columns.position_m[1, 0] == 0.015 and t.columns.seq[1] == 3
    assert t.columns.accepted[1:4].tolist() == [3, 1, 0] and t.columns.rejected[1:4].tolist() == [1, 1, 0]
    assert t.columns.lost[1] == 1  # seq 2 was refused
    assert t.columns.interval_count[1] == 2  # two intervals between three accepted poses
    np.testing.assert_allclose(t.columns.interval_mean_s[1], 0.5 * 0.01 + 0.5 * 0.02)
    assert not t.columns.has_pose[0] and np.isnan(t.columns.position_m[0]).all() and t.columns.receive_s[0] == -np.inf


def test_latency_sums_and_maxima_with_repeated_slots():
    t = table()
    t.record_latency(np.array([1, 1, 3]), np.array([0.001, 0.003, 0.002]))
    assert t.columns.latency_count[1:4].tolist() == [2, 0, 1]
    np.testing.assert_allclose(t.columns.latency_sum_s[1], 0.004)
    assert t.columns.latency_max_s[1] == 0.003 and t.columns.latency_max_s[3] == 0.002
