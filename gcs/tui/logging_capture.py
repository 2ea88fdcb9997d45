"""While the operator UI owns the terminal, log records go to its log, not to stderr.

A handler writing to the terminal under a full-screen UI would tear the
screen; :func:`capture_logging` takes the root logger's console handlers out
for the UI's lifetime and shows records of ``level`` and above as lines of
the operator's log instead. File handlers are left alone.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable

from gcs.tui.view import Level, OperatorView

_LEVELS = {logging.WARNING: Level.WARNING, logging.ERROR: Level.ERROR, logging.CRITICAL: Level.ERROR}


class ViewLogHandler(logging.Handler):
    """Log records as lines of an :class:`OperatorView`'s log."""

    def __init__(self, view: OperatorView, now_s: Callable[[], float], level: int = logging.WARNING) -> None:
        super().__init__(level)
        self.view = view
        self.now_s = now_s

    def emit(self, record: logging.LogRecord) -> None:
        try:
            level = _LEVELS.get(record.levelno, Level.ERROR if record.levelno > logging.ERROR else Level.INFO)
            self.view.note(self.now_s(), level, f"{record.name}: {record.getMessage()}")
        except Exception:  # noqa: BLE001 - logging must never raise into the caller
            self.handleError(record)


def _is_console(handler: logging.Handler) -> bool:
    stream = getattr(handler, "stream", None)
    return (
        isinstance(handler, logging.StreamHandler)
        and not isinstance(handler, logging.FileHandler)
        and stream in (sys.stderr, sys.stdout, sys.__stderr__, sys.__stdout__)
    )


def capture_logging(view: OperatorView, now_s: Callable[[], float], level: int = logging.WARNING) -> Callable[[], None]:
    """Send log records to ``view`` (stamped with ``now_s()``) instead of the console; returns the function that undoes it."""
    root = logging.getLogger()
    console = [handler for handler in root.handlers if _is_console(handler)]
    for handler in console:
        root.removeHandler(handler)
    capture = ViewLogHandler(view, now_s, level)
    root.addHandler(capture)

    def restore() -> None:
        root.removeHandler(capture)
        for handler in console:
            root.addHandler(handler)

    return restore
