"""The pose wire format: one rigid-body pose per Zenoh sample.

Format version 1 is a fixed 76-byte record, little endian, no padding
(``struct`` format :data:`POSE_STRUCT_FORMAT`)::

    offset size type        field
    0      2    char[2]     magic, ASCII "FP"
    2      1    uint8       version, 1
    3      1    uint8       flags: bit 0 = quality present; other bits 0
    4      1    uint8       name_len, 1..27
    5      27   char[27]    body name, ASCII [A-Za-z0-9_.-], first char
                            alphanumeric, NUL padded (padding must be 0)
    32     8    int64       source timestamp, ns since the Unix epoch
    40     12   float32[3]  position x, y, z in metres, world frame ENU
    52     16   float32[4]  orientation quaternion w, x, y, z (body to world)
    68     4    float32     tracking quality in [0, 1]; 0.0 when absent
    72     4    uint32      per-body sequence number (wraps at 2**32)

Decoding validates size, magic, version, fields, finiteness, the quaternion
norm (``|norm - 1| <= QUATERNION_NORM_TOLERANCE``) and, given a receive time,
that the timestamp is not in the future by more than a tolerance. Each
failure raises a :class:`~mocap.errors.PoseDecodeError` subclass whose
``reason`` names the check; the checks run in the order above, so one bad
record always yields the same reason from :func:`decode_pose` and from the
vectorised :func:`decode_batch`.

Key expressions: one key per body, ``<prefix>/<body>``, default prefix
``flysafe/mocap``; subscribers listen on ``<prefix>/**``.

Frame samples (optional, for many bodies): a whole motion-capture frame as
one sample on ``<prefix>/_frame/<source>``, the payload being 1 to
:data:`MAX_FRAME_RECORDS` pose records back to back (a multiple of 76 bytes).
Body names start with a letter or digit, so ``_frame`` never names a body.
Each record is checked exactly as if it had arrived on its body's key.
"""

from __future__ import annotations

import math
import re
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from mocap.errors import (
    ERROR_FOR_REASON,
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

MAGIC = b"FP"
VERSION = 1
FLAG_QUALITY = 0x01
KNOWN_FLAGS = FLAG_QUALITY
NAME_MAX_BYTES = 27
POSE_STRUCT_FORMAT = "<2sBBB27sq3f4ffI"
POSE_STRUCT = struct.Struct(POSE_STRUCT_FORMAT)
POSE_SIZE = POSE_STRUCT.size
assert POSE_SIZE == 76
#: Byte offset of the int64 source timestamp (for re-stamping an encoded record).
STAMP_OFFSET = 32
STAMP_STRUCT = struct.Struct("<q")

#: Allowed deviation of a received quaternion's norm from 1. float32 rounding
#: alone stays below 1e-6; 1e-3 also admits sources that normalise sloppily.
QUATERNION_NORM_TOLERANCE = 1e-3

DEFAULT_PREFIX = "flysafe/mocap"
FRAME_CHUNK = "_frame"
MAX_FRAME_RECORDS = 4096
SEQUENCE_MODULUS = 1 << 32

POSE_DTYPE = np.dtype(
    [
        ("magic", "S2"),
        ("version", "u1"),
        ("flags", "u1"),
        ("name_len", "u1"),
        ("name", "u1", (NAME_MAX_BYTES,)),
        ("stamp_ns", "<i8"),
        ("position", "<f4", (3,)),
        ("orientation", "<f4", (4,)),
        ("quality", "<f4"),
        ("seq", "<u4"),
    ]
)
assert POSE_DTYPE.itemsize == POSE_SIZE

_NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.\-]{0,26}")
_NAME_BYTES_RE = re.compile(rb"[A-Za-z0-9][A-Za-z0-9_.\-]{0,26}")
_NAME_OFFSET = 5
_NAME_CHARS = np.zeros(256, dtype=bool)
_NAME_FIRST_CHARS = np.zeros(256, dtype=bool)
for _char in b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789":
    _NAME_CHARS[_char] = True
    _NAME_FIRST_CHARS[_char] = True
for _char in b"_.-":
    _NAME_CHARS[_char] = True
