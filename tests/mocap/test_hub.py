"""The mocap hub without a network: mapping, checks, statistics, and the thread hand-off."""

from __future__ import annotations

import asyncio
import math
import threading

import numpy as np
import pytest

from mocap.errors import RejectReason, SettingsError
from mocap.hub import BATCH_DECODE_MIN, MocapHub, UnknownVehicleError, bodies_from_pairs
from mocap.schema import MocapPose, encode_pose
from sim.kernel.clock import SimClock
from tests.mocap.conftest import raw_pose, wait_until

PREFIX = "flysafe/mocap"
T0_NS = 1_800_000_000_000_000_000
PERIOD_NS = 10_000_000  # 100 Hz


class FakeWall:
    """Unix-epoch time for the hub, moved by hand."""

    def __init__(self, now_ns: int) -> None:
        self.now_ns = now_ns

    def __call__(self) -> int:
        return self.now_ns


def payload(body: str, k: int, position=(0.0, 0.0, 1.0), *, stamp_ns: int | None = None, seq: int | None = None) -> bytes:
    return encode_pose(
        MocapPose(
            body, T0_NS + k * PERIOD_NS if stamp_ns is None else stamp_ns, position, (1.0, 0.0, 0.0, 0.0), 0.9, k if seq is None else seq
        )
    )


def make_hub(bodies=None, **kwargs):
    clock = SimClock()
    wall = FakeWall(T0_NS)
    hub = MocapHub(clock, bodies=bodies, wall_time_ns=wall, **kwargs)
    return hub, clock, wall


def feed(hub: MocapHub, clock: SimClock, wall: FakeWall, items, *, step_s: float = 0.01, latency_ns: int = 1_000_000):
    """One payload per hub-clock step, drained at once (like a loop turn per sample)."""
    for key, data in items:
        clock.advance_to(clock.now_s() + step_s)
        wall.now_ns = int.from_bytes(data[32:40], "little", signed=True) + latency_ns if len(data) == 76 else wall.now_ns
        hub.on_payload(key, data)
        hub.drain()


def test_latest_and_snapshot_arrays_for_mapped_vehicles():
    hub, clock, wall = make_hub({"cf1": "alpha", "cf2": "beta", "cf3": "gamma"})
    feed(hub, clock, wall, [(f"{PREFIX}/cf1", payload("cf1", 0, (1.0, 2.0, 3.0))), (f"{PREFIX}/cf2", payload("cf2", 0, (4.0, 5.0, 6.0)))])
    tracked = hub.latest("alpha")
    assert tracked is not None and tracked.vehicle_id == "alpha" and tracked.pose.body == "cf1"
    assert tracked.pose.position_m == (1.0, 2.0, 3.0) and tracked.pose.quality == pytest.approx(0.9)
    assert hub.latest("gamma") is None
    clock.advance_to(clock.now_s() + 0.5)
    positions, ages = hub.snapshot(["beta", "gamma", "alpha"])
    assert positions.shape == (3, 3) and ages.shape == (3,)
    np.testing.assert_allclose(positions[[0, 2]], [[4, 5, 6], [1, 2, 3]])
    assert np.isnan(positions[1]).all() and ages[1] == math.inf
    np.testing.assert_allclose(ages[[0, 2]], [0.5, 0.51])
    assert hub.age_s("alpha") == pytest.approx(0.51)
    positions[0] = 0.0  # a snapshot is a copy
    assert hub.latest("beta").pose.position_m == (4.0, 5.0, 6.0)
    with pytest.raises(UnknownVehicleError):
        hub.snapshot(["delta"])
    with pytest.raises(UnknownVehicleError):
        hub.latest("delta")


