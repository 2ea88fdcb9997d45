"""Keep freed heap memory in the process while batches run.

A step of a batch of 2,000 runs makes dozens of numpy temporaries of a few
hundred kilobytes each. glibc's malloc gives blocks that large back to the
kernel when they are freed (as separate mappings, or by trimming the top of
the heap), so every new temporary faults its pages in again: on the paper's
protocol that kernel time was a large part of a step. Raising malloc's
mmap and trim thresholds keeps those blocks in the heap for reuse. The
numbers computed do not change; only where their memory comes from.

Only glibc has ``mallopt``; elsewhere :func:`keep_freed_memory` does nothing.
"""

from __future__ import annotations

import ctypes
import logging

_log = logging.getLogger(__name__)

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3

MMAP_THRESHOLD_BYTES = 32 * 2**20
"""Blocks below this come from the heap (glibc's largest allowed threshold on 64-bit systems)."""

TRIM_THRESHOLD_BYTES = 128 * 2**20
"""Free memory at the top of the heap is kept up to this much."""

_applied: bool | None = None


def keep_freed_memory() -> bool:
    """Set malloc's thresholds once per process; True if they are set (glibc), False where ``mallopt`` is missing."""
    global _applied
    if _applied is None:
        _applied = _set_thresholds()
    return _applied


def _set_thresholds() -> bool:
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (AttributeError, OSError, TypeError):  # no mallopt (not glibc), or no C library to open by None (Windows)
        _log.debug("no mallopt in this C library: freed memory is managed as the allocator chooses")
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)) and bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES))