_KEY_FORBIDDEN = re.compile(r"[*$?#]")

#: Decode checks in the order they run; index + 1 is the code in PoseBatch.reason_codes.
DECODE_REASONS: tuple[RejectReason, ...] = (
    RejectReason.BAD_SIZE,
    RejectReason.BAD_MAGIC,
    RejectReason.BAD_VERSION,
    RejectReason.BAD_FIELD,
    RejectReason.NON_FINITE,
    RejectReason.NON_UNIT_QUATERNION,
    RejectReason.FUTURE_TIMESTAMP,
)
_CODE = {reason: index + 1 for index, reason in enumerate(DECODE_REASONS)}


@dataclass(frozen=True, slots=True)
class MocapPose:
    """One rigid-body pose as measured by the motion-capture system.

    ``stamp_ns`` is the source time (ns since the Unix epoch, the source's
    clock); position in metres, world frame ENU; quaternion (w, x, y, z).
    """

    body: str
    stamp_ns: int
    position_m: tuple[float, float, float]
    orientation_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    quality: float | None = None
    seq: int = 0

    @property
    def stamp_s(self) -> float:
        return self.stamp_ns * 1e-9


# ---------------------------------------------------------------- key layout


def validate_body_name(body: str) -> str:
    """Return ``body`` if it is a valid body name, else raise ``PoseEncodeError``."""
    if not isinstance(body, str) or _NAME_RE.fullmatch(body) is None:
        raise PoseEncodeError(
            f"body name {body!r} is invalid: 1..{NAME_MAX_BYTES} ASCII letters, digits, '_', '.', '-', starting with a letter or digit"
        )
    return body


def validate_prefix(prefix: str) -> str:
    """Return ``prefix`` if usable as a key-expression prefix, else raise ``SettingsError``."""
    if not isinstance(prefix, str) or not prefix:
        raise SettingsError("prefix: must be a non-empty key expression such as 'flysafe/mocap'")
    if prefix.startswith("/") or prefix.endswith("/") or "//" in prefix:
        raise SettingsError(f"prefix: {prefix!r} must not start or end with '/' or contain empty chunks")
    if _KEY_FORBIDDEN.search(prefix) or any(ch.isspace() for ch in prefix):
        raise SettingsError(f"prefix: {prefix!r} must not contain wildcards ('*', '$'), '?', '#' or spaces")
    return prefix


def pose_key(prefix: str, body: str) -> str:
    """The key expression a body's poses are published on."""
    return f"{validate_prefix(prefix)}/{validate_body_name(body)}"


def subscription_key(prefix: str) -> str:
    """The key expression matching every body under ``prefix``."""
    return f"{validate_prefix(prefix)}/**"


def frame_key(prefix: str, source: str = "bridge") -> str:
    """The key expression a source publishes whole frames on."""
    return f"{validate_prefix(prefix)}/{FRAME_CHUNK}/{validate_body_name(source)}"


def is_frame_key(prefix: str, key: str) -> bool:
    return key.startswith(f"{prefix}/{FRAME_CHUNK}/")


def with_stamp(record: bytes, stamp_ns: int) -> bytes:
    """``record`` (an encoded pose) with its source timestamp replaced by ``stamp_ns``."""
    return record[:STAMP_OFFSET] + STAMP_STRUCT.pack(stamp_ns) + record[STAMP_OFFSET + STAMP_STRUCT.size :]


def encode_frame(records: Sequence[bytes]) -> bytes:
    """Join encoded pose records into one frame payload."""
    if not 1 <= len(records) <= MAX_FRAME_RECORDS:
        raise PoseEncodeError(f"a frame holds 1..{MAX_FRAME_RECORDS} records, got {len(records)}")
    if any(len(record) != POSE_SIZE for record in records):
        raise PoseEncodeError(f"frame records must be {POSE_SIZE}-byte encoded poses")
    return b"".join(records)


def split_frame(payload: bytes) -> list[bytes]:
    """The pose records of a frame payload; PayloadSizeError if it is not 1..MAX records."""
    size = len(payload)
    if size == 0 or size % POSE_SIZE or size // POSE_SIZE > MAX_FRAME_RECORDS:
        raise PayloadSizeError(f"a frame must be 1..{MAX_FRAME_RECORDS} records of {POSE_SIZE} bytes, got {size} bytes")
    return [payload[offset : offset + POSE_SIZE] for offset in range(0, size, POSE_SIZE)]


