"""The console in a real pseudo-terminal: ``flysafe run ... --tui --fast`` as its own process, keys
written to the terminal, the screen read back from it.

One real-time test: it starts a Python process with Textual (about a second of
imports) and flies a three-vehicle mission on the fast simulated clock; the
waits are bounded by what the screen shows, not by sleeps.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import pty
import re
import select
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

SMALL_MISSION = Path(__file__).with_name("small-search.yaml")
ROOT = Path(__file__).resolve().parents[2]
WAIT_S = 60.0
_ESCAPES = re.compile(rb"\x1b\[[0-9;?<>=]*[ -/]*[@-~]|\x1b[()][0-9A-Za-z]|\x1b[=>]|\x1b\][^\x07]*\x07")


class Terminal:
    """A process on the slave side of a pty of ``columns`` x ``rows``; what it writes is kept as plain text."""

    def __init__(self, argv: list[str], columns: int, rows: int) -> None:
        master, slave = pty.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", rows, columns, 0, 0))
        env = {**os.environ, "TERM": "xterm-256color", "COLUMNS": str(columns), "LINES": str(rows), "PYTHONPATH": str(ROOT)}
        env.pop("NO_COLOR", None)
        self.process = subprocess.Popen(argv, stdin=slave, stdout=slave, stderr=slave, env=env, cwd=ROOT, close_fds=True)
        os.close(slave)
        self.master = master
        self.raw = bytearray()

    @property
    def text(self) -> str:
        """Everything written so far, escape sequences removed."""
        return _ESCAPES.sub(b"", bytes(self.raw)).decode("utf-8", "replace")

    def read(self, timeout_s: float) -> None:
        ready, _, _ = select.select([self.master], [], [], timeout_s)
        if ready:
            with contextlib.suppress(OSError):  # the process closed its side
                self.raw += os.read(self.master, 65536)

    def wait_for(self, pattern: str, what: str) -> None:
        """Read until ``pattern`` (a regular expression) appears in the text written after the call."""
        start = len(self.raw)
        deadline = time.monotonic() + WAIT_S
        while not re.search(pattern, _ESCAPES.sub(b"", bytes(self.raw[start:])).decode("utf-8", "replace")):
            assert self.process.poll() is None, f"the process ended ({self.process.returncode}) before {what}:\n{self.text[-2000:]}"
            assert time.monotonic() < deadline, f"gave up waiting for {what}:\n{self.text[-2000:]}"
            self.read(0.2)

    def press(self, keys: str) -> None:
        os.write(self.master, keys.encode())

    def finish(self) -> int:
        """Wait for the process to end (reading what it still writes); its exit code."""
        deadline = time.monotonic() + WAIT_S
        while self.process.poll() is None:
            assert time.monotonic() < deadline, f"the process did not end:\n{self.text[-2000:]}"
            self.read(0.1)
        self.read(0.0)
        os.close(self.master)
        return self.process.returncode


def test_the_console_in_a_real_terminal_shows_its_keys_flies_and_lands_the_mission_and_exits_0() -> None:
    terminal = Terminal(
        [sys.executable, "-m", "gcs.cli", "run", str(SMALL_MISSION), "--tui", "--fast"],
        columns=80,
        rows=24,
    )
    try:
        terminal.wait_for(r"phase (TAKEOFF|SEARCH)|mission SUCCESS", "the console on screen")
        terminal.press("?")
        terminal.wait_for(r"Keys", "the help screen")
        terminal.press("\x1b")  # escape closes it
        terminal.wait_for(r"mission SUCCESS", "the mission's end")
        terminal.wait_for(r"q to close", "the end notice")
        terminal.press("q")
        code = terminal.finish()
    finally:
        if terminal.process.poll() is None:
            terminal.process.kill()
            terminal.process.wait()
    assert code == 0, terminal.text[-2000:]
    text = terminal.text
    assert "console-test" in text and "found goal 1" in text and "mission SUCCESS" in text
    after_the_ui = text[text.rindex("q to close") :]
    assert "success after" in after_the_ui, "the summary printed once the console has closed"
    assert "not confirmed landed" not in text and "landing not confirmed" not in text, "every vehicle landed"
