"""The pose wire format: layout, round trips, and every rejection reason."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mocap.errors import (
    BadMagicError,
    FutureTimestampError,
    MalformedFieldError,
    NonFiniteError,
    NonUnitQuaternionError,
    PayloadSizeError,
    PoseDecodeError,
    PoseEncodeError,
    RejectReason,
    SettingsError,
    UnsupportedVersionError,
)
from mocap.schema import (
    DECODE_REASONS,
    FLAG_QUALITY,
    POSE_SIZE,
    QUATERNION_NORM_TOLERANCE,
    MocapPose,
    body_from_key,
    decode_batch,
    decode_pose,
    encode_batch,
    encode_pose,
    pose_key,
    subscription_key,
    validate_prefix,
)
from tests.mocap.conftest import raw_pose

GOLDEN_POSE = MocapPose("cf1", 1_700_000_000_123_456_789, (1.0, -2.0, 0.5), (1.0, 0.0, 0.0, 0.0), 0.5, 7)
GOLDEN_HEX = (
    "465001010363663100000000000000000000000000000000000000000000000015cd853dfe9c9717"
    "0000803f000000c00000003f0000803f0000000000000000000000000000003f07000000"
)


def test_layout_is_pinned_by_a_golden_record():
    assert POSE_SIZE == 76
    assert encode_pose(GOLDEN_POSE).hex() == GOLDEN_HEX


def test_plain_struct_recipe_from_the_docs_gives_the_same_bytes():
    name = b"cf1"
    recipe = struct.pack(
        "<2sBBB27sq3f4ffI", b"FP", 1, 1, len(name), name, 1_700_000_000_123_456_789, 1.0, -2.0, 0.5, 1.0, 0.0, 0.0, 0.0, 0.5, 7
    )
    assert recipe == encode_pose(GOLDEN_POSE)


def test_round_trip_with_and_without_quality():
    with_quality = decode_pose(encode_pose(GOLDEN_POSE))
    assert with_quality == GOLDEN_POSE
    without = MocapPose("drone_2.a-b", 5, (0.1, 0.2, 0.3), (0.0, 0.0, 0.0, 1.0))
    decoded = decode_pose(encode_pose(without))
    assert decoded.quality is None
    assert decoded.body == "drone_2.a-b"
    assert decoded.position_m == pytest.approx((0.1, 0.2, 0.3), abs=1e-7)
    assert decoded.stamp_s == pytest.approx(5e-9)


finite = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False, allow_infinity=False)


@settings(max_examples=200, deadline=None)
@given(
    position=st.tuples(finite, finite, finite),
    quaternion=st.tuples(finite, finite, finite, finite).filter(lambda q: math.sqrt(sum(c * c for c in q)) > 1e-3),
    stamp_ns=st.integers(min_value=-(2**63), max_value=2**63 - 1),
    seq=st.integers(min_value=0, max_value=2**32 - 1),
    quality=st.one_of(st.none(), st.floats(min_value=0.0, max_value=1.0)),
)
def test_round_trip_property(position, quaternion, stamp_ns, seq, quality):
    pose = MocapPose("b7", stamp_ns, position, quaternion, quality, seq)
    decoded = decode_pose(encode_pose(pose))
    norm = math.sqrt(sum(c * c for c in quaternion))
    assert decoded.stamp_ns == stamp_ns and decoded.seq == seq
    assert decoded.position_m == pytest.approx(position, rel=1e-6, abs=1e-3)
    assert decoded.orientation_wxyz == pytest.approx([c / norm for c in quaternion], abs=1e-6)
    assert math.sqrt(sum(c * c for c in decoded.orientation_wxyz)) == pytest.approx(1.0, abs=1e-12)
    if quality is None:
        assert decoded.quality is None
    else:
        assert decoded.quality == pytest.approx(quality, abs=1e-7)


def test_encode_batch_matches_encode_pose():
    rng = np.random.default_rng(7)
    bodies = [f"b{i}" for i in range(5)]
    positions = rng.normal(size=(5, 3))
    quaternions = rng.normal(size=(5, 4))
    stamps = np.arange(5) * 1000 + 10**18
    seq = np.arange(5) + 2**32 - 2  # wraps
    quality = rng.uniform(size=5)
    batch = encode_batch(bodies, stamps, positions, quaternions, seq, quality)
    for i, payload in enumerate(batch):
        single = encode_pose(
            MocapPose(bodies[i], int(stamps[i]), tuple(positions[i]), tuple(quaternions[i]), float(quality[i]), int(seq[i]))
        )
        assert decode_pose(payload) == decode_pose(single)


@pytest.mark.parametrize(
    "payload, error, reason",
    [
        (b"", PayloadSizeError, RejectReason.BAD_SIZE),
        (raw_pose()[:-1], PayloadSizeError, RejectReason.BAD_SIZE),
        (raw_pose() + b"\0", PayloadSizeError, RejectReason.BAD_SIZE),
        (raw_pose(magic=b"PF"), BadMagicError, RejectReason.BAD_MAGIC),
        (raw_pose(version=2), UnsupportedVersionError, RejectReason.BAD_VERSION),
        (raw_pose(flags=0x02), MalformedFieldError, RejectReason.BAD_FIELD),
        (raw_pose(name_len=0), MalformedFieldError, RejectReason.BAD_FIELD),
        (raw_pose(name_len=28), MalformedFieldError, RejectReason.BAD_FIELD),
        (raw_pose(name=b"cf 1"), MalformedFieldError, RejectReason.BAD_FIELD),
        (raw_pose(name=b"_cf"), MalformedFieldError, RejectReason.BAD_FIELD),
        (raw_pose(name=b"cf\xc3\xa9"), MalformedFieldError, RejectReason.BAD_FIELD),
        (raw_pose(name_field=b"cf1".ljust(26, b"\0") + b"x"), MalformedFieldError, RejectReason.BAD_FIELD),
        (raw_pose(flags=FLAG_QUALITY, quality=1.5), MalformedFieldError, RejectReason.BAD_FIELD),
        (raw_pose(flags=FLAG_QUALITY, quality=-0.1), MalformedFieldError, RejectReason.BAD_FIELD),
        (raw_pose(quality=0.5), MalformedFieldError, RejectReason.BAD_FIELD),
        (raw_pose(position=(math.nan, 0.0, 0.0)), NonFiniteError, RejectReason.NON_FINITE),
        (raw_pose(position=(0.0, math.inf, 0.0)), NonFiniteError, RejectReason.NON_FINITE),
        (raw_pose(quaternion=(math.nan, 0.0, 0.0, 0.0)), NonFiniteError, RejectReason.NON_FINITE),
        (raw_pose(flags=FLAG_QUALITY, quality=math.nan), NonFiniteError, RejectReason.NON_FINITE),
        (raw_pose(quaternion=(1.01, 0.0, 0.0, 0.0)), NonUnitQuaternionError, RejectReason.NON_UNIT_QUATERNION),
        (raw_pose(quaternion=(0.0, 0.0, 0.0, 0.0)), NonUnitQuaternionError, RejectReason.NON_UNIT_QUATERNION),
        (
            raw_pose(quaternion=(0.5, 0.5, 0.5, 0.5 + 3 * QUATERNION_NORM_TOLERANCE)),
            NonUnitQuaternionError,
            RejectReason.NON_UNIT_QUATERNION,
        ),
    ],
)
def test_every_malformed_record_is_refused_with_its_reason(payload, error, reason):
    with pytest.raises(error) as caught:
        decode_pose(payload)
    assert caught.value.reason is reason
    assert isinstance(caught.value, PoseDecodeError) and isinstance(caught.value, ValueError)
    assert reason.value in str(caught.value)
    batch = decode_batch([payload])
    assert batch.reason(0) is reason
    assert not batch.accepted[0]
    with pytest.raises(error):
        batch.pose(0)


def test_quaternion_norm_tolerance_edge():
    inside = 1.0 + 0.5 * QUATERNION_NORM_TOLERANCE
    pose = decode_pose(raw_pose(quaternion=(inside, 0.0, 0.0, 0.0)))
    assert pose.orientation_wxyz == pytest.approx((1.0, 0.0, 0.0, 0.0))
    with pytest.raises(NonUnitQuaternionError):
        decode_pose(raw_pose(quaternion=(1.0 + 2 * QUATERNION_NORM_TOLERANCE, 0.0, 0.0, 0.0)))


def test_future_timestamp_is_relative_to_the_receive_clock_with_tolerance():
    now_ns = 1_700_000_000_000_000_000
    tolerance_ns = 50_000_000
    assert decode_pose(raw_pose(stamp_ns=now_ns + tolerance_ns), now_ns=now_ns, future_tolerance_ns=tolerance_ns)
    with pytest.raises(FutureTimestampError) as caught:
        decode_pose(raw_pose(stamp_ns=now_ns + tolerance_ns + 1), now_ns=now_ns, future_tolerance_ns=tolerance_ns)
    assert caught.value.reason is RejectReason.FUTURE_TIMESTAMP
    # Old timestamps are fine, and without a receive time there is no check.
    assert decode_pose(raw_pose(stamp_ns=0), now_ns=now_ns)
    assert decode_pose(raw_pose(stamp_ns=now_ns * 2))
    batch = decode_batch(
        [raw_pose(stamp_ns=now_ns), raw_pose(stamp_ns=now_ns + 1)], now_ns=np.array([now_ns, now_ns]), future_tolerance_ns=0
    )
    assert batch.reason(0) is None and batch.reason(1) is RejectReason.FUTURE_TIMESTAMP


def test_checks_run_in_documented_order():
    # Bad magic wins over a NaN position; NaN wins over a non-unit quaternion.
    with pytest.raises(BadMagicError):
        decode_pose(raw_pose(magic=b"xx", position=(math.nan, 0, 0)))
    with pytest.raises(NonFiniteError):
        decode_pose(raw_pose(position=(math.nan, 0, 0), quaternion=(2.0, 0, 0, 0)))
    assert DECODE_REASONS[0] is RejectReason.BAD_SIZE


@settings(max_examples=300, deadline=None)
@given(
    offset=st.integers(min_value=0, max_value=POSE_SIZE - 1),
    value=st.integers(min_value=0, max_value=255),
    cut=st.integers(min_value=0, max_value=POSE_SIZE + 2),
    quality=st.booleans(),
)
def test_batch_decoder_agrees_with_single_decoder_on_corrupted_records(offset, value, cut, quality):
    base = bytearray(encode_pose(MocapPose("cf1", 10**18, (1.0, 2.0, 3.0), (0.6, 0.8, 0.0, 0.0), 0.9 if quality else None, 3)))
    base[offset] = value
    corrupted = bytes(base)
    truncated = (corrupted + b"\x01\x02")[:cut]
    payloads = [corrupted, truncated, encode_pose(GOLDEN_POSE)]
    now_ns = 10**18
    batch = decode_batch(payloads, now_ns=now_ns, future_tolerance_ns=10**9)
    for index, payload in enumerate(payloads):
        try:
            expected = decode_pose(payload, now_ns=now_ns, future_tolerance_ns=10**9)
        except PoseDecodeError as error:
            assert batch.reason(index) is error.reason
        else:
            assert batch.reason(index) is None
            assert batch.pose(index) == expected


def test_batch_decode_of_many_and_of_none():
    payloads = encode_batch(
        [f"b{i:03d}" for i in range(300)], 10**18, np.zeros((300, 3)), np.tile([1.0, 0, 0, 0], (300, 1)), np.arange(300)
    )
    batch = decode_batch(payloads)
    assert batch.accepted.all() and len(batch) == 300
    assert batch.bodies[299] == "b299" and int(batch.seq[299]) == 299
    assert batch.positions_m.shape == (300, 3) and batch.orientations_wxyz.shape == (300, 4)
    assert len(decode_batch([])) == 0


@pytest.mark.parametrize(
    "pose, message",
    [
        (MocapPose("", 0, (0, 0, 0)), "body name"),
        (MocapPose("a/b", 0, (0, 0, 0)), "body name"),
        (MocapPose("x" * 28, 0, (0, 0, 0)), "body name"),
        (MocapPose("cf1", 0, (math.nan, 0, 0)), "finite"),
        (MocapPose("cf1", 0, (0, 0)), "3 components"),  # type: ignore[arg-type]
        (MocapPose("cf1", 0, (0, 0, 0), (0, 0, 0, 0)), "non-zero quaternion"),
        (MocapPose("cf1", 0, (0, 0, 0), quality=1.2), "quality"),
        (MocapPose("cf1", 2**63, (0, 0, 0)), "int64"),
    ],
)
def test_encoder_refuses_bad_poses_with_a_clear_message(pose, message):
    with pytest.raises(PoseEncodeError, match=message):
        encode_pose(pose)


def test_key_layout():
    assert pose_key("flysafe/mocap", "cf1") == "flysafe/mocap/cf1"
    assert subscription_key("lab/a") == "lab/a/**"
    assert body_from_key("flysafe/mocap", "flysafe/mocap/cf1") == "cf1"
    assert body_from_key("flysafe/mocap", "flysafe/mocap/a/b") is None
    assert body_from_key("flysafe/mocap", "other/cf1") is None
    for bad in ("", "/x", "x/", "a//b", "a/*", "a/$*b", "a b"):
        with pytest.raises(SettingsError, match="prefix"):
            validate_prefix(bad)


def test_frame_payloads_join_and_split_records():
    from mocap.schema import (
        MAX_FRAME_RECORDS,
        encode_frame,
        frame_key,
        is_frame_key,
        split_frame,
    )

    assert frame_key("flysafe/mocap") == "flysafe/mocap/_frame/bridge"
    assert is_frame_key("flysafe/mocap", frame_key("flysafe/mocap", "vicon1"))
    assert not is_frame_key("flysafe/mocap", "flysafe/mocap/cf1")
    assert body_from_key("flysafe/mocap", "flysafe/mocap/_frame") is None  # never a body
    records = [encode_pose(GOLDEN_POSE), raw_pose()]
    assert split_frame(encode_frame(records)) == records
    for bad in (b"", encode_frame(records) + b"\0", b"\0" * POSE_SIZE * (MAX_FRAME_RECORDS + 1)):
        with pytest.raises(PayloadSizeError):
            split_frame(bad)
    with pytest.raises(PoseEncodeError, match="records"):
        encode_frame([])
    with pytest.raises(PoseEncodeError, match="76-byte"):
        encode_frame([b"short"])
