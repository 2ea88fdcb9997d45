"""Validation moved to :mod:`sim.kernel.validation`; these names stay importable from here."""

from __future__ import annotations

from sim.kernel.validation import finite_vector3, frozen_array, non_negative, positive

__all__ = ["finite_vector3", "frozen_array", "non_negative", "positive"]
