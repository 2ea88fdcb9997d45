"""Ports on 127.0.0.1 for simulated vehicles (tests, benchmarks, side-by-side runs).

Race-free first: :func:`bound_socket` binds port 0 and *keeps* the socket, and
the SITL endpoints (:class:`sim.sitl.udp_socket.LoopbackUdpSocket`, the MAVLink TCP
servers) and Zenoh listeners (``tcp/127.0.0.1:0``) bind port 0 themselves and
report the port they got. The ``free_*`` helpers only find numbers that were
free a moment ago (another process may take them before they are bound):
keep them for what needs a number *before* anything can bind it, a
contiguous range a command line lays its vehicles on (``--base-port``), or
a port that must stay unbound (an unreachable vehicle, a listener that
comes later).
"""

from __future__ import annotations

import socket
from collections.abc import Callable, Iterable

import numpy as np

from sim.errors import SimConfigError

LOOPBACK = "127.0.0.1"


def bound_socket(kind: int = socket.SOCK_DGRAM) -> socket.socket:
    """A socket bound to 127.0.0.1 on a port the system picked; the caller owns (and closes) it.

    ``kind`` is ``socket.SOCK_DGRAM`` (UDP) or ``socket.SOCK_STREAM`` (TCP; bound,
    not listening, so a connection to it is refused at once).
    """
    sock = socket.socket(socket.AF_INET, kind)
    try:
        sock.bind((LOOPBACK, 0))
    except OSError:
        sock.close()
        raise
    return sock


def bound_port(sock: socket.socket) -> int:
    """The port ``sock`` is bound to."""
    return int(sock.getsockname()[1])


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
    """``count`` UDP ports on 127.0.0.1 that are free right now (chosen by the system).

    Not race-free (the sockets are closed before the numbers are used): for a
    port someone else must bind by number; prefer :func:`bound_socket` or port 0.
    """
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
