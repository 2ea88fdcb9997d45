"""Random numbers with one stream per run, drawn for a whole batch at once.

A batch of runs drawn from one shared ``numpy.random.Generator`` gives run
``k`` different numbers depending on how many runs share the batch. Here
every run owns a SplitMix64 stream (the generator behind Java's
``SplittableRandom``): its ``j``-th 64-bit word is
``mix(key + (j + 1) * GAMMA)``, so any position of any run's stream is
computed directly, for the whole batch in a few vectorised integer
operations. Runs advance in lockstep (each draw takes the same count of
numbers from every active run), so run ``k`` sees the same numbers whether it
is batched with 9 others or 499, and dropping finished runs
(:meth:`RunStreams.select`) does not disturb the others.

:class:`RunStreams` offers the two ``Generator`` methods the algorithms use
(``random`` and ``normal``, the leading axis being the run), so it can be
passed wherever :mod:`gcs.swarm.update` takes an ``rng``.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

GAMMA = np.uint64(0x9E3779B97F4A7C15)
_MIX_1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX_2 = np.uint64(0x94D049BB133111EB)
_TO_UNIT = 2.0**-53
_SHIFT = np.uint64(11)
_SHIFT_1, _SHIFT_2, _SHIFT_3 = np.uint64(30), np.uint64(27), np.uint64(31)


class UniformSource(Protocol):
    """What the velocity updates need of a random source (a ``numpy.random.Generator`` has it)."""

    def random(self, size: tuple[int, ...]) -> np.ndarray: ...


def mix64(z: np.ndarray, *, in_place: bool = False) -> np.ndarray:
    """SplitMix64's finaliser over a ``uint64`` array (wrapping arithmetic); ``z`` is left unchanged unless ``in_place``."""
    if not in_place:
        z = z.copy()
    shifted = np.empty_like(z)
    # In place: the same arithmetic without a new array per operation.
    z ^= np.right_shift(z, _SHIFT_1, out=shifted)
    z *= _MIX_1
    z ^= np.right_shift(z, _SHIFT_2, out=shifted)
    z *= _MIX_2
    z ^= np.right_shift(z, _SHIFT_3, out=shifted)
    return z


def run_keys(seed: int, first_run: int, runs: int) -> np.ndarray:
    """The stream keys of runs ``first_run .. first_run + runs - 1`` of a cell with ``seed``.

    A key depends on the seed and the run's index alone.
    """
    if runs < 0 or first_run < 0:
        raise ValueError(f"run_keys: runs and first_run must be >= 0, got runs={runs}, first_run={first_run}")
    base = mix64(np.array([seed % 2**64], dtype=np.uint64))[0]
    index = np.arange(first_run, first_run + runs, dtype=np.uint64)
    with np.errstate(over="ignore"):
        return mix64(base + (index + np.uint64(1)) * GAMMA)


class RunStreams:
    """One SplitMix64 stream per run; draws return arrays of shape ``(runs, ...)``."""

    def __init__(self, keys: np.ndarray) -> None:
        keys = np.asarray(keys)
        if keys.ndim != 1 or keys.dtype != np.uint64:
            raise ValueError(f"RunStreams: keys must be a 1-D uint64 array, got {keys.dtype} of shape {keys.shape}")
        self.keys = keys
        self.position = 0  # words drawn so far from every stream

    @classmethod
    def for_runs(cls, seed: int, runs: int, first_run: int = 0) -> RunStreams:
        return cls(run_keys(seed, first_run, runs))

    @property
    def runs(self) -> int:
        return len(self.keys)

    def select(self, runs: np.ndarray) -> None:
        """Keep the streams of ``runs`` (an index or mask over the runs)."""
        self.keys = self.keys[runs]

    def _words(self, per_run: int) -> np.ndarray:
        offsets = np.arange(self.position + 1, self.position + 1 + per_run, dtype=np.uint64) * GAMMA
        self.position += per_run
        # Array arithmetic on uint64 wraps modulo 2**64 without a warning, as SplitMix64 needs.
        return mix64(self.keys[:, None] + offsets[None, :], in_place=True)

    def random(self, size: tuple[int, ...]) -> np.ndarray:
        """Uniform on [0, 1), ``size[0]`` must be the number of runs."""
        shape = tuple(size)
        if not shape or shape[0] != len(self.keys):
            raise ValueError(f"RunStreams.random: the leading axis must be the {len(self.keys)} runs, got shape {shape}")
        per_run = math.prod(shape[1:])
        words = self._words(per_run)
        words >>= _SHIFT
        return (words * _TO_UNIT).reshape(shape)

    def uniform(self, low: np.ndarray | float, high: np.ndarray | float, size: tuple[int, ...]) -> np.ndarray:
        """Uniform on [low, high) (broadcast against ``size``)."""
        low_a, high_a = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
        return low_a + (high_a - low_a) * self.random(size)

    def normal(self, size: tuple[int, ...]) -> np.ndarray:
        """Standard normal (Box-Muller on two uniforms per number)."""
        u1 = self.random(size)
        u2 = self.random(size)
        return np.sqrt(-2.0 * np.log1p(-u1)) * np.cos(2.0 * np.pi * u2)
