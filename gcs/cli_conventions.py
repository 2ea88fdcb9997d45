"""What every ``flysafe`` command shares on its command line: global options, old flag names, exit codes.

- **Global options anywhere.** ``-v``/``--verbose`` and ``-q``/``--quiet``
  are accepted before or after any sub-command (:func:`add_global_options`
  gives every parser of the tree its own copy, :func:`verbosity` adds them up).
- **One name per idea.** A renamed flag keeps its old name for one release
  as a hidden alias (:func:`add_deprecated_alias`); using it works as before
  and logs a warning naming the new flag (:func:`log_deprecations`).
- **Exit codes in ``--help``.** :func:`add_exit_code_epilogs` writes each
  command's exit codes (:data:`EXIT_CODES`) into its help epilog.

This module imports nothing of the ``flysafe`` commands, so every command
module (and the standalone ``python -m gcs.cli_sim`` parsers) can use it.
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Iterator, Sequence
from importlib.metadata import PackageNotFoundError, version
from typing import Any

log = logging.getLogger("flysafe.cli")

DEPRECATIONS_DEST = "_deprecated_flags"
"""Namespace attribute where the deprecated flags used on the command line are noted."""

_VERBOSE_PREFIX = "_verbose_level_"
_QUIET_PREFIX = "_quiet_level_"

_OK = "0  success"
_BAD_INPUT = "2  bad input: a bad option or file; nothing started"

EXIT_CODES: dict[str, tuple[str, ...]] = {
    "": (_OK, "1  the command failed (see the command's own --help)", "2  bad input (an unknown command or option)"),
    "run": (
        "0  the mission found every goal",
        "1  it did not: timeout, abort (Ctrl-C, SIGTERM, land all), failed preflight, lost links, a failure; what flew has landed",
        "2  bad input: the mission file, an option, --vehicle, an unwritable flight log; nothing started",
    ),
    "preflight": (
        "0  every vehicle passed every check",
        "1  a check failed, a vehicle could not be connected or checked, or the check was interrupted (Ctrl-C, SIGTERM)",
        "2  bad input: the mission file, an option, --vehicle; nothing was connected",
    ),
    "validate": ("0  the mission file passed the whole dry run", "2  it did not (every problem is printed), or bad --vehicle"),
    "log": (
        "0  the log was read whole",
        "1  the log is truncated or damaged: what could be read was used and is reported",
        "2  bad input: no such file, not an MCAP or .tlog file, not a FlySafe log, an unwritable output folder",
    ),
    "log show": (
        "0  the log was read whole",
        "1  the log is truncated or damaged: what could be read is summarised",
        "2  bad input: no such file, not an MCAP or .tlog file, not a FlySafe log",
    ),
    "log plot": (
        "0  the log was read whole and every plot written",
        "1  the log is truncated or damaged: what could be read was plotted",
        "2  bad input: no such file, not a FlySafe log, an unwritable output folder",
    ),
    "log export": (
        "0  the log was read whole and every CSV written",
        "1  the log is truncated or damaged: what could be read was exported",
        "2  bad input: no such file, not an MCAP file, an unwritable output folder",
    ),
    "replay": (
        "0  the replay was closed (q) on a log read whole",
        "1  the log is truncated or damaged: what could be read was replayed",
        "2  bad input: no such file, not a FlySafe log, a bad --speed",
    ),
    "ui": (
        "0  the console was closed, or the --send command was accepted",
        "1  the --send command was refused (read-only GCS, unknown vehicle, the mission's own checks)",
        "2  bad input, or no GCS answered at the endpoint within --timeout-s",
    ),
    "experiment paper": (_OK + ": results written", _BAD_INPUT),
    "experiment sweep": (_OK + ": results written", _BAD_INPUT),
    "experiment obstacles": (_OK + ": results written", _BAD_INPUT),
    "experiment decentralised": (_OK + ": results written", _BAD_INPUT),
    "mocap bridge": (
        "0  stopped cleanly (--frames, --duration-s, Ctrl-C or SIGTERM)",
        "1  the motion-capture system or Zenoh failed",
        "2  bad input: an option, or the endpoint is in use",
    ),
    "mocap echo": (
        "0  --count poses printed, or Ctrl-C",
        "1  --timeout-s passed first, or Zenoh failed",
        "2  bad input: an option, or the endpoint is in use",
    ),
    "mocap sim": (
        "0  stopped cleanly (--duration-s, Ctrl-C or SIGTERM)",
        "1  Zenoh failed",
        "2  bad input: the mission file, an option, or the endpoint is in use",
    ),
    "sim mavlink": ("0  served until --duration-s or Ctrl-C, then reported", _BAD_INPUT),
    "sim crazyflie": ("0  served until --duration-s or Ctrl-C, then reported", _BAD_INPUT),
}
"""Each command's exit codes, as its ``--help`` shows them, keyed by the words of the command."""


def software_version() -> str:
    """The installed ``flysafe`` version ("unknown" when run from a tree that was never installed)."""
    try:
        return version("flysafe")
    except PackageNotFoundError:
        return "unknown"


def add_version_option(parser: argparse.ArgumentParser) -> None:
    """``--version``: print ``flysafe <version>`` and exit 0."""
    parser.add_argument("--version", action="version", version=f"flysafe {software_version()}")


def walk_parsers(parser: argparse.ArgumentParser, words: tuple[str, ...] = ()) -> Iterator[tuple[tuple[str, ...], argparse.ArgumentParser]]:
    """``parser`` and every sub-command parser below it, each with its command words (aliases skipped)."""
    yield words, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            seen: set[int] = set()
            for name, child in action.choices.items():
                if id(child) in seen:
                    continue
                seen.add(id(child))
                yield from walk_parsers(child, (*words, name))