def body_from_key(prefix: str, key: str) -> str | None:
    """The body named by ``key`` under ``prefix``, or None if it names none."""
    head = prefix + "/"
    if not key.startswith(head):
        return None
    body = key[len(head) :]
    if _NAME_RE.fullmatch(body) is None:
        return None
    return body


# ------------------------------------------------------------------ encoding


def _checked_quaternion(orientation_wxyz: Sequence[float], body: str) -> tuple[float, float, float, float]:
    if len(orientation_wxyz) != 4:
        raise PoseEncodeError(f"{body}: orientation_wxyz must have 4 components, got {len(orientation_wxyz)}")
    w, x, y, z = (float(c) for c in orientation_wxyz)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if not math.isfinite(norm) or norm < 1e-6:
        raise PoseEncodeError(f"{body}: orientation_wxyz must be a finite non-zero quaternion")
    return (w / norm, x / norm, y / norm, z / norm)


def encode_pose(pose: MocapPose) -> bytes:
    """Pack ``pose`` into the 76-byte wire record (quaternion normalised)."""
    name = validate_body_name(pose.body).encode("ascii")
    if len(pose.position_m) != 3:
        raise PoseEncodeError(f"{pose.body}: position_m must have 3 components, got {len(pose.position_m)}")
    position = tuple(float(c) for c in pose.position_m)
    if not all(math.isfinite(c) for c in position):
        raise PoseEncodeError(f"{pose.body}: position_m must be finite, got {position}")
    quaternion = _checked_quaternion(pose.orientation_wxyz, pose.body)
    flags = 0
    quality = 0.0
    if pose.quality is not None:
        quality = float(pose.quality)
        if not (0.0 <= quality <= 1.0):
            raise PoseEncodeError(f"{pose.body}: quality must be in [0, 1], got {pose.quality}")
        flags |= FLAG_QUALITY
    stamp_ns = int(pose.stamp_ns)
    if not (-(1 << 63) <= stamp_ns < (1 << 63)):
        raise PoseEncodeError(f"{pose.body}: stamp_ns out of int64 range")
    return POSE_STRUCT.pack(
        MAGIC,
        VERSION,
        flags,
        len(name),
        name,
        stamp_ns,
        *position,
        *quaternion,
        quality,
        int(pose.seq) % SEQUENCE_MODULUS,
    )


def encode_batch(
    bodies: Sequence[str],
    stamp_ns: np.ndarray | int,
    positions_m: np.ndarray,
    orientations_wxyz: np.ndarray,
    seq: np.ndarray | int = 0,
    quality: np.ndarray | None = None,
) -> list[bytes]:
    """Pack N poses at once; arrays have shapes (N,), (N, 3), (N, 4), (N,)."""
    count = len(bodies)
    positions = np.asarray(positions_m, dtype=np.float64)
    orientations = np.asarray(orientations_wxyz, dtype=np.float64)
    if positions.shape != (count, 3):
        raise PoseEncodeError(f"positions_m must have shape ({count}, 3), got {positions.shape}")
    if orientations.shape != (count, 4):
        raise PoseEncodeError(f"orientations_wxyz must have shape ({count}, 4), got {orientations.shape}")
    if not np.isfinite(positions).all():
        raise PoseEncodeError("positions_m must be finite")
    norms = np.linalg.norm(orientations, axis=1)
    if not (np.isfinite(norms).all() and (norms >= 1e-6).all()):
        raise PoseEncodeError("orientations_wxyz must be finite non-zero quaternions")
    records = np.zeros(count, dtype=POSE_DTYPE)
    records["magic"] = MAGIC
    records["version"] = VERSION
    for index, body in enumerate(bodies):
        name = validate_body_name(body).encode("ascii")
        records["name_len"][index] = len(name)
        records["name"][index, : len(name)] = np.frombuffer(name, dtype=np.uint8)
    records["stamp_ns"] = stamp_ns
    records["position"] = positions
    records["orientation"] = orientations / norms[:, None]
    records["seq"] = np.asarray(seq, dtype=np.int64) % SEQUENCE_MODULUS
    if quality is not None:
        quality_array = np.broadcast_to(np.asarray(quality, dtype=np.float64), (count,))
        if not ((quality_array >= 0.0) & (quality_array <= 1.0)).all():
            raise PoseEncodeError("quality must be in [0, 1]")
        records["quality"] = quality_array
        records["flags"] = FLAG_QUALITY
    raw = records.tobytes()
    return [raw[i * POSE_SIZE : (i + 1) * POSE_SIZE] for i in range(count)]


