"""Every ``flysafe mocap`` command of README.md and docs/mocap.md, run as written.

Commands are read from the documents' shell code blocks. Each publisher
(a mock bridge, ``mocap sim``) runs as a real process together with the
echo command of its code block, both exactly as written plus only flags
that bound them in time (``--duration-s``, ``--timeout-s``). The default
endpoint is moved to a free port with ``$FLYSAFE_MOCAP_ENDPOINT`` so these
tests never collide with a bridge on the machine; one test uses the real
default, ``tcp/127.0.0.1:7447``. Real-hardware bridges are checked without
the ``motioncapture`` package (a clear error, no network); commands naming
another machine's address are only parsed.
"""

from __future__ import annotations

import os
import re
import shlex
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from gcs.cli import build_parser
from mocap.cli_options import PASSWORD_ENV, zenoh_settings_from_args
from mocap.schema import encode_batch
from mocap.simulated import TRUTH_PREFIX
from mocap.transport import DEFAULT_ENDPOINT, ENDPOINT_ENV, PosePublisher, Role, ZenohSettings, open_session
from tests.mocap.conftest import DEADLINE_S, REPO_ROOT

pytestmark = pytest.mark.wall_clock  # real time: tests/conftest.py starts these files first

BOUND_S = "60"  # generous bounds: a command that works ends long before
POSE_LINE = re.compile(r"^(\S+)\s+t=\d+\.\d{6}s seq=\d+\s+pos_m=\(")
ENDPOINT_HOST = re.compile(r"^[a-z]+/(\[[^\]]+\]|[^:]+):\d+$")
SHELL_FENCES = {"", "sh", "bash", "shell", "console"}
COMMAND_START = re.compile(r"^\s*(?:[A-Z_][A-Z0-9_]*=\S*\s+)*flysafe\s+mocap\b")


@dataclass(frozen=True)
class Command:
    """One documented command: where it is, its environment assignments and its words."""

    doc: str
    block: int
    text: str
    argv: tuple[str, ...]
    env: dict[str, str] = field(default_factory=dict, hash=False)

    @property
    def subcommand(self) -> str:
        return self.argv[2]

    def option(self, name: str) -> str | None:
        argv = list(self.argv)
        return argv[argv.index(name) + 1] if name in argv else None

    @property
    def is_hardware(self) -> bool:
        return self.subcommand == "bridge" and self.option("--system") != "mock"

    @property
    def is_remote(self) -> bool:
        """Names an endpoint on another machine: never a target, only parsed."""
        hosts = [ENDPOINT_HOST.match(word) for word in self.argv if "/" in word and ":" in word]
        return any(match is not None and match.group(1) not in ("127.0.0.1", "localhost") for match in hosts)

    def __str__(self) -> str:
        return f"{self.doc} block {self.block}: {self.text}"


def shell_blocks(text: str) -> list[list[str]]:
    """The lines of each fenced code block whose language is a shell (or none)."""
    blocks: list[list[str]] = []
    current: list[str] | None = None
    keep = False
    for line in text.splitlines():
        if line.startswith("```"):
            if current is None:
                current, keep = [], line[3:].strip() in SHELL_FENCES
            else:
                if keep:
                    blocks.append(current)
                current = None
            continue
        if current is not None:
            current.append(line)
    return blocks


def documented_commands(doc: str, section: str | None = None) -> list[Command]:
    """The ``flysafe mocap`` commands of ``doc`` (only under the ``section`` heading, when given)."""
    text = (REPO_ROOT / doc).read_text(encoding="utf-8")
    if section is not None:
        start = text.index(section)
        following = text.find("\n## ", start + len(section))
        text = text[start : following if following >= 0 else len(text)]
    commands: list[Command] = []
    for number, block in enumerate(shell_blocks(text)):
        joined = "\n".join(block).replace("\\\n", " ")
        for line in joined.splitlines():
            if not COMMAND_START.match(line):
                continue
            words = shlex.split(line, comments=True)
            env = {}
            while words and re.fullmatch(r"[A-Z_][A-Z0-9_]*=.*", words[0]):
                key, _, value = words.pop(0).partition("=")
                env[key] = value
            if words[:2] == ["flysafe", "mocap"]:
                commands.append(Command(doc, number, line.split("#")[0].strip(), tuple(words), env))
    return commands


README = documented_commands("README.md", "## Motion capture over Zenoh")
DOCS = documented_commands("docs/mocap.md")
ALL = README + DOCS
PUBLISHERS = [c for c in ALL if c.subcommand in ("bridge", "sim") and not (c.is_hardware or c.is_remote)]


