"""Typed errors of the safety supervisor."""

from __future__ import annotations


class SafetyError(ValueError):
    """Base of every error :mod:`gcs.safety` raises."""


class SafetySetupError(SafetyError):
    """The supervisor cannot be built from these settings (e.g. an empty geofence)."""


class SafetyInputError(SafetyError):
    """A snapshot, setpoint array or state does not fit the supervisor (shape, count)."""