# ------------------------------------------------------------------ decoding


def decode_pose(
    payload: bytes | bytearray | memoryview,
    *,
    now_ns: int | None = None,
    future_tolerance_ns: int = 0,
) -> MocapPose:
    """Unpack and validate one wire record.

    With ``now_ns`` (receive time, ns since the Unix epoch) a timestamp later
    than ``now_ns + future_tolerance_ns`` raises ``FutureTimestampError``.
    """
    if len(payload) != POSE_SIZE:
        raise PayloadSizeError(f"expected {POSE_SIZE} bytes, got {len(payload)}")
    (magic, version, flags, name_len, name_raw, stamp_ns, px, py, pz, qw, qx, qy, qz, quality, seq) = POSE_STRUCT.unpack(payload)
    if magic != MAGIC:
        raise BadMagicError(f"expected magic {MAGIC!r}, got {magic!r}")
    if version != VERSION:
        raise UnsupportedVersionError(f"version {version} not supported (this decoder reads {VERSION})")
    if flags & ~KNOWN_FLAGS:
        raise MalformedFieldError(f"unknown flag bits 0x{flags & ~KNOWN_FLAGS:02x}")
    if not (1 <= name_len <= NAME_MAX_BYTES):
        raise MalformedFieldError(f"name_len {name_len} outside 1..{NAME_MAX_BYTES}")
    name_bytes = name_raw[:name_len]
    if any(name_raw[name_len:]) or _NAME_BYTES_RE.fullmatch(name_bytes) is None:
        raise MalformedFieldError(f"body name {name_bytes!r} has invalid characters or non-zero padding")
    has_quality = bool(flags & FLAG_QUALITY)
    if has_quality and math.isfinite(quality) and not (0.0 <= quality <= 1.0):
        raise MalformedFieldError(f"quality {quality} outside [0, 1]")
    if not has_quality and struct.pack("<f", quality) != b"\0\0\0\0":
        raise MalformedFieldError("quality field must be zero when the quality flag is clear")
    values = (px, py, pz, qw, qx, qy, qz) + ((quality,) if has_quality else ())
    if not all(math.isfinite(v) for v in values):
        raise NonFiniteError("position, orientation or quality is NaN or infinite")
    norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise NonUnitQuaternionError(f"quaternion norm {norm:.6f} differs from 1 by more than {QUATERNION_NORM_TOLERANCE}")
    if now_ns is not None and stamp_ns > now_ns + future_tolerance_ns:
        raise FutureTimestampError(f"timestamp {(stamp_ns - now_ns) * 1e-9:.6f} s ahead of the receive clock")
    return MocapPose(
        body=name_bytes.decode("ascii"),
        stamp_ns=stamp_ns,
        position_m=(px, py, pz),
        orientation_wxyz=(qw / norm, qx / norm, qy / norm, qz / norm),
        quality=quality if has_quality else None,
        seq=seq,
    )