def test_without_a_mapping_every_body_is_its_own_vehicle():
    hub, clock, wall = make_hub()
    assert hub.latest("cf9") is None
    positions, ages = hub.snapshot(["cf9"])
    assert np.isnan(positions).all() and ages[0] == math.inf
    bodies = [f"b{i:02d}" for i in range(20)]  # grows the slot arrays
    feed(hub, clock, wall, [(f"{PREFIX}/{b}", payload(b, 0, (i, 0.0, 1.0))) for i, b in enumerate(bodies)])
    positions, _ = hub.snapshot(bodies[::-1])
    np.testing.assert_allclose(positions[:, 0], np.arange(20)[::-1])
    assert hub.vehicle_ids() == tuple(bodies)


def test_each_rejection_reason_is_counted_and_nothing_raises():
    hub, clock, wall = make_hub({"cf1": "cf1"}, max_speed_mps=2.0, jump_tolerance_m=0.05, future_tolerance_s=0.1)
    key = f"{PREFIX}/cf1"
    feed(hub, clock, wall, [(key, payload("cf1", 0))])
    wall.now_ns = T0_NS + 5 * PERIOD_NS
    cases = [
        (key, b"\x00" * 10),  # bad_size
        (key, raw_pose(magic=b"ZZ")),  # bad_magic
        (key, raw_pose(version=9)),  # bad_version
        (key, raw_pose(flags=0x80)),  # bad_field
        (key, raw_pose(position=(math.nan, 0, 0))),  # non_finite
        (key, raw_pose(quaternion=(0.9, 0, 0, 0))),  # non_unit_quaternion
        (key, raw_pose(stamp_ns=wall.now_ns + 200_000_000)),  # future_timestamp
        (f"{PREFIX}/cf2", payload("cf1", 1)),  # key_mismatch
        (f"{PREFIX}/a/b", payload("cf1", 1)),  # key_mismatch (not a body key)
        (f"{PREFIX}/zz", payload("zz", 1)),  # unknown_body
        (key, payload("cf1", 0)),  # out_of_order (same stamp again)
        (key, payload("cf1", 1, (1.0, 0.0, 1.0))),  # jump: 1 m in 10 ms
    ]
    for item in cases:
        hub.on_payload(*item)
    assert hub.drain() == len(cases)
    counts = hub.rejections
    assert counts == {
        "bad_size": 1,
        "bad_magic": 1,
        "bad_version": 1,
        "bad_field": 1,
        "non_finite": 1,
        "non_unit_quaternion": 1,
        "future_timestamp": 1,
        "key_mismatch": 2,
        "unknown_body": 1,
        "out_of_order": 1,
        "jump": 1,
    }
    assert set(counts) == {reason.value for reason in RejectReason}
    stats = hub.stats()
    assert stats.received == 1 + len(cases) and stats.accepted == 1 and stats.rejected_total == len(cases)
    assert hub.body_stats("cf1").rejected == 2  # out_of_order and jump are charged to the body
    assert hub.latest("cf1").pose.seq == 0


def test_jump_check_allows_plausible_motion_and_measures_from_last_accepted_pose():
    hub, clock, wall = make_hub(max_speed_mps=2.0, jump_tolerance_m=0.05)
    key = f"{PREFIX}/cf1"
    allowed_m = 2.0 * 0.01 + 0.05  # per 10 ms step
    feed(hub, clock, wall, [(key, payload("cf1", 0, (0.0, 0.0, 1.0)))])
    feed(hub, clock, wall, [(key, payload("cf1", 1, (allowed_m * 0.99, 0.0, 1.0)))])
    assert hub.rejections["jump"] == 0
    feed(hub, clock, wall, [(key, payload("cf1", 2, (allowed_m * 0.99 + 0.5, 0.0, 1.0)))])  # glitch
    assert hub.rejections["jump"] == 1
    # Next pose is compared with the last accepted one (k=1), over two periods.
    feed(hub, clock, wall, [(key, payload("cf1", 3, (allowed_m * 0.99 + 0.08, 0.0, 1.0)))])
    assert hub.rejections["jump"] == 1
    assert hub.latest("cf1").pose.seq == 3
    # After a long gap the allowance grows with dt: 1 m after 1 s at 2 m/s is fine.
    feed(hub, clock, wall, [(key, payload("cf1", 103, (1.2, 0.0, 1.0)))])
    assert hub.rejections["jump"] == 1 and hub.latest("cf1").pose.seq == 103


