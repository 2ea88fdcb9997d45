"""End to end over loopback Zenoh: publisher processes feeding the GCS's hub.

Real sessions on 127.0.0.1 only, explicit endpoints, scouting off. Waits are
bounded polls for real network delivery; nothing asserts a wall-clock time.
"""

from __future__ import annotations

import json
import math
import socket
import time
from pathlib import Path

import numpy as np
import pytest

from mocap.hub import MocapHub
from mocap.schema import MocapPose, encode_pose
from mocap.service import MocapLink
from mocap.transport import ENDPOINT_ENV, ZenohSettings
from sim.kernel.clock import WallClock
from sim.ports import bound_socket
from tests.mocap.conftest import (
    DEADLINE_S,
    raw_pose,
    spawn_module,
    spawn_script,
    wait_process,
    wait_until,
)

RAW_PUBLISHER = Path(__file__).with_name("raw_publisher.py")


async def test_bridge_process_feeds_the_hub_with_plausible_statistics(tmp_path, stop_children):
    hub = MocapHub(WallClock(), bodies={"cf1": "alpha", "cf2": "beta", "cf3": "gamma"})
    async with MocapLink(hub, ZenohSettings(adminspace=True)) as link:
        endpoint = link.endpoints()[0]
        assert endpoint.startswith("tcp/127.0.0.1:")
        stats_path = tmp_path / "bridge.json"
        bridge = spawn_module(
            "mocap.bridge",
            "--system", "mock",
            "--bodies", "cf1,cf2,cf3",
            "--rate-hz", "100",
            "--frames", "150",
            "--connect", endpoint,
            "--wait-subscribers-s", "30",
            "--stats-json", str(stats_path),
        )  # fmt: skip
        stop_children.append(bridge)
        code, _, stderr = await wait_process(bridge)
        assert code == 0, stderr
        sent = json.loads(stats_path.read_text())
        assert sent["published"] == 450 and sent["published_per_body"] == {"cf1": 150, "cf2": 150, "cf3": 150}
        assert await wait_until(lambda: hub.received >= sent["published"])

    stats = hub.stats()
    assert stats.received == stats.accepted == 450, stats.rejected
    assert stats.rejected_total == 0 and stats.inbox_overflow == 0
    by_body = {b.body: b for b in stats.bodies}
    for body in ("cf1", "cf2", "cf3"):
        assert by_body[body].accepted == 150 and by_body[body].lost == 0
        assert 20.0 < by_body[body].rate_hz < 500.0  # about 100 Hz; loose for a loaded machine
        assert by_body[body].interval_jitter_s >= 0.0
        assert 0.0 < by_body[body].latency_mean_s < 5.0
    assert 0.0 < stats.latency_p50_s <= stats.latency_p99_s < 5.0
    positions, ages = hub.snapshot(["alpha", "beta", "gamma"])
    assert np.isfinite(positions).all() and (np.abs(positions[:, :2]) < 3.0).all()
    assert (positions[:, 2] > 0.5).all() and (ages >= 0).all()
    assert hub.latest("beta").pose.seq == 149


