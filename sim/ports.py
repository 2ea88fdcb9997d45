"""Free ports on 127.0.0.1 for simulated vehicles (tests, benchmarks, side-by-side runs)."""

from __future__ import annotations

import socket
from collections.abc import Callable, Iterable

import numpy as np

from sim.errors import SimConfigError

LOOPBACK = "127.0.0.1"


def free_base_port(ports_of: Callable[[int], Iterable[int]], kind: int = socket.SOCK_DGRAM, rng: np.random.Generator | None = None) -> int:
    """A base port for which every port of ``ports_of(base)`` can be bound on 127.0.0.1 now.

    ``kind`` is ``socket.SOCK_DGRAM`` (UDP) or ``socket.SOCK_STREAM`` (TCP).
    """
    rng = rng or np.random.default_rng()
    for _ in range(100):
        base = int(rng.integers(20000, 60000))
        sockets = []
        try:
            for port in ports_of(base):
                sock = socket.socket(socket.AF_INET, kind)
                sockets.append(sock)
                sock.bind((LOOPBACK, port))
            return base
        except OSError:
            continue
        finally:
            for sock in sockets:
                sock.close()
    raise SimConfigError("no free port range on 127.0.0.1")


def free_port_range(count: int, kind: int = socket.SOCK_DGRAM, rng: np.random.Generator | None = None) -> int:
    """A base port with ``base .. base+count-1`` free on 127.0.0.1."""
    return free_base_port(lambda base: range(base, base + count), kind, rng)


def free_udp_ports(count: int) -> list[int]:
    """``count`` UDP ports on 127.0.0.1 that are free right now (chosen by the system)."""
    sockets = []
    try:
        for _ in range(count):
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.bind((LOOPBACK, 0))
            sockets.append(sock)
        return [sock.getsockname()[1] for sock in sockets]
    finally:
        for sock in sockets:
            sock.close()
