"""Typed errors of the flight log."""

from __future__ import annotations


class FlightLogError(Exception):
    """A flight log cannot be written or read: the message says which file and why."""