async def test_malformed_payloads_from_another_process_are_counted_and_dropped(tmp_path, stop_children):
    prefix = "flysafe/mocap"
    now_ns = time.time_ns()
    good = [encode_pose(MocapPose("cf1", now_ns - (10 - k) * 10_000_000, (0.0, 0.0, 1.0), seq=k)) for k in range(3)]
    items = [
        (f"{prefix}/cf1", good[0]),
        (f"{prefix}/cf1", b""),
        (f"{prefix}/cf1", b"\xff" * 200),
        (f"{prefix}/cf1", raw_pose(magic=b"XX")),
        (f"{prefix}/cf1", raw_pose(version=7)),
        (f"{prefix}/cf1", raw_pose(name_len=40)),
        (f"{prefix}/cf1", raw_pose(stamp_ns=now_ns, position=(math.inf, 0.0, 0.0))),
        (f"{prefix}/cf1", raw_pose(stamp_ns=now_ns, quaternion=(0.5, 0.0, 0.0, 0.0))),
        (f"{prefix}/cf1", raw_pose(stamp_ns=now_ns + 3600 * 10**9)),
        (f"{prefix}/cf2", good[1]),  # payload names cf1
        (f"{prefix}/ghost", encode_pose(MocapPose("ghost", now_ns, (0.0, 0.0, 1.0)))),
        (f"{prefix}/cf1", encode_pose(MocapPose("cf1", now_ns - 50 * 10**9, (0.0, 0.0, 1.0)))),  # older than good[0]
        (f"{prefix}/cf1", encode_pose(MocapPose("cf1", now_ns - 9 * 10_000_000, (30.0, 0.0, 1.0), seq=1))),  # jump
        (f"{prefix}/cf1", good[2]),
    ]
    items_path = tmp_path / "items.json"
    items_path.write_text(json.dumps([{"key": key, "hex": payload.hex()} for key, payload in items]))

    hub = MocapHub(WallClock(), bodies={"cf1": "cf1", "cf2": "cf2"})
    async with MocapLink(hub, ZenohSettings(adminspace=True)) as link:
        publisher = spawn_script(RAW_PUBLISHER, "--connect", link.endpoints()[0], "--items", str(items_path))
        stop_children.append(publisher)
        code, _, stderr = await wait_process(publisher)
        assert code == 0, stderr
        assert await wait_until(lambda: hub.received >= len(items))

    assert hub.received == len(items) and hub.accepted == 2
    assert hub.rejections == {
        "bad_size": 2,
        "bad_magic": 1,
        "bad_version": 1,
        "bad_field": 1,
        "non_finite": 1,
        "non_unit_quaternion": 1,
        "future_timestamp": 1,
        "key_mismatch": 1,
        "unknown_body": 1,
        "out_of_order": 1,
        "jump": 1,
    }
    assert hub.latest("cf1").pose.seq == 2  # the good pose after the garbage still got through
    assert hub.body_stats("cf1").lost == 1  # seq 1 was the refused jump


async def test_frame_batched_bridge_process_feeds_the_hub(tmp_path, stop_children):
    bodies = [f"b{i:02d}" for i in range(20)]
    hub = MocapHub(WallClock(), bodies={b: b for b in bodies})
    async with MocapLink(hub, ZenohSettings(adminspace=True)) as link:
        stats_path = tmp_path / "bridge.json"
        bridge = spawn_module(
            "mocap.bridge",
            "--system", "mock",
            "--bodies", ",".join(bodies),
            "--rate-hz", "100",
            "--frames", "60",
            "--frame-batch",
            "--source-id", "mock1",
            "--connect", link.endpoints()[0],
            "--wait-subscribers-s", "30",
            "--stats-json", str(stats_path),
        )  # fmt: skip
        stop_children.append(bridge)
        code, _, stderr = await wait_process(bridge)
        assert code == 0, stderr
        assert json.loads(stats_path.read_text())["published"] == 1200
        assert await wait_until(lambda: hub.received >= 1200)
    stats = hub.stats()
    assert stats.received == stats.accepted == 1200 and stats.rejected_total == 0
    assert all(b.accepted == 60 and b.lost == 0 for b in stats.bodies)
    positions, _ = hub.snapshot(bodies)
    assert np.isfinite(positions).all()


async def test_link_session_is_shared_and_closed(monkeypatch):
    # the default endpoint, moved to a port of this test's own: another test's bridge may be
    # publishing cf1 on the real default port at the same time (pytest-xdist)
    unused = bound_socket(socket.SOCK_STREAM)
    monkeypatch.setenv(ENDPOINT_ENV, f"tcp/127.0.0.1:{unused.getsockname()[1]}")
    hub = MocapHub(WallClock())
    link = MocapLink(hub)
    with pytest.raises(RuntimeError):
        _ = link.session  # a closed link has no session
    async with link:
        assert link.is_open
        link.session.put("flysafe/mocap/cf1", encode_pose(MocapPose("cf1", time.time_ns(), (0.0, 0.0, 1.0))))
        assert await wait_until(lambda: hub.accepted == 1)
    assert not link.is_open
    unused.close()


def test_simulated_mocap_on_a_taken_port_exits_2_naming_the_endpoint():
    import socket
    import subprocess

    with socket.socket() as squatter:
        squatter.bind(("127.0.0.1", 0))
        squatter.listen()
        endpoint = f"tcp/127.0.0.1:{squatter.getsockname()[1]}"
        process = spawn_module("mocap.simulated", "--listen", endpoint, "--duration-s", "30")
        try:
            _, stderr = process.communicate(timeout=DEADLINE_S)
        except subprocess.TimeoutExpired:
            process.kill()
            _, stderr = process.communicate()
    assert process.returncode == 2, stderr
    assert f"simulated mocap: cannot listen on {endpoint}: the port is already in use" in stderr
