"""MAVLink links: one pymavlink connection, read on the asyncio loop, shared by its vehicles.

A link is opened from a pymavlink connection string (``udpin:``, ``udpout:``,
``tcp:``, a serial device). Its file descriptor is watched with the loop's
``add_reader``: reads never block and nothing runs in a thread. Every frame
is parsed as MAVLink 2 and filtered: bad bytes, bad CRCs, bad or missing
signatures (when signing is on) and the broken tail of a UDP datagram are
counted and dropped; messages addressed to another GCS are dropped; the rest
go to the driver of their source system (several vehicles can share a link,
told apart by system id). The link sends the GCS heartbeat at 1 Hz and
records every frame, both ways, to its ``.tlog``.

One owner per vehicle: a listening UDP address (``udpin:``, ``udp:``) is
bound without SO_REUSEADDR (pymavlink sets it, so a second GCS would bind
too and steal half the telemetry); a second GCS on the same address gets
:class:`~drivers.mavlink.errors.AddressInUse` before anything is sent. A
heartbeat of another GCS with this GCS's system id on the link is recorded
(:attr:`MavlinkLink.rival`) and told to the drivers, which then refuse to
arm (:class:`~drivers.mavlink.errors.AnotherGcs`).

Link health: every vehicle frame's sequence number goes into that system's
:class:`~drivers.mavlink.health.LinkHealth` (:meth:`MavlinkLink.health`);
a RADIO_STATUS (from the vehicle or its telemetry radio) goes into every
vehicle's health on the link.

A TCP connection or a serial port is a byte stream: one parser keeps a
frame split across reads, and the link reads and writes the stream's fd
itself, never blocking (a frame the peer's buffer cannot take is dropped
and counted in ``unsent``). When the vehicle closes a TCP connection, the
link connects again in the background every :data:`RECONNECT_PERIOD_S` of
the clock until the vehicle listens again; meanwhile frames are dropped
(``unsent``), the drivers see the vehicle's heartbeats stop (link LOST) and
come back (link restored). A serial device that hangs up is no longer read.

Links live in a :class:`LinkPool` in ``DriverContext.resources`` so drivers
naming the same address share one.
"""

from __future__ import annotations

import asyncio
import contextlib
import errno
import logging
import os
import select
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from drivers.errors import LinkLost
from drivers.mavlink.dialect import (
    AUTOPILOT_COMPONENT,
    GCS_TYPE,
    mavlink,
    mavutil,
    new_encoder,
)
from drivers.mavlink.errors import AddressInUse, MavlinkConfigError
from drivers.mavlink.health import LinkHealth, RadioReading
from drivers.mavlink.tlog import TlogWriter
from drivers.resources import Resource
from sim.kernel.clock import Clock, ClockTimeout, wait_for

log = logging.getLogger(__name__)

POOL_RESOURCE = Resource.MAVLINK_LINKS
"""Key of the :class:`LinkPool` in ``DriverContext.resources``."""
READ_CHUNK_BYTES = 65535
READS_PER_WAKEUP = 256
HEARTBEAT_PERIOD_S = 1.0
RECONNECT_PERIOD_S = 1.0
"""A closed TCP connection is tried again this often (clock seconds)."""
CONNECT_TIMEOUT_S = 2.0
RIVAL_FORGET_S = 5.0
"""Another GCS with our system id unheard for this long (five of its heartbeats) is gone."""
_SIGNING_EPOCH_S = 1_420_070_400

MessageHandler = Callable[[object], None]
RivalListener = Callable[[int, tuple[int, int]], None]


@dataclass
class LinkStats:
    """What a link received, dropped and sent."""

    bytes_received: int = 0
    messages: int = 0
    malformed: int = 0
    bad_signature: int = 0
    truncated: int = 0
    unknown_message: int = 0
    lost: int = 0
    not_for_us: int = 0
    unclaimed: int = 0
    sent: int = 0
    unsent: int = 0
    reconnects: int = 0
    radio_status: int = 0
    lost_by_source: dict[tuple[int, int], int] = field(default_factory=dict)

    @property
    def rejected(self) -> int:
        return self.malformed + self.bad_signature + self.truncated


