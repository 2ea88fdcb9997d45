"""Byte-stream endpoints of the SITL vehicles: a TCP server and a pseudo-terminal, run from the asyncio loop.

ArduPilot's SITL serves its first serial port (SERIAL0) as a TCP server on
127.0.0.1:5760, instance i on 5760 + 10 i; a flight controller on the desk is
a serial port. Both carry MAVLink as a byte stream with one peer at a time:

- :class:`TcpServerEndpoint` listens on 127.0.0.1 and takes one client at a
  time; a new client replaces the old one (a serial port has one peer).
- :class:`PtyEndpoint` owns the master side of a pseudo-terminal in raw mode;
  a client opens :attr:`PtyEndpoint.device_path` (``/dev/pts/N``) as a serial
  port.

They differ only in how they get the peer's file descriptor; the rest is
:class:`StreamEndpoint`. The peer's fd is read without blocking when the loop
finds it readable and fed to one persistent parser
(:class:`~sim.sitl.mavlink.transport.MessageInput`, shared with UDP): a
stream has no datagram boundaries, so a frame split across reads is put
together, and bad bytes are counted and dropped. Replies are written to the
peer without blocking; what the peer's buffer cannot take waits in a bounded
queue written out when the fd is writable, and a frame that does not fit is
dropped whole and counted (the stream never carries a cut frame). Without a
peer, frames are dropped and counted, as on a serial port with nothing
attached.
"""

from __future__ import annotations

import abc
import asyncio
import enum
import logging
import os
import select
import socket
import termios
import tty
from collections.abc import Sequence

from sim.errors import SimConfigError
from sim.ports import LOOPBACK
from sim.sitl.mavlink.transport import (
    EndpointStats,
    MessageHandler,
    MessageInput,
    UdpEndpoint,
)
from sim.sitl.udp_socket import READS_PER_WAKEUP

log = logging.getLogger(__name__)


class Transport(str, enum.Enum):
    """How a SITL vehicle's MAVLink travels; equal to its plain name (``"udp"``)."""

    UDP = "udp"  # PX4's SITL ports
    TCP = "tcp"  # a server per vehicle, as ArduPilot's SITL
    SERIAL = "serial"  # a pseudo-terminal per vehicle


TRANSPORTS = tuple(transport.value for transport in Transport)
"""What a SITL vehicle can speak MAVLink over."""
READ_CHUNK_BYTES = 65536
MAX_PENDING_BYTES = 65536
"""Bytes queued for a peer that is not reading; past this, frames are dropped."""


