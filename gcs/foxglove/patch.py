"""Protobuf records encoded once, their doubles overwritten per tick with numpy.

Encoding a scene of 100 vehicles object by object through the SDK costs
about 1.6 ms a tick (18 ms at 1,000). The records of a tick differ from the
last tick's only in numbers (positions, colours), and a protobuf ``double``
is 8 fixed little-endian bytes, so each record is encoded once by the SDK
with a distinct placeholder value in every slot that changes; the byte
offsets of the placeholders are found once, and every tick writes all the
new values in one fancy-indexed assignment. Concatenated records of a
repeated field are the message with all of them (protobuf merge rule), so
the block's bytes append to any message that has that repeated field.

A patched slot must hold a placeholder that protobuf writes (proto3 omits a
``0.0``); writing ``0.0`` into it later is valid (the field is then present
with value 0).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

_DOUBLE = np.dtype("<f8")


class PlaceholderNotFound(ValueError):
    """A record does not contain one of its placeholders exactly once."""


def placeholders(count: int, base: float = 7.0e11) -> np.ndarray:
    """``count`` distinct doubles unlikely in any real message (distinct byte patterns)."""
    return base + np.arange(count, dtype=float) * 1.25 + 0.0625


class PatchedRecords:
    """Many encoded records whose placeholder doubles are replaced on every :meth:`encode`.

    Args:
        records: each record's bytes, every one holding each value of
            ``slots`` exactly once (as an 8-byte little-endian double).
        slots: ``(K,)`` the placeholder values, in the column order of the
            values :meth:`encode` takes.
    """

    def __init__(self, records: Sequence[bytes], slots: np.ndarray) -> None:
        slots = np.asarray(slots, dtype=float)
        patterns = [value.tobytes() for value in slots.astype(_DOUBLE)]
        offsets = np.empty((len(records), len(patterns)), dtype=np.int64)
        start = 0
        for row, record in enumerate(records):  # once, at set-up
            for column, pattern in enumerate(patterns):
                found = record.find(pattern)
                if found < 0 or record.find(pattern, found + 1) >= 0:
                    raise PlaceholderNotFound(f"record {row}: placeholder {slots[column]!r} not found exactly once")
                offsets[row, column] = start + found
            start += len(record)
        self.count = len(records)
        self.slot_count = len(patterns)
        self._template = np.frombuffer(b"".join(records), dtype=np.uint8).copy()
        self._index = (offsets[:, :, None] + np.arange(8)).reshape(-1)

    @property
    def size_bytes(self) -> int:
        return int(self._template.size)

    def encode(self, values: np.ndarray) -> bytes:
        """The records with ``values`` ``(N, K)`` in their slots, concatenated."""
        values = np.asarray(values, dtype=_DOUBLE)
        if values.shape != (self.count, self.slot_count):
            raise ValueError(f"values: expected shape {(self.count, self.slot_count)}, got {values.shape}")
        out = self._template.copy()
        out[self._index] = np.ascontiguousarray(values).view(np.uint8).reshape(-1)
        return out.tobytes()
