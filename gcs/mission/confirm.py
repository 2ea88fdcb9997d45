"""A second press that confirms the first: for the emergency stop.

One press of the interrupt key (Ctrl-C, the UI's ``e``) warns; a second one
within ``window_s`` of the warning confirms. A key held down repeats: one
press, a pause of the keyboard's repeat delay (typically 0.25-0.66 s), then
presses every 30-50 ms. So a press that comes less than ``min_gap_s`` after
the press before it, whichever that was, is the same key repeating and
counts for nothing; with ``min_gap_s`` above the repeat delay a held key
never confirms, however long it is held. A second press after the window is
a first press again.
"""

from __future__ import annotations

import enum

CONFIRM_WINDOW_S = 3.0
"""How long after the warning a second press confirms."""
MIN_CONFIRM_GAP_S = 0.8
"""A press sooner than this after the previous press is the key repeating (above the
usual keyboard repeat delays of 0.25-0.66 s)."""


class Press(enum.Enum):
    """What one press amounts to."""

    FIRST = "first"  # warn (and land all, for Ctrl-C)
    REPEAT = "repeat"  # the same key repeating, or pressed again too soon: ignored
    CONFIRMED = "confirmed"  # a separate second press within the window


class ConfirmWindow:
    """Classifies presses of one key by when they come (times on any monotonic clock)."""

    def __init__(self, window_s: float = CONFIRM_WINDOW_S, min_gap_s: float = MIN_CONFIRM_GAP_S) -> None:
        self.window_s = window_s
        self.min_gap_s = min_gap_s
        self._armed_at_s: float | None = None
        self._last_press_s: float | None = None

    def press(self, now_s: float) -> Press:
        last_press_s, self._last_press_s = self._last_press_s, now_s
        if last_press_s is not None and now_s - last_press_s < self.min_gap_s:
            return Press.REPEAT
        armed_at_s = self._armed_at_s
        if armed_at_s is not None and now_s - armed_at_s <= self.window_s:
            self._armed_at_s = None
            return Press.CONFIRMED
        self._armed_at_s = now_s
        return Press.FIRST

    def reset(self) -> None:
        self._armed_at_s = None
        self._last_press_s = None