def pairs() -> list[tuple[Command, Command]]:
    """Each local publisher with the echo commands of its own code block."""
    found = []
    for publisher in PUBLISHERS:
        echoes = [c for c in ALL if c.doc == publisher.doc and c.block == publisher.block and c.subcommand == "echo"]
        found.extend((publisher, echo) for echo in echoes if not echo.is_remote)
    return found


def free_endpoint() -> str:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{probe.getsockname()[1]}"


def child_env(extra: dict[str, str]) -> dict[str, str]:
    env = {key: value for key, value in os.environ.items() if key not in (ENDPOINT_ENV, PASSWORD_ENV)}
    env["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])
    env.update(extra)
    return env


def start(command: Command, bounds: list[str], env: dict[str, str], cwd: Path) -> subprocess.Popen[str]:
    """``flysafe mocap ...`` as written (plus ``bounds``) in its own process."""
    argv = [sys.executable, "-m", "gcs.cli", *command.argv[1:], *bounds]
    return subprocess.Popen(argv, cwd=cwd, env=child_env({**command.env, **env}), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def echo_bounds(echo: Command) -> list[str]:
    return ([] if echo.option("--count") else ["--count", "20"]) + ["--timeout-s", BOUND_S]


def finish(process: subprocess.Popen[str], timeout_s: float = DEADLINE_S * 3) -> tuple[int, str, str]:
    try:
        stdout, stderr = process.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        process.kill()
        stdout, stderr = process.communicate()
        raise AssertionError(f"did not finish in {timeout_s} s; stderr:\n{stderr}") from None
    return process.returncode, stdout, stderr


def stop(process: subprocess.Popen[str]) -> tuple[int, str, str]:
    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
    return finish(process, DEADLINE_S)


class TruthFeed:
    """Plays the GCS of a simulated mission: true poses of cf1..cf5 on the truth prefix, connecting to ``endpoint``."""

    def __init__(self, endpoint: str, bodies: list[str]) -> None:
        self._session = open_session(ZenohSettings(listen=(), connect=(endpoint,)))
        self._publisher = PosePublisher(self._session, TRUTH_PREFIX, source="sim")
        self._bodies = bodies
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        count = len(self._bodies)
        orientations = np.tile([1.0, 0.0, 0.0, 0.0], (count, 1))
        step = 0
        while not self._stop.wait(0.02):
            positions = np.column_stack([np.arange(count, dtype=float), np.full(count, 0.01 * step), np.ones(count)])
            self._publisher.publish_frame(encode_batch(self._bodies, time.time_ns(), positions, orientations))
            step += 1

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self._publisher.close()
        self._session.close()


def test_the_documents_show_every_kind_of_mocap_command():
    assert [c.subcommand for c in README].count("bridge") >= 2 and any(c.subcommand == "echo" for c in README)
    assert any(c.subcommand == "sim" for c in README) and any(c.is_hardware for c in README)
    assert any(c.is_remote for c in DOCS) and any(c.option("--credentials-file") for c in DOCS)
    for command in ALL:
        for word in command.argv:
            if word.endswith((".yaml", ".yml")):
                assert (REPO_ROOT / word).is_file(), f"{command} names a file that does not exist: {word}"
    assert pairs(), "no publisher and echo commands found in the same code block"
    assert {p.subcommand for p, _ in pairs()} == {"bridge", "sim"}
    unpaired = [c for c in PUBLISHERS if c not in {p for p, _ in pairs()}]
    assert not unpaired, f"publishers with no echo command beside them: {unpaired}"


@pytest.mark.parametrize("publisher, echo", pairs(), ids=lambda c: f"{c.doc}:{c.block}:{c.text[:60]}")
def test_documented_publisher_and_echo_find_each_other_with_no_extra_flags(publisher, echo, tmp_path):
    endpoint = free_endpoint()
    env = {ENDPOINT_ENV: endpoint}
    cwd = REPO_ROOT
    credentials = publisher.option("--credentials-file")
    if credentials:  # the document says what the file holds: the echo beside it logs in with it
        cwd = tmp_path
        user = echo.option("--user")
        assert user and PASSWORD_ENV in echo.env, echo
        (tmp_path / credentials).write_text(f"{user}:{echo.env[PASSWORD_ENV]}\n", encoding="utf-8")
    reader = start(echo, echo_bounds(echo), env, cwd)  # the reader first: it must wait for the publisher
    writer = start(publisher, ["--duration-s", BOUND_S], env, cwd)
    truth = TruthFeed(endpoint, ["cf1", "cf2", "cf3", "cf4", "cf5"]) if publisher.subcommand == "sim" else None
    try:
        code, out, err = finish(reader)
    finally:
        try:  # SIGTERM while true poses still arrive: the riskier order, with subscriber callbacks in flight
            writer_code, _, writer_err = stop(writer)
        finally:
            if truth is not None:
                truth.close()
    wanted = int(echo.option("--count") or 20)
    lines = out.splitlines()
    assert code == 0, f"{echo} -> exit {code}\n{err}\npublisher stderr:\n{writer_err}"
    assert len(lines) == wanted and all(POSE_LINE.match(line) for line in lines), out
    assert f"waiting for poses under flysafe/mocap/** (connecting to {endpoint})" in err
    assert writer_code == 0, f"{publisher} -> exit {writer_code}\n{writer_err}"
    bodies = {POSE_LINE.match(line).group(1) for line in lines}
    expected = set((publisher.option("--bodies") or "cf1,cf2,cf3,cf4,cf5").split(","))
    assert bodies <= expected, bodies


def test_readme_bridge_and_echo_meet_on_the_real_default_endpoint():
    """The one test on tcp/127.0.0.1:7447 itself; nothing else in the suite binds it."""
    bridge = next(c for c in README if c.subcommand == "bridge" and c.option("--system") == "mock")
    echo = next(c for c in README if c.subcommand == "echo")
    with socket.socket() as probe:
        # As the bridge's own listener (Zenoh's, in Rust) does: a connection of an earlier test still in
        # TIME_WAIT on the port does not make it taken; only a listening process does.
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind(("127.0.0.1", int(DEFAULT_ENDPOINT.rsplit(":", 1)[1])))
            probe.listen()
        except OSError as error:
            pytest.fail(f"{DEFAULT_ENDPOINT} is taken on this machine, so the documented default cannot be tested: {error}")
    writer = start(bridge, ["--duration-s", BOUND_S], {}, REPO_ROOT)  # the publisher first this time
    try:
        code, out, err = finish(start(echo, echo_bounds(echo), {}, REPO_ROOT))
    finally:
        writer_code, _, writer_err = stop(writer)
    assert code == 0, err
    assert len(out.splitlines()) == int(echo.option("--count")) == 100
    assert f"connecting to {DEFAULT_ENDPOINT}" in err
    assert writer_code == 0, writer_err


def test_a_second_documented_bridge_on_the_same_port_stops_with_one_line_naming_it():
    bridge = next(c for c in README if c.subcommand == "bridge" and c.option("--system") == "mock")
    endpoint = free_endpoint()
    first = start(bridge, ["--duration-s", BOUND_S], {ENDPOINT_ENV: endpoint}, REPO_ROOT)
    try:
        deadline_s = time.monotonic() + DEADLINE_S
        while time.monotonic() < deadline_s:  # until the first one has bound the port
            with socket.socket() as probe:
                if probe.connect_ex(("127.0.0.1", int(endpoint.rsplit(":", 1)[1]))) == 0:
                    break
            time.sleep(0.05)
        code, _, err = finish(start(bridge, ["--duration-s", BOUND_S], {ENDPOINT_ENV: endpoint}, REPO_ROOT))
    finally:
        stop(first)
    assert code == 2
    assert err.strip().splitlines() == [
        f"mocap bridge: cannot listen on {endpoint}: the port is already in use (is another bridge or mocap process listening there?)"
    ]


@pytest.mark.parametrize("command", [c for c in ALL if c.is_hardware and not c.is_remote], ids=str)
def test_documented_hardware_bridge_without_motioncapture_says_how_to_install_it(command):
    blocker = "import sys; sys.modules['motioncapture'] = None; from gcs.cli import main; sys.exit(main(sys.argv[1:]))"
    argv = [sys.executable, "-c", blocker, *command.argv[1:], "--duration-s", BOUND_S]
    result = subprocess.run(
        argv, cwd=REPO_ROOT, env=child_env({ENDPOINT_ENV: free_endpoint()}), capture_output=True, text=True, timeout=DEADLINE_S * 2
    )
    assert result.returncode == 1, result.stderr
    assert "pip install motioncapture" in result.stderr and "Traceback" not in result.stderr


@pytest.mark.parametrize("command", [c for c in ALL if c.is_remote], ids=str)
def test_documented_commands_for_another_machine_parse_to_its_endpoints(command):
    args = build_parser().parse_args(list(command.argv[1:]))
    role = Role.PUBLISHER if command.subcommand == "bridge" else Role.SUBSCRIBER
    settings = zenoh_settings_from_args(args, role)
    given = [word for word in command.argv if ENDPOINT_HOST.match(word)]
    assert set(given) <= set(settings.listen) | set(settings.connect)
    assert DEFAULT_ENDPOINT not in settings.listen + settings.connect  # an endpoint given replaces the default
