"""Bridges without a network: the mock system, the bridge loop, the libmotioncapture adapter."""

from __future__ import annotations

import math
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from mocap.bridge import MockSystem, MotionCaptureSystem, PoseBridge, open_source
from mocap.errors import BridgeError, SettingsError
from mocap.schema import decode_pose


class FakeTime:
    """Monotonic time that advances only when the code under test sleeps."""

    def __init__(self) -> None:
        self.now_s = 100.0
        self.slept_s: list[float] = []

    def monotonic(self) -> float:
        return self.now_s

    def sleep(self, duration_s: float) -> None:
        self.slept_s.append(duration_s)
        self.now_s += duration_s

    def wall_ns(self) -> int:
        return 1_800_000_000_000_000_000 + round(self.now_s * 1e9)


class ListSink:
    def __init__(self) -> None:
        self.sent: list[tuple[str, bytes]] = []
        self.frames: list[list[bytes]] = []

    def publish_payload(self, body: str, payload: bytes) -> None:
        self.sent.append((body, payload))

    def publish_frame(self, records: list[bytes]) -> None:
        self.frames.append(list(records))


def mock(bodies=("cf1", "cf2", "cf3"), rate_hz=120.0, fake: FakeTime | None = None) -> MockSystem:
    fake = fake or FakeTime()
    return MockSystem(bodies, rate_hz, monotonic_s=fake.monotonic, sleep_s=fake.sleep, wall_time_ns=fake.wall_ns)


def test_mock_trajectories_are_deterministic_smooth_and_unit():
    a, b = mock(), mock()
    frames_a = [a.next_frame() for _ in range(240)]
    frames_b = [b.next_frame() for _ in range(240)]
    positions = np.stack([f.positions_m for f in frames_a])  # (T, B, 3)
    np.testing.assert_array_equal(positions, np.stack([f.positions_m for f in frames_b]))
    assert positions.shape == (240, 3, 3)
    step_m = np.linalg.norm(np.diff(positions, axis=0), axis=2)
    assert step_m.max() < 1.0 / 120  # well under 1 m/s
    assert step_m.min() > 0  # they move
    quaternions = np.stack([f.orientations_wxyz for f in frames_a])
    np.testing.assert_allclose(np.linalg.norm(quaternions, axis=2), 1.0)
    assert (positions[..., 2] > 0.5).all()
    # Bodies keep apart: distinct grid centres.
    assert np.linalg.norm(positions[0, 0] - positions[0, 1]) > 0.5


def test_mock_paces_frames_on_an_absolute_schedule():
    fake = FakeTime()
    system = mock(rate_hz=100.0, fake=fake)
    stamps = [system.next_frame().stamp_ns for _ in range(5)]
    assert np.diff(stamps).tolist() == [10_000_000] * 4
    fake.now_s += 0.5  # the process stalled for 50 frames
    system.next_frame()
    assert system.late_frames == 1
    before = len(fake.slept_s)
    system.next_frame()
    assert len(fake.slept_s) == before + 1 and fake.slept_s[-1] == pytest.approx(0.01)  # no catch-up burst


def test_mock_settings_are_checked():
    with pytest.raises(SettingsError, match="at least one body"):
        MockSystem([], 100.0)
    with pytest.raises(SettingsError, match="rate_hz"):
        MockSystem(["cf1"], 0.0)
    with pytest.raises(SettingsError, match="unique"):
        MockSystem(["cf1", "cf1"], 10.0)
    with pytest.raises(ValueError, match="body name"):
        MockSystem(["cf 1"], 10.0)


def test_bridge_publishes_every_body_with_per_body_sequence_numbers():
    fake = FakeTime()
    sink = ListSink()
    bridge = PoseBridge(mock(fake=fake), sink)
    stats = bridge.run(max_frames=10)
    assert stats.frames == 10 and stats.published == 30
    assert stats.published_per_body == {"cf1": 10, "cf2": 10, "cf3": 10}
    poses = [decode_pose(payload) for _, payload in sink.sent]
    assert [p.seq for p in poses if p.body == "cf2"] == list(range(10))
    assert all(body == pose.body for (body, _), pose in zip(sink.sent, poses, strict=False))
    first_frame = {p.stamp_ns for p in poses[:3]}
    assert len(first_frame) == 1  # frame stamping: one time per frame


def test_publish_stamping_restamps_each_pose():
    fake = FakeTime()
    ticks = iter(range(1, 10_000))
    sink = ListSink()
    bridge = PoseBridge(mock(fake=fake), sink, stamp_mode="publish", wall_time_ns=lambda: next(ticks))
    bridge.step()
    assert [decode_pose(p).stamp_ns for _, p in sink.sent] == [1, 2, 3]


def test_frame_batch_sends_one_sample_per_frame_with_one_stamp():
    fake = FakeTime()
    sink = ListSink()
    ticks = iter(range(1, 10_000))
    bridge = PoseBridge(mock(fake=fake), sink, frame_batch=True, stamp_mode="publish", wall_time_ns=lambda: next(ticks))
    bridge.run(max_frames=3)
    assert sink.sent == [] and len(sink.frames) == 3
    poses = [[decode_pose(record) for record in frame] for frame in sink.frames]
    assert [[p.body for p in frame] for frame in poses] == [["cf1", "cf2", "cf3"]] * 3
    assert [{p.stamp_ns for p in frame} for frame in poses] == [{1}, {2}, {3}]
    assert [p.seq for p in poses[2]] == [2, 2, 2]
    assert bridge.stats.published == 9 and bridge.stats.published_per_body["cf2"] == 3


