"""Shared helpers for the mocap tests: pose payload builders, bounded polling, subprocesses."""

from __future__ import annotations

import asyncio
import json
import select
import struct
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import pytest

from mocap.schema import MAGIC, NAME_MAX_BYTES, POSE_STRUCT, VERSION

REPO_ROOT = Path(__file__).resolve().parents[2]
DEADLINE_S = 30.0  # upper bound for real network delivery on a loaded machine; never a timing assertion


def raw_pose(
    *,
    magic: bytes = MAGIC,
    version: int = VERSION,
    flags: int = 0,
    name: bytes = b"cf1",
    name_len: int | None = None,
    name_field: bytes | None = None,
    stamp_ns: int = 1_700_000_000_000_000_000,
    position: Sequence[float] = (1.0, 2.0, 0.5),
    quaternion: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
    quality: float = 0.0,
    seq: int = 0,
) -> bytes:
    """A wire record built field by field with ``struct`` (bypasses the encoder's checks)."""
    field = name_field if name_field is not None else name.ljust(NAME_MAX_BYTES, b"\0")
    return POSE_STRUCT.pack(
        magic,
        version,
        flags,
        len(name) if name_len is None else name_len,
        field,
        stamp_ns,
        *position,
        *quaternion,
        quality,
        seq,
    )


async def wait_until(predicate: Callable[[], bool], timeout_s: float = DEADLINE_S, poll_s: float = 0.01) -> bool:
    """Poll ``predicate`` while letting the loop run, until true or the deadline."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() >= deadline:
            return False
        await asyncio.sleep(poll_s)
    return True


def spawn_module(module: str, *args: str) -> subprocess.Popen[str]:
    """Start ``python -m module args`` in a separate process (text pipes)."""
    return subprocess.Popen(
        [sys.executable, "-m", module, *args],
        cwd=REPO_ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def spawn_script(path: Path, *args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, str(path), *args], cwd=REPO_ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


async def wait_process(process: subprocess.Popen[str], timeout_s: float = DEADLINE_S) -> tuple[int, str, str]:
    """Wait for a child without blocking the loop; kill it at the deadline."""
    finished = await wait_until(lambda: process.poll() is not None, timeout_s, poll_s=0.02)
    if not finished:
        process.kill()
    stdout, stderr = process.communicate(timeout=10)
    assert finished, f"child did not finish in {timeout_s} s; stderr:\n{stderr}"
    return process.returncode, stdout, stderr


def read_endpoints_line(process: subprocess.Popen[str], timeout_s: float = DEADLINE_S) -> list[str]:
    """The first stdout line of a child started with --print-endpoints."""
    assert process.stdout is not None
    ready, _, _ = select.select([process.stdout], [], [], timeout_s)
    line = process.stdout.readline() if ready else ""
    if not line:
        _, stderr = process.communicate(timeout=10)
        raise AssertionError(f"child printed no endpoints; stderr:\n{stderr}")
    return json.loads(line)["endpoints"]


@pytest.fixture
def stop_children():
    """Collect child processes; terminate any still running at teardown."""
    children: list[subprocess.Popen[str]] = []
    yield children
    for child in children:
        if child.poll() is None:
            child.terminate()
            try:
                child.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                child.kill()
                child.communicate()


def pack_stamp(payload: bytes, stamp_ns: int) -> bytes:
    buffer = bytearray(payload)
    struct.pack_into("<q", buffer, 32, stamp_ns)
    return bytes(buffer)
