"""Typed errors of the mocap package.

Every reason a pose is refused has its own :class:`PoseDecodeError` subclass
carrying a short, stable ``reason`` code, so callers count rejections by
reason (``counts[error.reason] += 1``) instead of parsing messages.
"""

from __future__ import annotations

import enum


class RejectReason(str, enum.Enum):
    """Why a pose was refused. The values are the counter names."""

    BAD_SIZE = "bad_size"
    BAD_MAGIC = "bad_magic"
    BAD_VERSION = "bad_version"
    BAD_FIELD = "bad_field"
    NON_FINITE = "non_finite"
    NON_UNIT_QUATERNION = "non_unit_quaternion"
    FUTURE_TIMESTAMP = "future_timestamp"
    KEY_MISMATCH = "key_mismatch"
    UNKNOWN_BODY = "unknown_body"
    OUT_OF_ORDER = "out_of_order"
    JUMP = "jump"

    def __str__(self) -> str:
        return self.value


#: Reasons that mean "the bytes themselves are not a valid pose".
BAD_PAYLOAD_REASONS = frozenset({RejectReason.BAD_SIZE, RejectReason.BAD_MAGIC, RejectReason.BAD_VERSION, RejectReason.BAD_FIELD})


class MocapError(Exception):
    """Base of every error raised by the mocap package."""


class PoseEncodeError(MocapError, ValueError):
    """A pose cannot be put on the wire (bad name, non-finite value, ...)."""


class PoseDecodeError(MocapError, ValueError):
    """A received pose was refused; ``reason`` says why."""

    reason: RejectReason = RejectReason.BAD_FIELD

    def __init__(self, detail: str) -> None:
        super().__init__(f"{self.reason.value}: {detail}")
        self.detail = detail


class PayloadSizeError(PoseDecodeError):
    reason = RejectReason.BAD_SIZE


class BadMagicError(PoseDecodeError):
    reason = RejectReason.BAD_MAGIC


class UnsupportedVersionError(PoseDecodeError):
    reason = RejectReason.BAD_VERSION


class MalformedFieldError(PoseDecodeError):
    """Flags, name length, name characters, padding or quality out of range."""

    reason = RejectReason.BAD_FIELD


class NonFiniteError(PoseDecodeError):
    reason = RejectReason.NON_FINITE


class NonUnitQuaternionError(PoseDecodeError):
    reason = RejectReason.NON_UNIT_QUATERNION


class FutureTimestampError(PoseDecodeError):
    reason = RejectReason.FUTURE_TIMESTAMP


class KeyMismatchError(PoseDecodeError):
    """The body named in the payload is not the body of the key expression."""

    reason = RejectReason.KEY_MISMATCH


class UnknownBodyError(PoseDecodeError):
    reason = RejectReason.UNKNOWN_BODY


class OutOfOrderError(PoseDecodeError):
    """Source timestamp not newer than the body's last accepted pose."""

    reason = RejectReason.OUT_OF_ORDER


class PoseJumpError(PoseDecodeError):
    """The body moved further than physically plausible since its last pose."""

    reason = RejectReason.JUMP


ERROR_FOR_REASON: dict[RejectReason, type[PoseDecodeError]] = {
    cls.reason: cls
    for cls in (
        PayloadSizeError,
        BadMagicError,
        UnsupportedVersionError,
        MalformedFieldError,
        NonFiniteError,
        NonUnitQuaternionError,
        FutureTimestampError,
        KeyMismatchError,
        UnknownBodyError,
        OutOfOrderError,
        PoseJumpError,
    )
}


class TransportError(MocapError):
    """Zenoh is missing, misconfigured or a session could not be opened."""


class ListenError(TransportError):
    """A listen endpoint could not be opened (port in use, address not on this machine)."""

    def __init__(self, endpoint: str, problem: str) -> None:
        super().__init__(f"cannot listen on {endpoint}: {problem}")
        self.endpoint = endpoint
        self.problem = problem


class SettingsError(MocapError, ValueError):
    """Transport or bridge settings are invalid; the message names the field."""


class BridgeError(MocapError):
    """A motion-capture system could not be reached or is not supported."""