def add_global_options(parser: argparse.ArgumentParser) -> None:
    """``-v``/``--verbose`` and ``-q``/``--quiet`` on ``parser`` and on every sub-command parser below it.

    Each level counts into its own attribute (argparse copies a sub-command's
    namespace over its parent's), so ``flysafe -v run m.yaml -v`` is ``-vv``.
    """
    for words, each in walk_parsers(parser):
        group = each.add_argument_group("global options (accepted before or after the command)")
        depth = len(words)
        group.add_argument(
            "-v",
            "--verbose",
            action="count",
            dest=f"{_VERBOSE_PREFIX}{depth}",
            default=argparse.SUPPRESS,
            help="more logging (-v info, -vv debug)",
        )
        group.add_argument(
            "-q", "--quiet", action="count", dest=f"{_QUIET_PREFIX}{depth}", default=argparse.SUPPRESS, help="less logging (errors only)"
        )


def verbosity(args: argparse.Namespace) -> int:
    """The ``-v`` count minus the ``-q`` count, over every level of the command line."""
    values = vars(args)
    verbose = sum(int(value) for key, value in values.items() if key.startswith(_VERBOSE_PREFIX))
    quiet = sum(int(value) for key, value in values.items() if key.startswith(_QUIET_PREFIX))
    return verbose - quiet


def configure_logging(level_steps: int) -> None:
    """Warnings by default; each step up (``-v``) one level more detail, each step down (``-q``) one less."""
    level = min(logging.CRITICAL, max(logging.DEBUG, logging.WARNING - 10 * level_steps))
    logging.basicConfig(level=level, format="%(asctime)s %(levelname)-7s %(name)s: %(message)s")


EXIT_CODES_HEADING = "exit codes:"


def exit_codes_text(lines: tuple[str, ...]) -> str:
    """The ``exit codes:`` block of a help epilog (each line ``"N  meaning"``)."""
    return EXIT_CODES_HEADING + "\n" + "\n".join(f"  {line}" for line in lines)


def declare_exit_codes(parser: argparse.ArgumentParser, *lines: str) -> None:
    """Put a command's exit codes in its ``--help`` (for a command not in :data:`EXIT_CODES`)."""
    text = exit_codes_text(lines)
    parser.epilog = f"{parser.epilog}\n\n{text}" if parser.epilog else text
    if parser.formatter_class is argparse.HelpFormatter:
        parser.formatter_class = argparse.RawDescriptionHelpFormatter


def add_exit_code_epilogs(parser: argparse.ArgumentParser, codes: dict[str, tuple[str, ...]] | None = None) -> None:
    """Every parser of the tree that has an entry in ``codes`` (default :data:`EXIT_CODES`) lists its exit codes in ``--help``
    (unless it declared its own with :func:`declare_exit_codes`)."""
    table = EXIT_CODES if codes is None else codes
    for words, each in walk_parsers(parser):
        lines = table.get(" ".join(words))
        if lines is not None and EXIT_CODES_HEADING not in (each.epilog or ""):
            declare_exit_codes(each, *lines)


class _DeprecatedAlias(argparse.Action):
    """The old name of a renamed flag: does what the new flag does and notes that it was used."""

    def __init__(self, option_strings: Sequence[str], dest: str, *, target: argparse.Action, **_: Any) -> None:
        super().__init__(
            option_strings,
            dest,
            nargs=target.nargs,
            const=target.const,
            default=argparse.SUPPRESS,
            type=target.type if not isinstance(target.type, str) else None,
            choices=target.choices,
            help=argparse.SUPPRESS,
            metavar=target.metavar,
        )
        self.target = target

    def __call__(
        self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any, option_string: str | None = None
    ) -> None:
        new_name = self.target.option_strings[0]
        notes: list[str] = list(getattr(namespace, DEPRECATIONS_DEST, []))
        notes.append(f"{option_string} is deprecated and will be removed in the next release; use {new_name}")
        setattr(namespace, DEPRECATIONS_DEST, notes)
        self.target(parser, namespace, values, new_name)


def add_deprecated_alias(parser: argparse.ArgumentParser, old: str, new: str) -> None:
    """Accept ``old`` as a hidden alias of the existing flag ``new`` for one release, with a warning."""
    target = parser._option_string_actions.get(new)
    if target is None:
        raise ValueError(f"cannot alias {old} to {new}: {parser.prog} has no {new} option")
    if old in parser._option_string_actions:
        raise ValueError(f"cannot alias {old} to {new}: {parser.prog} already has {old}")
    parser.add_argument(old, action=_DeprecatedAlias, dest=target.dest, target=target)


def deprecation_notes(args: argparse.Namespace) -> list[str]:
    """The warnings about deprecated flags this command line used, in order."""
    return list(getattr(args, DEPRECATIONS_DEST, []))


def log_deprecations(args: argparse.Namespace) -> None:
    """Log each deprecated flag that was used (call after logging is configured)."""
    for note in deprecation_notes(args):
        log.warning("%s", note)


def apply_conventions(parser: argparse.ArgumentParser, codes: dict[str, tuple[str, ...]] | None = None) -> argparse.ArgumentParser:
    """``--version``, the global options on every level and the exit-code epilogs, on a finished parser tree."""
    add_version_option(parser)
    add_global_options(parser)
    add_exit_code_epilogs(parser, codes)
    return parser
