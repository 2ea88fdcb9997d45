"""Every ``flysafe`` command written in README.md and docs/ parses as written (flags, sub-commands, values).

Running them is the job of the tests that own each feature; this catches a
renamed or removed flag in any of them, cheaply.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from gcs.cli import build_parser
from gcs.cli.argv import with_default_log_action

ROOT = Path(__file__).resolve().parents[2]
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SHELL_FENCES = {"", "sh", "bash", "shell", "console"}
COMMAND = re.compile(r"^\s*(?:\$\s+)?(?:[A-Z_][A-Z0-9_]*=\S*\s+)*(?:\S*/)?flysafe\s+(?P<rest>.*)$")


def documented_commands() -> list[tuple[str, list[str]]]:
    commands = []
    for document in DOCUMENTS:
        fence: str | None = None
        lines = document.read_text(encoding="utf-8").splitlines()
        for number, line in enumerate(lines, start=1):
            while line.endswith("\\") and number < len(lines):  # a command continued on the next line
                line = line[:-1] + " " + lines[number]
                lines[number] = ""
                number += 1
            stripped = line.strip()
            if stripped.startswith("```"):
                fence = stripped[3:].strip() if fence is None else None
                continue
            if fence not in SHELL_FENCES:
                continue
            match = COMMAND.match(line)
            if match is None:
                continue
            words = shlex.split(match.group("rest"), comments=True)
            commands.append((f"{document.relative_to(ROOT)}:{number}", words))
    return commands


COMMANDS = documented_commands()


def test_the_documents_show_commands() -> None:
    assert len(COMMANDS) >= 20
    assert any(words[:2] == ["log", "plot"] for _, words in COMMANDS)


@pytest.mark.parametrize(("where", "words"), COMMANDS, ids=[where for where, _ in COMMANDS])
def test_a_documented_command_parses(where: str, words: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    try:
        args = build_parser().parse_args(with_default_log_action(words))
    except SystemExit as stopped:
        pytest.fail(f"{where}: flysafe {' '.join(words)} does not parse (exit {stopped.code}): {capsys.readouterr().err}")
    assert callable(args.func), where
    assert not getattr(args, "_deprecated_flags", []), f"{where}: uses a deprecated flag: {args._deprecated_flags}"
