"""The ``flysafe`` command line: one module per command group, gathered here.

``flysafe`` is :func:`main`; ``python -m gcs.cli`` runs it too. The
``experiment``, ``sim`` and ``mocap`` groups live in :mod:`gcs.cli_experiment`,
:mod:`gcs.cli_sim` (with :mod:`gcs.cli_sim_crazyflie`) and :mod:`gcs.cli_mocap`.

A command loads only its own group's module (:data:`COMMAND_GROUPS`): the
mission commands need the whole GCS, ``flysafe mocap echo`` only the mocap
package, and each starts in the time its own imports take. ``--help``
without a command, or an unknown command, loads every group.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Callable, Sequence
from typing import NamedTuple

from gcs.cli.argv import command_word, with_default_log_action
from gcs.cli.exits import EXIT_BAD_INPUT, EXIT_MISSION_UNSUCCESSFUL, EXIT_OK, Commands
from gcs.cli_conventions import apply_conventions, configure_logging, log_deprecations, verbosity

__all__ = ["COMMAND_GROUPS", "EXIT_BAD_INPUT", "EXIT_MISSION_UNSUCCESSFUL", "EXIT_OK", "build_parser", "main"]


class CommandGroup(NamedTuple):
    """Commands registered by one module's ``add_*`` function."""

    commands: tuple[str, ...]
    module: str
    register: str

    def add_to(self, commands: Commands) -> None:
        register: Callable[[Commands], None] = getattr(importlib.import_module(self.module), self.register)
        register(commands)


COMMAND_GROUPS: tuple[CommandGroup, ...] = (
    CommandGroup(("run", "preflight"), "gcs.cli.mission", "add_mission_commands"),
    CommandGroup(("validate",), "gcs.cli.validate", "add_validate_command"),
    CommandGroup(("log",), "gcs.cli.log", "add_log_command"),
    CommandGroup(("replay",), "gcs.cli.replay", "add_replay_command"),
    CommandGroup(("ui",), "gcs.cli.ui", "add_ui_command"),
    CommandGroup(("experiment",), "gcs.cli_experiment", "add_experiment_commands"),
    CommandGroup(("mocap",), "gcs.cli_mocap", "add_mocap_commands"),
    CommandGroup(("sim",), "gcs.cli_sim", "add_sim_commands"),
)
"""Every ``flysafe`` command group, in the order ``--help`` lists them."""


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The ``flysafe`` parser: every command, or only the group of ``command`` when it names one."""
    parser = argparse.ArgumentParser(prog="flysafe", description="Ground-control station for aerial swarms (FFPSO).")
    commands = parser.add_subparsers(dest="command", required=True)
    chosen = [group for group in COMMAND_GROUPS if command in group.commands] or COMMAND_GROUPS
    for group in chosen:
        group.add_to(commands)
    return apply_conventions(parser)


def main(argv: Sequence[str] | None = None) -> int:
    """``flysafe ...``: parse the command line, set up logging, run the command; returns its exit code."""
    words = with_default_log_action(sys.argv[1:] if argv is None else argv)
    args = build_parser(command_word(words)).parse_args(words)
    configure_logging(verbosity(args))
    log_deprecations(args)
    try:
        return int(args.func(args))
    except BrokenPipeError:
        # The reader of the output went away (`flysafe log LOG | head`): stop quietly, as other command-line
        # tools do, with Python's own exit code for it; stdout goes to /dev/null so the exit flush cannot fail again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_MISSION_UNSUCCESSFUL