@dataclass(frozen=True)
class LinkSettings:
    """What drivers sharing a link must agree on."""

    address: str
    gcs_system_id: int = 255
    gcs_component_id: int = 190
    baud: int = 57600
    signing_key: bytes | None = None
    signing_link_id: int | None = None
    tlog_path: Path | None = None


class MavlinkLink:
    """One connection and the vehicles behind it."""

    def __init__(self, settings: LinkSettings, clock: Clock) -> None:
        self.settings = settings
        self.clock = clock
        self.stats = LinkStats()
        self._connection: mavutil.mavfile | None = None
        self._encoder: mavlink.MAVLink | None = None
        self._parser: mavlink.MAVLink | None = None
        self._datagrams = False
        self._stream: str | None = None  # "tcp" or "serial": a byte stream the link reads and writes itself
        self._fd: int | None = None
        self._reconnect_task: asyncio.Task[None] | None = None
        self._last_connect_s = -float("inf")
        self._loop: asyncio.AbstractEventLoop | None = None
        self._handlers: dict[int, MessageHandler] = {}
        self._claimers: list[Callable[[object], bool]] = []
        self._health: dict[int, LinkHealth] = {}
        self._radio: RadioReading | None = None
        self._rival_listeners: list[RivalListener] = []
        self._rival: tuple[int, int] | None = None
        self._rival_heard_s = -float("inf")
        self._tlog: TlogWriter | None = None
        self._heartbeat_task: asyncio.Task[None] | None = None
        self._open = False

    @property
    def address(self) -> str:
        return self.settings.address

    @property
    def is_open(self) -> bool:
        return self._open

    @property
    def local_port(self) -> int | None:
        """The local port of the link's socket: for ``udpin:HOST:0`` the one the system picked.

        ``None`` while closed, or for a link with no network socket (serial).
        """
        connection = self._connection
        sock = getattr(connection, "port", None) if self._open else None
        if not isinstance(sock, socket.socket):
            return None
        return int(sock.getsockname()[1])

    @property
    def connected(self) -> bool:
        """Open and, for a stream, connected to its peer (a TCP link may be reconnecting)."""
        return self._open and self._fd is not None

    # ---------------------------------------------------------- lifecycle

    async def open(self) -> None:
        """Open the connection (in a worker thread: pymavlink may block while connecting)."""
        settings = self.settings
        try:
            connection = await asyncio.to_thread(
                mavutil.mavlink_connection,
                settings.address,
                baud=settings.baud,
                source_system=settings.gcs_system_id,
                source_component=settings.gcs_component_id,
                retries=0,  # a refused TCP connect fails at once (pymavlink prints and sleeps between retries)
            )
        except ImportError as error:
            raise MavlinkConfigError("link", f"address {settings.address!r}: {error} (install pyserial for serial links)") from error
        except OSError as error:
            if error.errno == errno.EADDRINUSE:
                host, port = _host_port(settings.address)
                raise AddressInUse("link", host, port) from None
            raise LinkLost("link", f"cannot open {settings.address!r}: {_one_line(error)}") from None
        except ValueError as error:
            raise LinkLost("link", f"cannot open {settings.address!r}: {_one_line(error)}") from None
        if isinstance(connection, mavutil.mavudp) and connection.udp_server:
            _bind_exclusively(connection, any_port=settings.address.rpartition(":")[2] == "0")
        elif isinstance(connection, mavutil.mavudp):
            await _resolve_destination(connection, settings.address)
        fd = getattr(connection, "fd", None)
        if fd is None:
            connection.close()
            raise MavlinkConfigError("link", f"address {settings.address!r}: this kind of connection has no file descriptor to watch")
        self._connection = connection
        self._datagrams = isinstance(connection, (mavutil.mavudp, mavutil.mavmcast))
        if isinstance(connection, mavutil.mavtcp) and not isinstance(connection, mavutil.mavuds):
            self._stream = "tcp"
        elif isinstance(connection, mavutil.mavserial):
            self._stream = "serial"
        if self._stream is not None:
            os.set_blocking(fd, False)  # pyserial and mavtcp open non-blocking already; make sure
        self._encoder = new_encoder(_StreamWriter(self) if self._stream else connection, settings.gcs_system_id, settings.gcs_component_id)
        self._parser = new_encoder(None, settings.gcs_system_id, settings.gcs_component_id)
        connection.mav = self._encoder
        if settings.signing_key is not None:
            for encoder in (self._encoder, self._parser):
                encoder.signing.secret_key = settings.signing_key
                encoder.signing.sign_outgoing = encoder is self._encoder
                encoder.signing.allow_unsigned_callback = None
                encoder.signing.link_id = settings.signing_link_id or 0
                encoder.signing.timestamp = int(max(time.time() - _SIGNING_EPOCH_S, 0.0) * 100_000)
        if settings.tlog_path is not None:
            self._tlog = TlogWriter(settings.tlog_path)
            self._encoder.set_send_callback(self._record_sent)
        else:
            self._encoder.set_send_callback(self._count_sent)
        self._loop = asyncio.get_running_loop()
        self._fd = fd
        self._loop.add_reader(fd, self._readable)
        self._last_connect_s = self.clock.now_s()
        self._open = True
        self._heartbeat_task = self._loop.create_task(self._heartbeats(), name=f"mavlink-heartbeat {settings.address}")

    async def close(self) -> None:
        if not self._open:
            return
        self._open = False
        for task in (self._heartbeat_task, self._reconnect_task):
            if task is not None:
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task
        if self._loop is not None and self._fd is not None and not self._loop.is_closed():
            self._loop.remove_reader(self._fd)
        self._fd = None
        if self._connection is not None:
            with contextlib.suppress(OSError):
                self._connection.close()
        if self._tlog is not None:
            self._tlog.close()

    # ------------------------------------------------------- subscribers

    def subscribe(self, system_id: int, handler: MessageHandler) -> None:
        if system_id in self._handlers:
            raise MavlinkConfigError(
                "link", f"system id {system_id} on {self.address} is already driven by another vehicle of this mission"
            )
        self._handlers[system_id] = handler

    def unsubscribe(self, system_id: int) -> None:
        self._handlers.pop(system_id, None)

    @property
    def rival(self) -> tuple[int, int] | None:
        """(system, component) of another GCS with this GCS's system id heard within
        :data:`RIVAL_FORGET_S`, or ``None``."""
        if self._rival is None or self.clock.now_s() - self._rival_heard_s > RIVAL_FORGET_S:
            return None
        return self._rival

    def health(self, system_id: int) -> LinkHealth:
        """The link health of vehicle ``system_id`` (created on first use)."""
        health = self._health.get(system_id)
        if health is None:
            health = self._health[system_id] = LinkHealth()
            if self._radio is not None:
                health.observe_radio(self._radio)
        return health

    def on_rival(self, listener: RivalListener) -> Callable[[], None]:
        """Call ``listener(system_id, (system, component))`` when another GCS with our system id
        is heard (at once if one was already). Returns a function removing the listener."""
        self._rival_listeners.append(listener)
        rival = self.rival
        if rival is not None:
            listener(self.settings.gcs_system_id, rival)
        return lambda: self._rival_listeners.remove(listener) if listener in self._rival_listeners else None

    def claim_first(self, claimer: Callable[[object], bool]) -> Callable[[], None]:
        """Offer ``claimer`` every vehicle heartbeat of a system nobody drives; it returns
        True when it takes the system. Returns a function withdrawing the offer."""
        self._claimers.append(claimer)
        return lambda: self._claimers.remove(claimer) if claimer in self._claimers else None

    @property
    def claimed_systems(self) -> frozenset[int]:
        return frozenset(self._handlers)

    # ------------------------------------------------------------ sending

    def send(self, message) -> None:
        """Encode and send one message (sequence number and signature added)."""
        if not self._open or self._encoder is None:
            raise LinkLost("link", f"{self.address} is closed")
        self._encoder.send(message)

    def _write_stream(self, frame: bytes) -> None:
        """Write one frame to the stream's fd without blocking; a frame that cannot go is counted."""
        fd = self._fd
        if fd is None:
            self.stats.unsent += 1
            return
        try:
            written = os.write(fd, frame)
        except (BlockingIOError, InterruptedError):
            self.stats.unsent += 1
            return
        except OSError as error:
            self.stats.unsent += 1
            self._peer_gone(f"write failed: {error}")
            return
        if written < len(frame):
            self.stats.unsent += 1  # a cut frame: the vehicle drops it as malformed
            log.debug("%s: the peer's buffer took %d of %d bytes", self.address, written, len(frame))

    def _count_sent(self, message) -> None:
        self.stats.sent += 1

    def _record_sent(self, message) -> None:
        self.stats.sent += 1
        if self._tlog is not None:
            self._tlog.write(bytes(message.get_msgbuf()))

    async def _heartbeats(self) -> None:
        heartbeat = mavlink.MAVLink_heartbeat_message(GCS_TYPE, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3)
        while self._open:
            try:
                self.send(heartbeat)
            except LinkLost:
                return
            if self._tlog is not None:
                self._tlog.flush()
            await self.clock.sleep(HEARTBEAT_PERIOD_S)

    # ---------------------------------------------------------- receiving

    def _readable(self) -> None:
        for _ in range(READS_PER_WAKEUP):
            data = self._read()
            if not data:
                return
            self._received(data)

    def _read(self) -> bytes:
        connection = self._connection
        fd = self._fd
        if fd is None or connection is None:
            return b""
        try:
            if self._datagrams:
                data = connection.recv()
            elif self._stream is not None:
                data = os.read(fd, READ_CHUNK_BYTES)
                if not data and (self._stream == "tcp" or _hung_up(fd)):
                    # TCP: end of stream. A serial port in pyserial's raw mode (VMIN 0)
                    # also reads empty when drained, so only a hang-up counts there.
                    self._peer_gone("closed by the vehicle")
            else:
                data = connection.recv(READ_CHUNK_BYTES)
        except (BlockingIOError, InterruptedError):
            return b""
        except OSError as error:
            self._peer_gone(f"read failed: {error}")
            return b""
        return bytes(data) if data else b""

    def _peer_gone(self, reason: str) -> None:
        """A stream connection ended: stop watching it (the drivers see the link lost); a TCP
        link connects again in the background."""
        fd, self._fd = self._fd, None
        if fd is None:
            return
        if self._loop is not None and not self._loop.is_closed():
            self._loop.remove_reader(fd)
        if self._stream != "tcp" or not self._open or self._loop is None:
            log.warning("%s: %s; no longer read", self.address, reason)
            return
        log.warning("%s: %s; connecting again every %g s", self.address, reason, RECONNECT_PERIOD_S)
        if self._connection is not None:
            with contextlib.suppress(OSError):
                self._connection.port.close()
        if self._reconnect_task is None or self._reconnect_task.done():
            self._reconnect_task = self._loop.create_task(self._reconnect(), name=f"mavlink-reconnect {self.address}")

    async def _reconnect(self) -> None:
        """Connect to the vehicle again, one attempt every RECONNECT_PERIOD_S, never blocking the loop."""
        loop = asyncio.get_running_loop()
        connection = self._connection
        if connection is None:
            return
        destination = connection.destination_addr
        while self._open:
            wait_s = self._last_connect_s + RECONNECT_PERIOD_S - self.clock.now_s()
            if wait_s > 0:
                await self.clock.sleep(wait_s)
            self._last_connect_s = self.clock.now_s()
            sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            sock.setblocking(False)
            try:
                await wait_for(self.clock, loop.sock_connect(sock, destination), CONNECT_TIMEOUT_S)
            except (OSError, ClockTimeout) as error:
                sock.close()
                log.debug("%s: reconnecting failed: %s", self.address, error)
                continue
            except BaseException:
                sock.close()
                raise
            if self._closed_meanwhile():
                sock.close()
                return
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            connection.port = sock
            connection.fd = sock.fileno()
            self._forget_partial_frame()
            self._fd = sock.fileno()
            loop.add_reader(self._fd, self._readable)
            self.stats.reconnects += 1
            log.warning("%s: connected again", self.address)
            return

    def _closed_meanwhile(self) -> bool:
        """Whether the link was closed (while a coroutine of it waited)."""
        return not self._open

    def _forget_partial_frame(self) -> bool:
        """Drop the parser's partial frame (a datagram's broken tail, a closed stream's); True if there was one."""
        parser = self._parser
        if parser is None or parser.buf_len() == 0:
            return False
        parser.buf = bytearray()
        parser.buf_index = 0
        parser.expected_length = mavlink.HEADER_LEN_V1 + 2
        return True

    def _received(self, data: bytes) -> None:
        stats = self.stats
        parser = self._parser
        if parser is None:
            return
        stats.bytes_received += len(data)
        try:
            messages = parser.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 - hostile bytes must not stop the link
            stats.malformed += 1
            messages = []
        if self._datagrams and self._forget_partial_frame():
            stats.truncated += 1
        for message in messages:
            self._dispatch(message)

    def _dispatch(self, message) -> None:
        stats = self.stats
        message_id = message.get_msgId()
        if message_id == mavlink.MAVLINK_MSG_ID_BAD_DATA:
            if "signature" in str(getattr(message, "reason", "")).lower():
                stats.bad_signature += 1
            else:
                stats.malformed += 1
            return
        if message_id < 0:
            stats.unknown_message += 1
            self._track_unknown(message)
            return
        header = message.get_header()
        source = (header.srcSystem, header.srcComponent)
        settings = self.settings
        if header.srcSystem == settings.gcs_system_id:
            self._check_rival(message, source)
            return
        self._track_sequence(source, header.seq)
        stats.messages += 1
        if self._tlog is not None:
            self._tlog.write(bytes(message.get_msgbuf()))
        if message_id == mavlink.MAVLINK_MSG_ID_RADIO_STATUS:
            self._on_radio_status(message)
            if header.srcSystem not in self._handlers:
                return  # the telemetry radio's own (system 51): known, and about the whole link
        target_system = getattr(message, "target_system", None)
        target_component = getattr(message, "target_component", None)
        if (target_system not in (None, 0, settings.gcs_system_id)) or (target_component not in (None, 0, settings.gcs_component_id)):
            stats.not_for_us += 1
            return
        handler = self._handlers.get(header.srcSystem)
        if handler is None:
            if not self._offer(message):
                stats.unclaimed += 1
            return
        try:
            handler(message)
        except Exception:
            log.exception("%s: handling %s from system %d failed", self.address, message.get_type(), header.srcSystem)

    def _offer(self, message) -> bool:
        if message.get_type() != "HEARTBEAT" or message.get_srcComponent() != AUTOPILOT_COMPONENT or message.type == GCS_TYPE:
            return False
        for claimer in tuple(self._claimers):
            if claimer(message):
                self._claimers.remove(claimer)
                handler = self._handlers.get(message.get_srcSystem())
                if handler is not None:
                    handler(message)
                return True
        return False

    def _track_sequence(self, source: tuple[int, int], seq: int) -> None:
        health = self.health(source[0])
        before = health.lost_total
        health.observe(source[1], seq, self.clock.now_s())
        gap = health.lost_total - before
        if gap:
            self.stats.lost += gap
            self.stats.lost_by_source[source] = self.stats.lost_by_source.get(source, 0) + gap

    def _track_unknown(self, message) -> None:
        """A frame of an unknown message id still took a sequence number of its sender."""
        frame = bytes(getattr(message, "_msgbuf", b""))
        if len(frame) >= 10 and frame[0] == mavlink.PROTOCOL_MARKER_V2:
            seq, system_id, component_id = frame[4], frame[5], frame[6]
        elif len(frame) >= 6 and frame[0] == mavlink.PROTOCOL_MARKER_V1:
            seq, system_id, component_id = frame[2], frame[3], frame[4]
        else:
            return
        if system_id != self.settings.gcs_system_id:
            self._track_sequence((system_id, component_id), seq)

    def _on_radio_status(self, message) -> None:
        self.stats.radio_status += 1
        reading = RadioReading(
            self.clock.now_s(),
            int(message.rssi),
            int(message.remrssi),
            int(message.rxerrors),
            int(message.fixed),
            int(message.noise),
            int(message.remnoise),
        )
        self._radio = reading
        for health in self._health.values():
            health.observe_radio(reading)

    def _check_rival(self, message, source: tuple[int, int]) -> None:
        """A frame with our own system id: our echo (multicast), or another GCS using our id."""
        if message.get_type() != "HEARTBEAT" or message.type != GCS_TYPE:
            return
        own = (self.settings.gcs_system_id, self.settings.gcs_component_id)
        if source == own and isinstance(self._connection, mavutil.mavmcast):
            return
        first = self.rival is None
        self._rival = source
        self._rival_heard_s = self.clock.now_s()
        if first:
            log.warning("%s: another GCS with system id %d (component %d) is on this link", self.address, source[0], source[1])
            for listener in tuple(self._rival_listeners):
                listener(source[0], source)


