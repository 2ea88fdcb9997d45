"""``flysafe run --foxglove``: the flags, the address printed, a port in use refused before anything flies."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from gcs.cli import main
from gcs.cli.common import EXIT_BAD_INPUT, EXIT_OK
from gcs.foxglove.live import LiveView
from tests.foxglove.conftest import MISSION_YAML


@pytest.fixture
def mission_file(tmp_path: Path) -> Path:
    path = tmp_path / "mission.yaml"
    path.write_text(MISSION_YAML.replace("max_steps: 40", "max_steps: 5"))
    return path


def test_run_with_foxglove_prints_where_to_connect_and_ends_cleanly(mission_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["run", str(mission_file), "--fast", "--no-log", "--foxglove", "--foxglove-port", "0"])
    captured = capsys.readouterr()
    assert code in (EXIT_OK, 1), captured.err
    assert re.search(r"open ws://127\.0\.0\.1:\d+ in Foxglove", captured.err)
    assert "outcome" in captured.out


def test_a_port_in_use_is_refused_before_the_mission_starts(mission_file: Path, capsys: pytest.CaptureFixture[str], mission_config) -> None:
    with LiveView(mission_config, port=0) as taken:
        code = main(["run", str(mission_file), "--fast", "--no-log", "--foxglove", "--foxglove-port", str(taken.port)])
    captured = capsys.readouterr()
    assert code == EXIT_BAD_INPUT
    assert f"cannot start the Foxglove live view on 127.0.0.1:{taken.port}" in captured.err
    assert captured.out == ""


def test_a_bad_port_is_named(mission_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(mission_file), "--fast", "--no-log", "--foxglove", "--foxglove-port", "99999"]) == EXIT_BAD_INPUT
    assert "port must be 0..65535, got 99999" in capsys.readouterr().err