@dataclass(frozen=True)
class PoseBatch:
    """Many decoded records as arrays; rows with ``reason_codes != 0`` are refused.

    Shapes: ``positions_m`` (M, 3), ``orientations_wxyz`` (M, 4) (normalised),
    ``stamp_ns``/``quality``/``seq``/``reason_codes`` (M,); ``quality`` is NaN
    where absent; ``bodies[i]`` is None for refused rows.
    """

    bodies: list[str | None]
    stamp_ns: np.ndarray
    positions_m: np.ndarray
    orientations_wxyz: np.ndarray
    quality: np.ndarray
    seq: np.ndarray
    reason_codes: np.ndarray

    def __len__(self) -> int:
        return len(self.bodies)

    @property
    def accepted(self) -> np.ndarray:
        return self.reason_codes == 0

    def reason(self, index: int) -> RejectReason | None:
        code = int(self.reason_codes[index])
        return None if code == 0 else DECODE_REASONS[code - 1]

    def pose(self, index: int) -> MocapPose:
        """Row ``index`` as a MocapPose; raises its decode error if refused."""
        reason = self.reason(index)
        if reason is not None:
            raise ERROR_FOR_REASON[reason](f"record {index} refused")
        body = self.bodies[index]
        if body is None:  # a record without a body always has a refusal reason
            raise PoseDecodeError(f"record {index} has no body name")
        quality = float(self.quality[index])
        x, y, z = self.positions_m[index].tolist()
        qw, qx, qy, qz = self.orientations_wxyz[index].tolist()
        return MocapPose(
            body=body,
            stamp_ns=int(self.stamp_ns[index]),
            position_m=(float(x), float(y), float(z)),
            orientation_wxyz=(float(qw), float(qx), float(qy), float(qz)),
            quality=None if math.isnan(quality) else quality,
            seq=int(self.seq[index]),
        )


class ValidPoses(NamedTuple):
    """What :func:`decode_valid` returns: codes for every payload, fields for the accepted ones.

    ``codes`` (M,) uint8, 0 = accepted, else 1 + index into DECODE_REASONS;
    ``rows`` (K,) indices of the accepted payloads; the other fields have K rows.
    """

    codes: np.ndarray
    rows: np.ndarray
    bodies: list[str]
    stamp_ns: np.ndarray
    positions_m: np.ndarray
    orientations_wxyz: np.ndarray
    quality: np.ndarray
    seq: np.ndarray


def decode_valid(
    payloads: Sequence[bytes],
    *,
    now_ns: int | np.ndarray | None = None,
    future_tolerance_ns: int = 0,
) -> ValidPoses:
    """Vectorised decode keeping only what passed; the checks match :func:`decode_pose`."""
    count = len(payloads)
    codes = np.zeros(count, dtype=np.uint8)
    sizes = np.fromiter(map(len, payloads), dtype=np.int64, count=count)
    sized = sizes == POSE_SIZE
    all_sized = bool(sized.all())
    rows = np.arange(count) if all_sized else np.flatnonzero(sized)
    if not all_sized:
        codes[~sized] = _CODE[RejectReason.BAD_SIZE]
    if rows.size == 0:
        empty = np.zeros(0)
        return ValidPoses(codes, rows, [], np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 4)), empty, np.zeros(0, np.int64))
    buffer = b"".join(payloads) if all_sized else b"".join([payloads[i] for i in rows.tolist()])
    if now_ns is not None and np.ndim(now_ns) > 0:
        now_ns = np.asarray(now_ns, dtype=np.int64)[rows]
    sub, stamps, positions, orientations, quality, seq, names = _decode_buffer(buffer, now_ns, future_tolerance_ns)
    codes[rows] = sub
    good_rows = rows if len(names) == rows.size else rows[sub == 0]
    return ValidPoses(codes, good_rows, names, stamps, positions, orientations, quality, seq.astype(np.int64))


def decode_batch(
    payloads: Sequence[bytes],
    *,
    now_ns: int | np.ndarray | None = None,
    future_tolerance_ns: int = 0,
) -> PoseBatch:
    """Decode and validate many records at once with numpy, one row per payload.

    ``now_ns`` is a scalar or one receive time per payload. The checks and
    their order match :func:`decode_pose` exactly.
    """
    count = len(payloads)
    valid = decode_valid(payloads, now_ns=now_ns, future_tolerance_ns=future_tolerance_ns)
    stamp_ns = np.zeros(count, dtype=np.int64)
    positions = np.full((count, 3), np.nan)
    orientations = np.full((count, 4), np.nan)
    quality = np.full(count, np.nan)
    seq = np.zeros(count, dtype=np.uint32)
    bodies: list[str | None] = [None] * count
    rows = valid.rows
    stamp_ns[rows] = valid.stamp_ns
    positions[rows] = valid.positions_m
    orientations[rows] = valid.orientations_wxyz
    quality[rows] = valid.quality
    seq[rows] = valid.seq
    for row, name in zip(rows.tolist(), valid.bodies, strict=False):
        bodies[row] = name
    return PoseBatch(bodies, stamp_ns, positions, orientations, quality, seq, valid.codes)