class _StreamWriter:
    """What a stream link's encoder writes to: the link's own fd, never blocking."""

    def __init__(self, link: MavlinkLink) -> None:
        self._link = link

    def write(self, frame: bytes) -> None:
        self._link._write_stream(bytes(frame))


def _host_port(address: str) -> tuple[str, int]:
    """HOST and PORT of a ``udpin:HOST:PORT``-style address."""
    host, _, port = address.split(":", 1)[1].rpartition(":")
    return host or "0.0.0.0", int(port) if port.isdigit() else 0


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split()) or type(error).__name__


def _bind_exclusively(connection, any_port: bool) -> None:
    """Rebind a pymavlink listening UDP socket without SO_REUSEADDR, so no other program
    can bind the address while the link has it (and this fails if one already has).

    With ``any_port`` (the address asked for port 0) the new socket asks the system
    for a port of its own (not pymavlink's, which another program could take
    between close and bind).
    """
    host, port = connection.port.getsockname()
    address = (host, 0 if any_port else port)
    connection.port.close()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(address)
    except OSError as error:
        sock.close()
        if error.errno == errno.EADDRINUSE:
            raise AddressInUse("link", address[0], int(address[1])) from None
        raise LinkLost("link", f"cannot bind {address[0]}:{address[1]}: {_one_line(error)}") from None
    sock.setblocking(False)
    mavutil.set_close_on_exec(sock.fileno())
    connection.port = sock
    connection.fd = sock.fileno()


