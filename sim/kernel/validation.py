"""Small checks on numbers and arrays, shared by every layer (sim is at the bottom).

Each takes the error type to raise, so a layer reports bad input with its own
typed error while the rule itself is written once.
"""

from __future__ import annotations

import math

import numpy as np


def frozen_array(values: object, name: str, shape: tuple[int, ...], dtype: type = float, error: type[Exception] = ValueError) -> np.ndarray:
    """``values`` as a read-only array of ``shape``; ``error`` names ``name`` when it is not."""
    try:
        array: np.ndarray = np.array(values, dtype=dtype)
    except (TypeError, ValueError):
        raise error(f"{name}: expected numbers of shape {shape}, got {values!r:.80}") from None
    if array.shape != shape:
        raise error(f"{name}: expected shape {shape}, got {array.shape}")
    array.flags.writeable = False
    return array


def finite_vector3(value: object, name: str, error: type[Exception] = ValueError) -> np.ndarray:
    """3 finite numbers as a (writable) array; ``error`` names ``name`` when they are not."""
    try:
        array = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise error(f"{name} must be 3 numbers, got {value!r}") from None
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise error(f"{name} must be 3 finite numbers, got {value!r}")
    return array


def _finite_real(value: object, name: str, rule: str, error: type[Exception]) -> float:
    """``value`` as float when it is a finite real number (Python or numpy), not a bool."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise error(f"{name} must be a finite number {rule}, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise error(f"{name} must be a finite number {rule}, got {value!r}")
    return number


def positive(value: object, name: str, error: type[Exception] = ValueError) -> float:
    """A finite number > 0 (not a bool), as float; ``error`` names ``name`` when it is not."""
    number = _finite_real(value, name, "> 0", error)
    if not number > 0:
        raise error(f"{name} must be a finite number > 0, got {value!r}")
    return number


def non_negative(value: object, name: str, error: type[Exception] = ValueError) -> float:
    """A finite number >= 0 (not a bool), as float; ``error`` names ``name`` when it is not."""
    number = _finite_real(value, name, ">= 0", error)
    if not number >= 0:
        raise error(f"{name} must be a finite number >= 0, got {value!r}")
    return number
