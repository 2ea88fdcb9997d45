"""Mission files for the dry-run tests: a small valid mission, changed one key at a time, validated by the real CLI."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import yaml

from gcs.cli import main


def base_mission() -> dict[str, Any]:
    """Two simulated vehicles well apart in a 4 x 4 x 3 m arena; validates as it is."""
    return {
        "name": "dry-run",
        "arena": {"min_m": [0.0, 0.0, 0.0], "max_m": [4.0, 4.0, 3.0]},
        "vehicles": [
            {"id": "a", "driver": "sim", "initial_position_m": [1.0, 1.0, 0.0]},
            {"id": "b", "driver": "sim", "initial_position_m": [3.0, 3.0, 0.0]},
        ],
        "goals": {"positions_m": [[2.0, 2.0, 1.5]]},
    }


def merged(base: dict[str, Any], changes: dict[str, Any]) -> dict[str, Any]:
    """``base`` with ``changes`` merged in, mapping by mapping (lists are replaced)."""
    result = copy.deepcopy(base)
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(result.get(key), dict):
            result[key] = merged(result[key], value)
        else:
            result[key] = copy.deepcopy(value)
    return result


def mavlink(vehicle_id: str, address: str, **options: Any) -> dict[str, Any]:
    return {"id": vehicle_id, "driver": "mavlink", "address": address, "options": options}


def crazyflie(vehicle_id: str, address: str, **options: Any) -> dict[str, Any]:
    return {"id": vehicle_id, "driver": "crazyflie", "address": address, "options": options}


def write(tmp_path: Path, mission: dict[str, Any], name: str = "mission.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(mission, sort_keys=False), encoding="utf-8")
    return path


def validate(tmp_path: Path, capsys, mission: dict[str, Any], *flags: str) -> tuple[int, list[str], str]:
    """``flysafe validate [flags] FILE``: the exit code, the problem lines (stderr, unindented) and stdout."""
    code = main(["validate", *flags, str(write(tmp_path, mission))])
    captured = capsys.readouterr()
    lines = [line.strip() for line in captured.err.splitlines() if line.startswith("  ")]
    return code, lines, captured.out


def lines_at(lines: list[str], key_path: str) -> list[str]:
    """The problem lines that start with ``key_path``."""
    return [line for line in lines if line.startswith(key_path + ": ")]