class StreamEndpoint(abc.ABC):
    """One peer's byte stream: parse what it sends, write replies without blocking.

    A subclass opens its source (:meth:`open`, :meth:`close`), hands the
    peer's fd to :meth:`_attach` when a peer appears, may find a peer
    lazily in :meth:`_find_peer`, and releases the fd in :meth:`_release_peer`.
    """

    def __init__(self, on_message: MessageHandler, secret_key: bytes | None = None) -> None:
        self.stats = EndpointStats()
        self._input = MessageInput(on_message, self.stats, secret_key)
        self._loop: asyncio.AbstractEventLoop | None = None
        self._peer_fd: int | None = None
        self._pending = bytearray()
        self._writing = False
        self.paused = False

    # ------------------------------------------------------- the source

    @abc.abstractmethod
    def open(self) -> None:
        """Open the source (listen, create the pty) from the running loop."""

    @abc.abstractmethod
    def close(self) -> None:
        """Hang up on the peer and close the source (idempotent)."""

    @property
    @abc.abstractmethod
    def port(self) -> int:
        """The port a client connects to (0 when there is none)."""

    @property
    @abc.abstractmethod
    def gcs_address(self) -> str:
        """The connection string a GCS uses."""

    def _find_peer(self) -> int | None:
        """The fd of a peer that appeared without the loop noticing (default: none)."""
        return None

    @abc.abstractmethod
    def _release_peer(self, fd: int) -> None:
        """The peer on ``fd`` is gone: close what belongs to it."""

    # --------------------------------------------------------- the peer

    @property
    def connected(self) -> bool:
        """Whether a peer is attached."""
        return self._peer_fd is not None

    def _attach(self, fd: int) -> None:
        self._detach()
        self._loop = asyncio.get_running_loop()
        os.set_blocking(fd, False)
        self._peer_fd = fd
        self._input.drop_partial()
        self.stats.connections += 1
        self._loop.add_reader(fd, self._readable)

    def _detach(self) -> None:
        fd = self._peer_fd
        if fd is None:
            return
        self._peer_fd = None
        loop = self._loop
        if loop is not None and not loop.is_closed():
            loop.remove_reader(fd)
            if self._writing:
                loop.remove_writer(fd)
        self._writing = False
        self._pending.clear()
        if self._input.drop_partial():
            self.stats.truncated += 1
        self._release_peer(fd)

    # ---------------------------------------------------------- sending

    def send(self, frame: bytes) -> None:
        """Write one frame to the peer, or queue it; dropped (and counted) without a peer
        or when the queue is full."""
        if self.paused:
            return
        fd = self._peer_fd
        if fd is None:
            fd = self._find_peer()
        if fd is None:
            self.stats.dropped_no_peer += 1
            return
        if self._pending:
            if len(self._pending) + len(frame) > MAX_PENDING_BYTES:
                self.stats.dropped_full += 1
            else:
                self._pending += frame
            return
        try:
            written = os.write(fd, frame)
        except (BlockingIOError, InterruptedError):
            written = 0
        except OSError:
            self.stats.send_errors += 1
            self._detach()
            return
        if written < len(frame) and self._loop is not None:
            self._pending += frame[written:]
            self._writing = True
            self._loop.add_writer(fd, self._writable)

    def _writable(self) -> None:
        fd = self._peer_fd
        if fd is None:
            return
        try:
            written = os.write(fd, self._pending)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self.stats.send_errors += 1
            self._detach()
            return
        del self._pending[:written]
        if not self._pending and self._loop is not None:
            self._loop.remove_writer(fd)
            self._writing = False

    # -------------------------------------------------------- receiving

    def _readable(self) -> None:
        for _ in range(READS_PER_WAKEUP):
            fd = self._peer_fd
            if fd is None:
                return
            try:
                data = os.read(fd, READ_CHUNK_BYTES)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # reset by the peer; EIO on a pty whose client closed it
                self._detach()
                return
            if not data:  # the peer hung up
                self._detach()
                return
            if self.paused:
                self.stats.bytes_received += len(data)
                self.stats.dropped_paused += 1
                self._input.drop_partial()
                continue
            self._input.feed(data)


class TcpServerEndpoint(StreamEndpoint):
    """A TCP server on 127.0.0.1 with one client at a time, as ArduPilot's SITL serves SERIAL0.

    ``local_port`` 0 lets the system pick one; once open, the endpoint keeps
    its port, so closing and opening it again (a vehicle rebooting) listens
    where clients reconnect.
    """

    def __init__(self, local_port: int, on_message: MessageHandler, secret_key: bytes | None = None) -> None:
        super().__init__(on_message, secret_key)
        self._port = int(local_port)
        self._opened_once = False
        self._listener: socket.socket | None = None
        self._client: socket.socket | None = None

    @property
    def port(self) -> int:
        if not self._opened_once:
            raise RuntimeError("the endpoint is not open")
        return self._port

    @property
    def gcs_address(self) -> str:
        """The connection string of a GCS: ``tcp:127.0.0.1:<port>``."""
        return f"tcp:{LOOPBACK}:{self.port}"

    @property
    def listening(self) -> bool:
        return self._listener is not None

    def drop_client(self) -> None:
        """Hang up on the client; the server keeps listening, so it can connect again at once."""
        self._detach()

    def open(self) -> None:
        """Listen and start accepting from the running loop."""
        if self._listener is not None:
            return
        listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            listener.bind((LOOPBACK, self._port))
            listener.listen(1)
            listener.setblocking(False)
        except OSError:
            listener.close()
            raise
        self._listener = listener
        self._port = int(listener.getsockname()[1])
        self._opened_once = True
        self._loop = asyncio.get_running_loop()
        self._loop.add_reader(listener.fileno(), self._accept)

    def close(self) -> None:
        """Hang up on the client and stop listening (idempotent)."""
        self._detach()
        listener, self._listener = self._listener, None
        if listener is None:
            return
        if self._loop is not None and not self._loop.is_closed():
            self._loop.remove_reader(listener.fileno())
        listener.close()

    def _accept(self) -> None:
        listener = self._listener
        if listener is None:
            return
        try:
            client, address = listener.accept()
        except (BlockingIOError, InterruptedError):
            return
        except OSError as error:
            log.warning("SITL: accepting on %s failed: %s", self.gcs_address, error)
            return
        if not str(address[0]).startswith("127."):
            self.stats.foreign_sender += 1
            client.close()
            return
        client.setblocking(False)
        client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._detach()  # a new client replaces the old one
        self._client = client
        self._attach(client.fileno())

    def _release_peer(self, fd: int) -> None:
        client, self._client = self._client, None
        if client is not None:
            client.close()