_ARANGE_NAME = np.arange(NAME_MAX_BYTES)[None, :]
_NAME_VIEW_DTYPE = np.dtype({"names": ["name"], "formats": [f"S{NAME_MAX_BYTES}"], "offsets": [5], "itemsize": POSE_SIZE})
_FLOATS_PER_RECORD = POSE_SIZE // 4
_FIRST_FLOAT = 40 // 4  # position x; then y, z, w, qx, qy, qz, quality


def _decode_buffer(buffer: bytes, now_ns: int | np.ndarray | None, future_tolerance_ns: int):
    """Checks on whole records back to back; returns codes (M,) and the accepted rows' fields."""
    count = len(buffer) // POSE_SIZE
    raw = np.frombuffer(buffer, dtype=np.uint8).reshape(count, POSE_SIZE)
    floats = np.frombuffer(buffer, dtype="<f4").reshape(count, _FLOATS_PER_RECORD)[:, _FIRST_FLOAT : _FIRST_FLOAT + 8]
    records = np.frombuffer(buffer, dtype=POSE_DTYPE)
    flags = raw[:, 3]
    name_len = raw[:, 4]
    name = raw[:, 5:32]
    has_quality = (flags & FLAG_QUALITY) != 0
    inside = name_len[:, None] > _ARANGE_NAME
    name_ok = np.where(inside, _NAME_CHARS[name], name == 0).all(axis=1) & _NAME_FIRST_CHARS[name[:, 0]]
    values = floats.astype(np.float64)
    finite_each = np.isfinite(values)
    raw_quality = values[:, 7]
    with np.errstate(invalid="ignore"):
        quality_out = finite_each[:, 7] & ((raw_quality < 0.0) | (raw_quality > 1.0))
    bad_field = (
        ((flags & ~np.uint8(KNOWN_FLAGS)) != 0)
        | (name_len < 1)
        | (name_len > NAME_MAX_BYTES)
        | ~name_ok
        | (has_quality & quality_out)
        | (~has_quality & (floats[:, 7].view("<u4") != 0))
    )
    finite = finite_each[:, :7].all(axis=1) & (finite_each[:, 7] | ~has_quality)
    orientation = values[:, 3:7]
    with np.errstate(invalid="ignore", over="ignore"):
        norms = np.sqrt(np.einsum("ij,ij->i", orientation, orientation))
        non_unit = ~(np.abs(norms - 1.0) <= QUATERNION_NORM_TOLERANCE)
    stamps = records["stamp_ns"]
    conditions = [
        (raw[:, 0] != MAGIC[0]) | (raw[:, 1] != MAGIC[1]),
        raw[:, 2] != VERSION,
        bad_field,
        ~finite,
        non_unit,
    ]
    if now_ns is not None:
        conditions.append(stamps > np.asarray(now_ns, dtype=np.int64) + np.int64(future_tolerance_ns))
    # The first failing check names the reason: assign in reverse so earlier checks win.
    codes = np.zeros(count, dtype=np.uint8)
    for code, failed in reversed(list(enumerate(conditions, start=_CODE[RejectReason.BAD_MAGIC]))):
        codes[failed] = code
    ok = codes == 0
    all_ok = bool(ok.all())
    pick = slice(None) if all_ok else ok
    # Valid names are NUL padded with no NUL inside, so the "S27" view strips exactly the padding.
    names = [name.decode("ascii") for name in np.frombuffer(buffer, dtype=_NAME_VIEW_DTYPE)["name"][pick].tolist()]
    good_norms = norms[pick]
    return (
        codes,
        stamps[pick],
        values[pick, 0:3],
        orientation[pick] / good_norms[:, None],
        np.where(has_quality[pick], raw_quality[pick], np.nan),
        records["seq"][pick],
        names,
    )
