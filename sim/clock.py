"""The clock moved to :mod:`sim.kernel.clock`; these names stay importable from here."""

from __future__ import annotations

from sim.kernel.clock import Clock, ClockTimeout, SimClock, Stepper, WallClock, wait_for

__all__ = ["Clock", "ClockTimeout", "SimClock", "Stepper", "WallClock", "wait_for"]
