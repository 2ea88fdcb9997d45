"""The mission's :class:`Outcome` and :class:`Phase` (defined in :mod:`gcs.outcome`, below the events)."""

from gcs.outcome import Outcome, Phase

__all__ = ["Outcome", "Phase"]