@pytest.mark.parametrize("frame_batch", [False, True], ids=["per-body", "frame"])
def test_publish_stamps_are_taken_after_encoding_just_before_the_put(monkeypatch, frame_batch):
    """Publish stamping measures the transport: encoding comes before the stamp, not after it."""
    import mocap.bridge as bridge_module

    order: list[str] = []
    real_encode = bridge_module.encode_batch

    def encode(*args, **kwargs):
        order.append("encode")
        return real_encode(*args, **kwargs)

    def stamp() -> int:
        order.append("stamp")
        return len(order)

    monkeypatch.setattr(bridge_module, "encode_batch", encode)
    bridge = PoseBridge(mock(fake=FakeTime()), ListSink(), frame_batch=frame_batch, stamp_mode="publish", wall_time_ns=stamp)
    bridge.step()
    assert order == ["encode"] + ["stamp"] * (1 if frame_batch else 3)


def test_rate_limit_skips_frames_that_come_too_soon():
    fake = FakeTime()
    sink = ListSink()
    bridge = PoseBridge(mock(bodies=("cf1",), rate_hz=300.0, fake=fake), sink, max_rate_hz=100.0)
    bridge.run(max_frames=30)
    assert bridge.stats.frames == 30 and bridge.stats.published == 10 and bridge.stats.throttled_frames == 20
    with pytest.raises(SettingsError, match="stamp_mode"):
        PoseBridge(mock(), sink, stamp_mode="later")


def test_run_stops_on_duration_with_an_injected_clock():
    fake = FakeTime()
    bridge = PoseBridge(mock(rate_hz=100.0, fake=fake), ListSink())
    stats = bridge.run(duration_s=0.105, monotonic_s=fake.monotonic)
    # Frame k waits until k * 10 ms; the check before frame 12 sees 110 ms >= 105 ms.
    assert stats.frames == 12


class FakeMotionCapture:
    """Stands in for a libmotioncapture connection."""

    def __init__(self, frames):
        self._frames = list(frames)
        self.rigidBodies = {}
        self.waits = 0

    def waitForNextFrame(self):
        self.waits += 1
        self.rigidBodies = self._frames.pop(0)


def rigid(name, position, wxyz):
    w, x, y, z = wxyz
    return SimpleNamespace(name=name, position=np.array(position, dtype=np.float32), rotation=SimpleNamespace(w=w, x=x, y=y, z=z))


def test_motioncapture_adapter_filters_and_skips_bad_bodies():
    frames = [
        {
            "cf1": rigid("cf1", (1, 2, 3), (1, 0, 0, 0)),
            "cf2": rigid("cf2", (math.nan, 0, 0), (1, 0, 0, 0)),  # occluded
            "wand": rigid("wand", (0, 0, 0), (1, 0, 0, 0)),  # not wanted
            "cf3": rigid("cf3", (4, 5, 6), (0, 0, 0, 1)),
        },
        {"cf 4": rigid("cf 4", (0, 0, 0), (1, 0, 0, 0)), "cf1": rigid("cf1", (1, 2, 3.5), (1, 0, 0, 0))},
    ]
    calls = []

    def connect(system, config):
        calls.append((system, config))
        return FakeMotionCapture(frames)

    source = MotionCaptureSystem("vicon", "10.0.0.2", bodies=["cf1", "cf2", "cf3"], options={"port": "801"}, connect=connect)
    assert calls == [("vicon", {"hostname": "10.0.0.2", "port": "801"})]
    frame = source.next_frame()
    assert frame.bodies == ("cf1", "cf3")
    np.testing.assert_allclose(frame.positions_m, [[1, 2, 3], [4, 5, 6]])
    np.testing.assert_allclose(frame.orientations_wxyz, [[1, 0, 0, 0], [0, 0, 0, 1]])
    assert source.skipped == 1
    sink = ListSink()
    PoseBridge(source, sink).step()
    assert [body for body, _ in sink.sent] == ["cf1"]


def test_motioncapture_adapter_without_a_filter_skips_invalid_names():
    frames = [{"cf 4": rigid("cf 4", (0, 0, 0), (1, 0, 0, 0)), "cf1": rigid("cf1", (1, 2, 3), (1, 0, 0, 0))}]
    source = MotionCaptureSystem("optitrack", "localhost", connect=lambda system, config: FakeMotionCapture(frames))
    assert source.next_frame().bodies == ("cf1",)


def test_motioncapture_connection_failure_is_a_bridge_error():
    def connect(system, config):
        raise RuntimeError("Unknown motion capture type!")

    with pytest.raises(BridgeError, match="could not connect to qualisys at mocap-pc"):
        MotionCaptureSystem("qualisys", "mocap-pc", connect=connect)
    with pytest.raises(SettingsError, match="system"):
        MotionCaptureSystem("phasespace", "x", connect=connect)


def test_missing_motioncapture_package_gives_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "motioncapture", None)
    with pytest.raises(BridgeError, match="pip install motioncapture"):
        MotionCaptureSystem("vrpn", "localhost")


def test_open_source_chooses_and_checks():
    assert isinstance(open_source("mock", bodies=["cf1"], rate_hz=50.0), MockSystem)
    with pytest.raises(SettingsError, match="--bodies"):
        open_source("mock")
    with pytest.raises(SettingsError, match="system"):
        open_source("kinect")