def test_rate_jitter_age_latency_and_loss_statistics():
    hub, clock, wall = make_hub()
    key = f"{PREFIX}/cf1"
    items = [(key, payload("cf1", k)) for k in range(200) if k not in (50, 51, 52)]
    feed(hub, clock, wall, items, step_s=1 / 120, latency_ns=2_000_000)
    clock.advance_to(clock.now_s() + 0.25)
    stats = hub.body_stats("cf1")
    assert stats.accepted == 197 and stats.lost == 3
    assert stats.rate_hz == pytest.approx(120.0, rel=1e-6)
    assert stats.interval_jitter_s == pytest.approx(0.0, abs=1e-9)
    assert stats.age_s == pytest.approx(0.25)
    assert stats.latency_mean_s == pytest.approx(0.002) and stats.latency_max_s == pytest.approx(0.002)
    hub_stats = hub.stats()
    assert hub_stats.latency_p50_s == pytest.approx(0.002, rel=0.02)
    assert hub_stats.latency_p99_s == pytest.approx(0.002, rel=0.02)
    assert hub_stats.bodies[0].body == "cf1"


def test_sequence_wrap_is_not_counted_as_loss():
    hub, clock, wall = make_hub()
    key = f"{PREFIX}/cf1"
    feed(hub, clock, wall, [(key, payload("cf1", k, seq=(2**32 - 2 + k) % 2**32)) for k in range(4)])
    assert hub.body_stats("cf1").lost == 0 and hub.body_stats("cf1").accepted == 4


