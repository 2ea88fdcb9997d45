"""The ``flysafe`` command line: one module per command group, gathered here.

``flysafe`` is :func:`main`; ``python -m gcs.cli`` runs it too. The
``experiment``, ``sim`` and ``mocap`` groups live in :mod:`gcs.cli_experiment`,
:mod:`gcs.cli_sim` (with :mod:`gcs.cli_sim_crazyflie`) and :mod:`gcs.cli_mocap`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from gcs.cli.common import EXIT_BAD_INPUT, EXIT_MISSION_UNSUCCESSFUL, EXIT_OK
from gcs.cli.log import add_log_command, with_default_log_action
from gcs.cli.mission import add_mission_commands
from gcs.cli.replay import add_replay_command
from gcs.cli.ui import add_ui_command
from gcs.cli.validate import add_validate_command
from gcs.cli_conventions import apply_conventions, configure_logging, log_deprecations, verbosity
from gcs.cli_experiment import add_experiment_commands
from gcs.cli_mocap import add_mocap_commands
from gcs.cli_sim import add_sim_commands

__all__ = ["EXIT_BAD_INPUT", "EXIT_MISSION_UNSUCCESSFUL", "EXIT_OK", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """Every ``flysafe`` sub-command, in the order ``--help`` lists them."""
    parser = argparse.ArgumentParser(prog="flysafe", description="Ground-control station for aerial swarms (FFPSO).")
    commands = parser.add_subparsers(dest="command", required=True)
    add_mission_commands(commands)
    add_validate_command(commands)
    add_log_command(commands)
    add_replay_command(commands)
    add_ui_command(commands)
    add_experiment_commands(commands)
    add_mocap_commands(commands)
    add_sim_commands(commands)
    return apply_conventions(parser)


def main(argv: Sequence[str] | None = None) -> int:
    """``flysafe ...``: parse the command line, set up logging, run the command; returns its exit code."""
    args = build_parser().parse_args(with_default_log_action(sys.argv[1:] if argv is None else argv))
    configure_logging(verbosity(args))
    log_deprecations(args)
    return int(args.func(args))
