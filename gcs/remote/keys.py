"""The key expressions of one mission's console traffic, all under ``<prefix>/<mission>``.

| key | what | how |
| --- | --- | --- |
| ``<root>/states`` | vehicle states changed since the last sample | put, a few per second |
| ``<root>/progress`` | the latest :class:`~gcs.mission.progress.MissionProgress` | put |
| ``<root>/events`` | events since the last sample | put |
| ``<root>/end`` | the run summary, once | put |
| ``<root>/info`` | the mission's description and what the console may do | queryable |
| ``<root>/command`` | an operator command; the reply is its result | queryable |
"""

from __future__ import annotations

import re
from dataclasses import dataclass

DEFAULT_PREFIX = "flysafe/console"
_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]")
_PREFIX = re.compile(r"[A-Za-z0-9_.-]+(/[A-Za-z0-9_.-]+)*")


class ConsoleKeyError(ValueError):
    """A prefix that is no plain Zenoh key (no wildcards, no empty chunks)."""


def mission_chunk(name: str) -> str:
    """A mission name as one key chunk: characters other than letters, digits, ``_.-`` become ``_``."""
    return _UNSAFE.sub("_", name) or "_"


@dataclass(frozen=True)
class ConsoleKeys:
    """Where one mission publishes and answers."""

    root: str

    @classmethod
    def of(cls, mission_name: str, prefix: str = DEFAULT_PREFIX) -> ConsoleKeys:
        if _PREFIX.fullmatch(prefix) is None:
            raise ConsoleKeyError(f"console.prefix: {prefix!r} is not a key like 'flysafe/console' (letters, digits, _ . - and /)")
        return cls(f"{prefix}/{mission_chunk(mission_name)}")

    @property
    def states(self) -> str:
        return f"{self.root}/states"

    @property
    def progress(self) -> str:
        return f"{self.root}/progress"

    @property
    def events(self) -> str:
        return f"{self.root}/events"

    @property
    def end(self) -> str:
        return f"{self.root}/end"

    @property
    def info(self) -> str:
        return f"{self.root}/info"

    @property
    def discovery(self) -> str:
        """``<prefix>/*/info``: what a console asks to find the missions under a prefix."""
        return f"{self.root.rsplit('/', 1)[0]}/*/info"

    @property
    def command(self) -> str:
        return f"{self.root}/command"

    @property
    def streams(self) -> tuple[str, ...]:
        """The keys the GCS puts on."""
        return (self.states, self.progress, self.events, self.end)
