"""The command line's words before parsing: which command group runs, and ``log LOG`` as ``log show LOG``."""

from __future__ import annotations

from collections.abc import Sequence

LOG_ACTIONS = ("show", "plot", "export")


def command_word(argv: Sequence[str]) -> str | None:
    """The sub-command named on the command line (the first word that is not an option), if any.

    The global options (``-v``, ``-q``, ``--version``) take no value, so the
    first other word is the command.
    """
    return next((word for word in argv if not word.startswith("-")), None)


def with_default_log_action(argv: Sequence[str]) -> list[str]:
    """``flysafe log LOG`` as ``flysafe log show LOG`` (the command before actions existed keeps working)."""
    words = list(argv)
    positionals = [index for index, word in enumerate(words) if not word.startswith("-")]
    if not positionals or words[positionals[0]] != "log":
        return words
    after = positionals[1:]
    if any(word in ("-h", "--help") for word in words) and not after:
        return words
    if after and words[after[0]] in LOG_ACTIONS:
        return words
    return [*words[: positionals[0] + 1], "show", *words[positionals[0] + 1 :]]
