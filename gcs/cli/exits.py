"""The exit codes every ``flysafe`` command shares, and the type of the sub-command registry.

A module of its own with no imports of ours, so that the command line can
name them before it knows which command group to load.
"""

from __future__ import annotations

import argparse
from typing import TypeAlias

EXIT_OK = 0
EXIT_MISSION_UNSUCCESSFUL = 1
EXIT_BAD_INPUT = 2

Commands: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"
"""The sub-command registry each command module adds its commands to."""
