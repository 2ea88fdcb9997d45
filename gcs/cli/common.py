"""What every ``flysafe`` command shares: exit codes, logging set-up, loading a mission file."""

from __future__ import annotations

import argparse
import logging
import sys
from typing import TypeAlias

from gcs.config.dry_run import load_checked_mission
from gcs.config.loader import MissionFileError
from gcs.config.models import MissionConfig

EXIT_OK = 0
EXIT_MISSION_UNSUCCESSFUL = 1
EXIT_BAD_INPUT = 2

Commands: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"
"""The sub-command registry each command module adds its commands to."""


def configure_logging(verbosity: int) -> None:
    """Warnings by default; ``-v`` info, ``-vv`` debug."""
    level = logging.WARNING - 10 * verbosity
    logging.basicConfig(level=max(logging.DEBUG, level), format="%(asctime)s %(levelname)-7s %(name)s: %(message)s")


def load_or_report(path: str, *, fast: bool = False) -> MissionConfig | None:
    """The mission at ``path``, dry-run as ``flysafe validate`` does, or None after printing every problem."""
    try:
        return load_checked_mission(path, fast=fast)
    except MissionFileError as error:
        print(f"error: {error}", file=sys.stderr)
        for problem in error.problems:
            print(f"  {problem}", file=sys.stderr)
        return None
