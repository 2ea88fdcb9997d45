"""Events of the remote console: a command from a remote console refused before it reached the mission, and where
the GCS listens for consoles. (A command the mission takes or refuses is its ``operator`` event, ``source`` naming the console.)"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from drivers.events import Event


@dataclass(frozen=True)
class RemoteCommandRefused(Event):
    """A remote console's command refused before it reached the mission: a read-only console, or malformed."""

    command: str = ""  # the command as described, or the raw text when it could not be read
    console: str = ""

    kind: ClassVar[str] = "remote_command_refused"


@dataclass(frozen=True)
class ConsoleListening(Event):
    """The GCS publishes its state for remote consoles at ``endpoints``; ``commands`` says whether it takes any."""

    endpoints: tuple[str, ...] = ()
    commands: bool = False

    kind: ClassVar[str] = "console_listening"