class PtyEndpoint(StreamEndpoint):
    """The master side of a raw pseudo-terminal; a client opens :attr:`device_path` as a serial port.

    The endpoint holds only the master: while no process has the slave
    open, the master reads as hung up and frames are dropped. Each send
    without a peer looks (one zero-timeout ``poll``) whether a client has
    opened the device since; a client that closes it is noticed on the next
    read (EIO), and what it left unread is flushed so the next client starts
    clean.
    """

    def __init__(self, on_message: MessageHandler, secret_key: bytes | None = None) -> None:
        super().__init__(on_message, secret_key)
        self._master: int | None = None
        self._device_path: str | None = None
        self._poller: select.poll | None = None

    @property
    def port(self) -> int:
        """A pseudo-terminal has no port: 0."""
        return 0

    @property
    def device_path(self) -> str:
        if self._device_path is None:
            raise RuntimeError("the endpoint is not open")
        return self._device_path

    @property
    def gcs_address(self) -> str:
        """The serial device a GCS opens, e.g. ``/dev/pts/7``."""
        return self.device_path

    def open(self) -> None:
        """Create the pseudo-terminal (raw, both sides) and keep its master."""
        if self._master is not None:
            return
        master, slave = os.openpty()
        try:
            tty.setraw(slave)  # no echo, no line editing, no CR/LF translation: bytes pass unchanged
            tty.setraw(master)
            path = os.ttyname(slave)
            os.set_blocking(master, False)
        except OSError:
            os.close(master)
            raise
        finally:
            os.close(slave)  # the slave side belongs to the client
        self._master = master
        self._device_path = path
        self._poller = select.poll()
        self._poller.register(master, select.POLLOUT)
        self._loop = asyncio.get_running_loop()

    def close(self) -> None:
        """Close the pseudo-terminal (a client holding the device sees a hang-up); idempotent."""
        self._detach()
        master, self._master = self._master, None
        if master is None:
            return
        self._poller = None
        os.close(master)

    def _find_peer(self) -> int | None:
        master, poller = self._master, self._poller
        if master is None or poller is None:
            return None
        if any(mask & select.POLLHUP for _, mask in poller.poll(0)):
            return None
        self._attach(master)
        return master

    def _release_peer(self, fd: int) -> None:
        """Discard what the old client left unread: the bytes wait on the slave side, so
        open it for a moment and flush there (the master's own flush does not reach them)."""
        if self._device_path is None:
            return
        try:
            slave = os.open(self._device_path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError:
            return
        try:
            termios.tcflush(slave, termios.TCIOFLUSH)
        except termios.error:
            pass
        finally:
            os.close(slave)


Endpoint = UdpEndpoint | StreamEndpoint
"""Any SITL endpoint: ``open``, ``close``, ``send``, ``port``, ``gcs_address``, ``stats``, ``paused``."""


def check_endpoint_options(transport: str, ports: Sequence[tuple[int, int | None]]) -> None:
    """Raise :class:`~sim.errors.SimConfigError` unless ``ports`` fit ``transport``: UDP
    (vehicle port, GCS port or ``None``), TCP (listening port, ``None``), serial (no ports)."""
    if transport not in TRANSPORTS:
        raise SimConfigError(f"transport must be one of {', '.join(TRANSPORTS)}, got {transport!r}")
    for local_port, remote_port in ports:
        if transport == Transport.TCP and remote_port is not None:
            raise SimConfigError(f"a TCP endpoint listens and has no GCS port; got GCS port {remote_port}")
        if transport == Transport.SERIAL and (local_port or remote_port is not None):
            raise SimConfigError(f"a serial (pseudo-terminal) endpoint has no ports; got {(local_port, remote_port)}")


def new_endpoint(
    transport: str, local_port: int, remote_port: int | None, on_message: MessageHandler, secret_key: bytes | None = None
) -> Endpoint:
    """The endpoint of one vehicle (or of a shared link) on ``transport``.

    ``udp``: binds ``local_port`` and sends to ``remote_port`` until a client
    speaks; ``tcp``: listens on ``local_port`` (no remote port); ``serial``:
    a pseudo-terminal (no ports).
    """
    check_endpoint_options(transport, [(local_port, remote_port)])
    if transport == "udp":
        return UdpEndpoint(local_port, remote_port, on_message, secret_key)
    if transport == "tcp":
        return TcpServerEndpoint(local_port, on_message, secret_key)
    return PtyEndpoint(on_message, secret_key)
