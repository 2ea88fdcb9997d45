"""One algorithm per swarm of a batch, so runs of different algorithms step together.

The batched experiment engine steps runs of all four algorithms of one swarm
size as one batch: the per-step cost of numpy's calls is then paid once per
size instead of once per (algorithm, size). :class:`AlgorithmMix` names each
swarm's algorithm; :func:`gcs.swarm.update.next_velocity` takes it in place
of one :class:`AlgorithmName` and gives every swarm exactly the velocities
its own algorithm would (the same numbers, bit for bit, as a batch of that
algorithm alone).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gcs.swarm.params import AlgorithmName

ALGORITHM_ORDER: tuple[AlgorithmName, ...] = tuple(AlgorithmName)
"""The code of an algorithm in :attr:`AlgorithmMix.codes` is its index here."""


@dataclass(frozen=True)
class AlgorithmMix:
    """The algorithm of each swarm of a 1-D batch: ``codes`` ``(R,)``, indices into :data:`ALGORITHM_ORDER`."""

    codes: np.ndarray

    def __post_init__(self) -> None:
        codes = np.asarray(self.codes)
        if codes.ndim != 1 or not np.issubdtype(codes.dtype, np.integer):
            raise ValueError(f"AlgorithmMix.codes must be a 1-D integer array, got {codes.dtype} of shape {codes.shape}")
        if codes.size and not (codes.min() >= 0 and codes.max() < len(ALGORITHM_ORDER)):
            raise ValueError(f"AlgorithmMix.codes must lie in 0..{len(ALGORITHM_ORDER) - 1}")

    @classmethod
    def of(cls, algorithms: Sequence[AlgorithmName], runs: Sequence[int]) -> AlgorithmMix:
        """``runs[j]`` swarms of ``algorithms[j]``, in that order."""
        codes = [ALGORITHM_ORDER.index(AlgorithmName(algorithm)) for algorithm in algorithms]
        return cls(np.repeat(np.asarray(codes, dtype=np.int8), np.asarray(runs, dtype=np.intp)))

    def mask(self, *algorithms: AlgorithmName) -> np.ndarray:
        """``(R,)``: True for the swarms flying any of ``algorithms``."""
        chosen = np.zeros(self.codes.shape, dtype=bool)
        for algorithm in algorithms:  # a few algorithms, not swarms
            chosen |= self.codes == ALGORITHM_ORDER.index(algorithm)
        return chosen

    def select(self, runs: np.ndarray) -> AlgorithmMix:
        """Keep the swarms ``runs`` (an index or mask)."""
        return AlgorithmMix(self.codes[runs])