async def _resolve_destination(connection, address: str) -> None:
    """Resolve a ``udpout:`` host once, off the loop (pymavlink would resolve it in every
    send, blocking, and swallow the failure)."""
    host, port = connection.destination_addr
    try:
        ip = await asyncio.to_thread(socket.gethostbyname, host)
    except OSError as error:
        connection.close()
        raise LinkLost("link", f"cannot open {address!r}: cannot resolve {host!r}: {_one_line(error)}") from None
    connection.destination_addr = (ip, int(port))
    connection.resolved_destination_addr = ip


def _hung_up(fd: int) -> bool:
    """Whether ``fd``'s peer has hung up (a serial device unplugged, a pty's master closed)."""
    poller = select.poll()
    poller.register(fd, select.POLLIN)
    return any(mask & (select.POLLHUP | select.POLLERR | select.POLLNVAL) for _, mask in poller.poll(0))


class LinkPool:
    """The open links of a mission, by address; drivers acquire and release them."""

    def __init__(self) -> None:
        self._links: dict[str, tuple[MavlinkLink, int]] = {}
        self._opening: dict[str, asyncio.Future[MavlinkLink]] = {}

    async def acquire(self, settings: LinkSettings, clock: Clock) -> MavlinkLink:
        address = settings.address
        entry = self._links.get(address)
        if entry is not None:
            link, users = entry
            self._check_same(link.settings, settings)
            self._links[address] = (link, users + 1)
            return link
        if address in self._opening:
            link = await asyncio.shield(self._opening[address])
            return await self.acquire(settings, clock)
        future: asyncio.Future[MavlinkLink] = asyncio.get_running_loop().create_future()
        self._opening[address] = future
        link = MavlinkLink(settings, clock)
        try:
            await link.open()
        except BaseException as error:
            future.set_exception(error)
            future.exception()
            raise
        finally:
            self._opening.pop(address, None)
        future.set_result(link)
        self._links[address] = (link, 1)
        return link

    async def release(self, link: MavlinkLink) -> None:
        entry = self._links.get(link.address)
        if entry is None or entry[0] is not link:
            return
        users = entry[1] - 1
        if users > 0:
            self._links[link.address] = (link, users)
            return
        del self._links[link.address]
        await link.close()

    def links(self) -> list[MavlinkLink]:
        return [link for link, _ in self._links.values()]

    @staticmethod
    def _check_same(existing: LinkSettings, wanted: LinkSettings) -> None:
        for name in ("gcs_system_id", "gcs_component_id", "baud", "signing_key", "signing_link_id"):
            if getattr(existing, name) != getattr(wanted, name):
                raise MavlinkConfigError("link", f"vehicles sharing {existing.address} must agree on {name}")
