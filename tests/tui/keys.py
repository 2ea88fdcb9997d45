"""Key presses for pilot tests of the console over fast missions."""

from __future__ import annotations

import asyncio

from textual import events
from textual.keys import _character_to_key
from textual.pilot import Pilot

KEY_HANDLED_TIMEOUT_S = 30.0
"""How long a key may wait for the app to handle it (a generous bound for a busy machine)."""


async def press(pilot: Pilot, *keys: str) -> None:
    """Press keys as the terminal sends them, each handled by the app before the next.

    Textual's ``pilot.press`` waits for the process to go idle after each key
    (up to a second); a fast mission never lets it. Here each key goes into the
    app's message queue as the driver would put it, followed by a callback
    that runs once the app has taken the messages before it (and redraws, as
    its refresh timer would): the keys arrive in order, one after the other.
    The app forwards a key to the focused widget, whose bindings may run a
    moment later: a test waits for what a key does (``until``), not a fixed time.
    """
    app = pilot.app
    assert app._driver is not None, "the app is running"
    for key in keys:
        name = _character_to_key(key) if len(key) == 1 and not key.isalnum() else key
        event = events.Key(name, key if len(key) == 1 else None)
        event.set_sender(app)
        handled = asyncio.Event()

        def redrawn(handled: asyncio.Event = handled) -> None:
            refresh_view = getattr(app, "refresh_view", None)  # the console's redraw; other apps draw themselves
            if refresh_view is not None:
                refresh_view()
            handled.set()

        assert app.post_message(event) and app.call_later(redrawn), "the app takes messages"
        await asyncio.wait_for(handled.wait(), KEY_HANDLED_TIMEOUT_S)
