"""A second press that confirms the first: for the emergency stop.

One press of the interrupt key (Ctrl-C, the UI's ``e``) warns; a second one
within ``window_s`` of the warning confirms. A press sooner than
``min_gap_s`` after the warning is the same keypress repeating (key
auto-repeat, a bouncing key, a held Ctrl-C) and confirms nothing. A second
press after the window is a first press again.
"""

from __future__ import annotations

import enum

CONFIRM_WINDOW_S = 3.0
"""How long after the warning a second press confirms."""
MIN_CONFIRM_GAP_S = 0.3
"""A second press sooner than this after the first is the same keypress repeating."""


class Press(enum.Enum):
    """What one press amounts to."""

    FIRST = "first"  # warn (and land all, for Ctrl-C)
    REPEAT = "repeat"  # the same keypress again: ignored
    CONFIRMED = "confirmed"  # the second press within the window


class ConfirmWindow:
    """Classifies presses of one key by when they come (times on any monotonic clock)."""

    def __init__(self, window_s: float = CONFIRM_WINDOW_S, min_gap_s: float = MIN_CONFIRM_GAP_S) -> None:
        self.window_s = window_s
        self.min_gap_s = min_gap_s
        self._armed_at_s: float | None = None

    def press(self, now_s: float) -> Press:
        armed_at_s = self._armed_at_s
        if armed_at_s is not None and now_s - armed_at_s < self.min_gap_s:
            return Press.REPEAT
        if armed_at_s is not None and now_s - armed_at_s <= self.window_s:
            self._armed_at_s = None
            return Press.CONFIRMED
        self._armed_at_s = now_s
        return Press.FIRST

    def reset(self) -> None:
        self._armed_at_s = None
