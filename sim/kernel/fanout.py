"""One item handed to many listeners; a listener that raises is logged, counted and skipped.

The world's collision and failsafe records, the telemetry groups, the mocap
hub's accepted poses and the telemetry bus's states and events all fan out
through :class:`Fanout`, so a broken listener never stops the others or the
loop that emits.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Generic, TypeVar

log = logging.getLogger(__name__)

T = TypeVar("T")


class Fanout(Generic[T]):
    """Listeners of one kind of item, called in the order they were added.

    Args:
        what: names the items in the log line of a failing listener.
    """

    def __init__(self, what: str) -> None:
        self._what = what
        self._listeners: list[Callable[[T], None]] = []
        self.errors = 0
        """Listener calls that raised, since creation."""

    def add(self, listener: Callable[[T], None]) -> Callable[[T], None]:
        """Call ``listener(item)`` on every :meth:`emit`; returns it (usable as a decorator)."""
        self._listeners.append(listener)
        return listener

    def subscribe(self, listener: Callable[[T], None]) -> Callable[[], None]:
        """:meth:`add` ``listener``; returns a function that removes it again (safe to call twice)."""
        self.add(listener)
        return lambda: self.remove(listener)

    def remove(self, listener: Callable[[T], None]) -> None:
        """Stop calling ``listener``; a listener not added is ignored."""
        if listener in self._listeners:
            self._listeners.remove(listener)

    def __len__(self) -> int:
        return len(self._listeners)

    def __bool__(self) -> bool:
        return bool(self._listeners)

    def emit(self, item: T) -> None:
        """Call every listener with ``item``; one may add or remove listeners while called."""
        for listener in tuple(self._listeners):
            try:
                listener(item)
            except Exception:  # a broken listener must not stop the others or the emitter
                self.errors += 1
                log.exception("%s listener %r failed on %.200r", self._what, listener, item)
