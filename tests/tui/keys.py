"""Key presses for pilot tests of the console over fast missions."""

from __future__ import annotations

from textual import events
from textual.keys import _character_to_key
from textual.pilot import Pilot


async def press(pilot: Pilot, *keys: str) -> None:
    """Press keys as the terminal sends them. Textual's ``pilot.press`` waits for the process to go idle
    after each key (up to a second); a fast mission never lets it, so this hands the keys over and
    lets the app handle them without that wait."""
    app = pilot.app
    driver = app._driver
    assert driver is not None, "the app is running"
    for key in keys:
        name = _character_to_key(key) if len(key) == 1 and not key.isalnum() else key
        event = events.Key(name, key if len(key) == 1 else None)
        event.set_sender(app)
        driver.send_message(event)
        await pilot.pause(0.01)
