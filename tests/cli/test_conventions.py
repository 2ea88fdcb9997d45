"""The conventions every ``flysafe`` command follows: --version, global options anywhere, old flag names, exit codes in --help."""

from __future__ import annotations

import argparse
import logging

import pytest

from gcs.cli import build_parser, main
from gcs.cli_conventions import (
    EXIT_CODES,
    apply_conventions,
    declare_exit_codes,
    deprecation_notes,
    software_version,
    verbosity,
    walk_parsers,
)
from gcs.cli_sitl import RENAMED_FLAGS


def leaf_commands() -> list[tuple[str, argparse.ArgumentParser]]:
    """Every command that runs something (a parser without sub-commands of its own)."""
    leaves = []
    for words, parser in walk_parsers(build_parser()):
        if words and not any(isinstance(action, argparse._SubParsersAction) for action in parser._actions):
            leaves.append((" ".join(words), parser))
    return leaves


def test_version_prints_the_package_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stopped:
        main(["--version"])
    assert stopped.value.code == 0
    assert capsys.readouterr().out == f"flysafe {software_version()}\n"


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["validate", "m.yaml"], 0),
        (["-v", "validate", "m.yaml"], 1),
        (["validate", "m.yaml", "-v"], 1),
        (["-v", "validate", "-v", "m.yaml"], 2),
        (["validate", "m.yaml", "-vv"], 2),
        (["-q", "validate", "m.yaml"], -1),
        (["sim", "mavlink", "--verbose"], 1),
        (["-v", "sim", "-v", "crazyflie", "-v"], 3),
        (["mocap", "echo", "-q"], -1),
        (["experiment", "paper", "-v"], 1),
        (["log", "plot", "x.mcap", "-v"], 1),
    ],
)
def test_global_options_count_before_and_after_the_command(argv: list[str], expected: int) -> None:
    assert verbosity(build_parser().parse_args(argv)) == expected


def test_every_command_accepts_the_global_options_and_shows_its_exit_codes() -> None:
    leaves = leaf_commands()
    assert {"run", "preflight", "validate", "log show", "log plot", "log export", "sim mavlink", "mocap bridge"} <= {
        name for name, _ in leaves
    }
    for name, parser in leaves:
        text = parser.format_help()
        assert "-v, --verbose" in text and "-q, --quiet" in text, name
        assert "exit codes:\n  0  " in text, f"{name}: no exit codes in its --help (EXIT_CODES or declare_exit_codes)"
        for line in EXIT_CODES.get(name, ()):
            assert line in text, f"{name}: {line!r} not in its --help"


def test_a_command_may_declare_its_own_exit_codes() -> None:
    parser = argparse.ArgumentParser(prog="flysafe")
    commands = parser.add_subparsers(dest="command")
    own = commands.add_parser("ui")
    declare_exit_codes(own, "0  closed", "2  bad input")
    apply_conventions(parser)
    assert own.format_help().count("exit codes:") == 1 and "  0  closed\n  2  bad input" in own.format_help()


def test_the_exit_codes_shown_are_the_ones_returned(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    assert "2  it did not" in EXIT_CODES["validate"][1] and main(["validate", str(tmp_path / "nope.yaml")]) == 2
    assert EXIT_CODES["log"][2].startswith("2  bad input") and main(["log", str(tmp_path / "nope.mcap")]) == 2
    capsys.readouterr()


@pytest.mark.parametrize(("old", "new"), RENAMED_FLAGS)
@pytest.mark.parametrize("kind", ["mavlink", "crazyflie"])
def test_an_old_flag_name_still_works_and_warns(kind: str, old: str, new: str) -> None:
    value = {"--duration": "1.5", "--stats": "s.json", "--pose-noise": "0.02", "--spacing": "0.7"}.get(old, "1,2,3")
    parser = build_parser()
    by_new = parser.parse_args(["sim", kind, new, value])
    by_old = parser.parse_args(["sim", kind, old, value])
    assert {key: item for key, item in vars(by_old).items() if not key.startswith("_")} == {
        key: item for key, item in vars(by_new).items() if not key.startswith("_")
    }
    assert deprecation_notes(by_new) == []
    assert deprecation_notes(by_old) == [f"{old} is deprecated and will be removed in the next release; use {new}"]


def test_old_names_are_hidden_from_help() -> None:
    text = dict(leaf_commands())["sim mavlink"].format_help()
    assert "--duration-s" in text and "--stats-json" in text and "--noise-m" in text
    assert "--duration " not in text and "--stats " not in text and "--pose-noise" not in text


def test_the_deprecation_is_logged_when_the_command_runs(tmp_path, caplog: pytest.LogCaptureFixture, capsys) -> None:
    with caplog.at_level(logging.WARNING, logger="flysafe.cli"):
        assert main(["mocap", "sim", str(tmp_path / "nope.yaml"), "--seconds", "1"]) == 2
    assert "--seconds is deprecated and will be removed in the next release; use --duration-s" in caplog.text
    capsys.readouterr()


def test_a_bad_value_under_an_old_name_is_still_refused(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stopped:
        build_parser().parse_args(["sim", "mavlink", "--arena-max", "10,10"])
    assert stopped.value.code == 2
    assert "argument --arena-max: '10,10': expected 3 numbers" in capsys.readouterr().err
