"""Events of the remote console: a command that came over Zenoh, accepted or refused, and the publisher's health."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from drivers.events import Event


@dataclass(frozen=True)
class RemoteCommandAccepted(Event):
    """A remote console's command the mission took (the mission's own ``operator`` event follows)."""

    command: str = ""  # the command, as OperatorCommand.describe() gives it
    console: str = ""  # the name the console gave (it is the access control that vouches for the identity)

    kind: ClassVar[str] = "remote_command"


@dataclass(frozen=True)
class RemoteCommandRefused(Event):
    """A remote console's command that was refused: read-only console, malformed, or refused by the mission."""

    command: str = ""  # the command as described, or the raw text when it could not be read
    console: str = ""

    kind: ClassVar[str] = "remote_command_refused"


@dataclass(frozen=True)
class ConsoleListening(Event):
    """The GCS publishes its state for remote consoles at ``endpoints``; ``commands`` says whether it takes any."""

    endpoints: tuple[str, ...] = ()
    commands: bool = False

    kind: ClassVar[str] = "console_listening"