def test_batched_and_single_decoding_give_the_same_hub_state():
    rng = np.random.default_rng(11)
    items = []
    for k in range(3 * BATCH_DECODE_MIN):
        body = f"cf{k % 3}"
        items.append((f"{PREFIX}/{body}", payload(body, k // 3, (0.001 * k, 0.0, 1.0))))
        if rng.uniform() < 0.2:
            items.append((f"{PREFIX}/{body}", raw_pose(position=(math.nan, 0, 0), name=body.encode())))
        if rng.uniform() < 0.1:
            items.append((f"{PREFIX}/{body}", b"junk"))
    single, _clock_a, wall_a = make_hub()
    batched, _clock_b, wall_b = make_hub()
    wall_a.now_ns = wall_b.now_ns = T0_NS + 10**9
    for key, data in items:
        single.on_payload(key, data)
        single.drain()
    for key, data in items:
        batched.on_payload(key, data)
    assert batched.drain() == len(items) >= BATCH_DECODE_MIN
    assert single.rejections == batched.rejections
    assert single.accepted == batched.accepted == 3 * BATCH_DECODE_MIN
    for vehicle in ("cf0", "cf1", "cf2"):
        assert single.latest(vehicle).pose == batched.latest(vehicle).pose


def test_settings_are_validated():
    clock = SimClock()
    with pytest.raises(SettingsError, match="max_speed_mps"):
        MocapHub(clock, max_speed_mps=0)
    with pytest.raises(SettingsError, match="future_tolerance_s"):
        MocapHub(clock, future_tolerance_s=-1)
    with pytest.raises(SettingsError, match="mapped from both"):
        MocapHub(clock, bodies={"cf1": "v", "cf2": "v"})
    with pytest.raises(ValueError, match="body name"):
        MocapHub(clock, bodies={"bad name": "v"})
    assert bodies_from_pairs(["cf1=alpha", "cf2"]) == {"cf1": "alpha", "cf2": "cf2"}
    with pytest.raises(SettingsError, match="twice"):
        bodies_from_pairs(["cf1", "cf1=x"])


def test_inbox_overflow_is_counted_not_grown():
    hub, _clock, _wall = make_hub(inbox_limit=5)
    for k in range(8):
        hub.on_payload(f"{PREFIX}/cf1", payload("cf1", k))
    assert hub.pending == 5
    hub.drain()
    assert hub.stats().inbox_overflow == 3 and hub.accepted == 5


async def test_thread_hand_off_drains_on_the_loop_without_blocking():
    hub, _clock, wall = make_hub(future_tolerance_s=3600.0)
    wall.now_ns = T0_NS + 10**12
    hub.attach_loop()
    loop_thread = threading.get_ident()
    drain_threads: set[int] = set()
    seen_vehicles: set[str] = set()

    def on_accepted(accepted) -> None:
        drain_threads.add(threading.get_ident())
        assert accepted.positions_m.shape == (len(accepted), 3) and accepted.stamp_ns.shape == (len(accepted),)
        seen_vehicles.update(accepted.vehicle_ids)

    hub.add_listener(on_accepted)
    hub.add_listener(lambda accepted: 1 / 0)  # a failing listener is logged, not fatal
    bodies = [f"cf{i}" for i in range(4)]
    per_body = 500

    def producer(body: str) -> None:
        for k in range(per_body):
            hub.on_payload(f"{PREFIX}/{body}", payload(body, k))

    update = asyncio.ensure_future(hub.wait_for_update())
    await asyncio.sleep(0)  # the waiter is waiting before the first pose
    threads = [threading.Thread(target=producer, args=(body,)) for body in bodies]
    for thread in threads:
        thread.start()
    assert await wait_until(lambda: hub.received == per_body * len(bodies))
    for thread in threads:
        thread.join()
    await asyncio.wait_for(update, timeout=30)
    assert hub.accepted == per_body * len(bodies)
    assert drain_threads == {loop_thread}
    assert seen_vehicles == set(bodies)
    assert all(hub.latest(body).pose.seq == per_body - 1 for body in bodies)
    hub.detach_loop()
    hub.on_payload(f"{PREFIX}/cf0", payload("cf0", per_body))
    await asyncio.sleep(0)
    assert hub.pending == 1  # detached: waits for an explicit drain
    hub.drain()
    assert hub.latest("cf0").pose.seq == per_body


async def test_wait_for_update_wakes_on_accepted_pose_only():
    hub, _clock, wall = make_hub()
    hub.attach_loop()
    waiter = asyncio.ensure_future(hub.wait_for_update())
    hub.on_payload(f"{PREFIX}/cf1", b"bad")
    await asyncio.sleep(0)
    await asyncio.sleep(0)
    assert not waiter.done() and hub.rejections["bad_size"] == 1
    wall.now_ns = T0_NS + PERIOD_NS
    hub.on_payload(f"{PREFIX}/cf1", payload("cf1", 0))
    await asyncio.wait_for(waiter, timeout=30)
    assert hub.latest("cf1") is not None


def test_frame_samples_are_split_into_records_and_checked_one_by_one():
    from mocap.schema import encode_frame, frame_key

    hub, _clock, wall = make_hub({"cf1": "cf1", "cf2": "cf2"})
    wall.now_ns = T0_NS + PERIOD_NS
    key = frame_key(PREFIX, "vicon")
    hub.on_payload(key, encode_frame([payload("cf1", 0), payload("cf2", 0, (3.0, 0.0, 1.0)), payload("zz", 0), raw_pose(version=3)]))
    hub.on_payload(key, b"\0" * 100)  # not whole records: one bad_size
    hub.on_payload(f"{PREFIX}/_frame", payload("cf1", 1))  # not a frame key and not a body key
    hub.drain()
    assert hub.received == 6 and hub.accepted == 2
    assert hub.latest("cf2").pose.position_m == (3.0, 0.0, 1.0)
    counts = {reason: count for reason, count in hub.rejections.items() if count}
    assert counts == {"unknown_body": 1, "bad_version": 1, "bad_size": 1, "key_mismatch": 1}
