"""One cflib ``Crazyflie`` on the GCS's asyncio loop.

cflib runs its own threads (link receive, packet dispatch, parameter
updates, pings). Every callback of theirs is handed to the loop with
``loop.call_soon_threadsafe``; the loop never waits on cflib: the calls that
block (``open_link``, ``close_link``) go through ``asyncio.to_thread``, and
sending is a non-blocking socket or queue write. This is the only module of
the driver that imports cflib.

The link state cflib reports (``fully_connected``, ``connection_failed``,
``connection_lost``) comes through :class:`LinkEvents`; silence is measured
here too (``seconds since the last packet``), because over UDP nothing ever
fails, and over the radio cflib gives up only after many lost packets.

cflib logs the exceptions of its threads (a missing Crazyradio, a callback
that failed) with tracebacks at WARNING and ERROR; the driver reports what
went wrong itself, in one line, so :func:`quiet_cflib_logging` turns every
cflib record of WARNING and above into a DEBUG record (shown only when
cflib's loggers are set to DEBUG).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import threading
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import cflib.crtp
from cflib.crazyflie import Crazyflie
from cflib.crazyflie.log import LogConfig
from cflib.crazyflie.platformservice import VERSION_COMMAND, VERSION_GET_FIRMWARE
from cflib.crtp.crtpstack import CRTPPacket, CRTPPort

from sim.kernel.clock import Clock

T = TypeVar("T")

log = logging.getLogger(__name__)

_drivers_ready = False
_drivers_lock = threading.Lock()

KNOWN_PORTS = frozenset(value for name, value in vars(CRTPPort).items() if name.isupper() and value != CRTPPort.ALL)
LOG_PORT, LOG_DATA_CHANNEL = int(CRTPPort.LOGGING), 2
LOG_DATA_HEADER_BYTES = 4  # block id and a 24-bit timestamp


def init_cflib_drivers() -> None:
    """``cflib.crtp.init_drivers()``, once per process, with cflib's logging quietened."""
    global _drivers_ready
    with _drivers_lock:
        if not _drivers_ready:
            cflib.crtp.init_drivers()
            quiet_cflib_logging()
            _drivers_ready = True


class _DemoteToDebug(logging.Filter):
    """Turn a cflib WARNING / ERROR (often with a traceback) into a DEBUG record."""

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno >= logging.WARNING:
            record.levelno, record.levelname = logging.DEBUG, "DEBUG"
            return logging.getLogger(record.name).isEnabledFor(logging.DEBUG)
        return True


_DEMOTE = _DemoteToDebug()


def quiet_cflib_logging() -> None:
    """Demote the warnings and errors of every cflib logger to DEBUG (see the module docstring)."""
    names = [name for name in logging.Logger.manager.loggerDict if name == "cflib" or name.startswith("cflib.")]
    for name in names:
        logger = logging.getLogger(name)
        if _DEMOTE not in logger.filters:
            logger.addFilter(_DEMOTE)


@dataclass
class LinkEvents:
    """Callbacks on the loop for what cflib reports."""

    on_connected: Callable[[], None]
    on_failed: Callable[[str], None]
    on_lost: Callable[[str], None]
    on_console: Callable[[str], None]
    on_link_quality: Callable[[float], None] = lambda quality_percent: None


class LogStream:
    """One started log block; its data arrive on the loop as dicts by full variable name."""

    def __init__(self, config: LogConfig, period_ms: int) -> None:
        self.config = config
        self.period_ms = period_ms
        self.started = asyncio.get_running_loop().create_future()

    @property
    def name(self) -> str:
        return self.config.name


class CflibLink:
    """A cflib connection to one Crazyflie at ``uri``."""

    def __init__(self, uri: str, clock: Clock, events: LinkEvents, cache_dir: Path | None) -> None:
        init_cflib_drivers()
        self.uri = uri
        self._clock = clock
        self._events = events
        self._loop = asyncio.get_running_loop()
        cache = str(cache_dir) if cache_dir is not None else None
        if cache_dir is not None:
            cache_dir.mkdir(parents=True, exist_ok=True)
        self.cf = Crazyflie(ro_cache=cache, rw_cache=cache)
        self.last_packet_s = -math.inf
        self.packets_received = 0
        self.unknown_packets = 0  # on a port cflib does not serve (written by cflib's thread only)
        self.truncated_packets = 0  # log data shorter than its header
        self._open = False
        cf = self.cf
        cf.fully_connected.add_callback(lambda uri: self._to_loop(self._events.on_connected))
        cf.connection_failed.add_callback(lambda uri, message: self._to_loop(self._events.on_failed, str(message)))
        cf.connection_lost.add_callback(lambda uri, message: self._to_loop(self._events.on_lost, str(message)))
        cf.console.receivedChar.add_callback(lambda text: self._to_loop(self._events.on_console, text))
        cf.packet_received.add_callback(self._packet_received)
        cf.link_statistics.link_quality_updated.add_callback(lambda quality: self._to_loop(self._events.on_link_quality, float(quality)))

    # ------------------------------------------------------------ threads

    def _to_loop(self, callback: Callable, *args) -> None:
        """Run ``callback(*args)`` on the loop (called from cflib's threads)."""
        with contextlib.suppress(RuntimeError):  # the loop is closed: the GCS is gone
            self._loop.call_soon_threadsafe(callback, *args)

    def _packet_received(self, packet) -> None:
        self.last_packet_s = self._clock.now_s()  # a float store: safe from cflib's thread
        self.packets_received += 1
        port = packet.port
        if port not in KNOWN_PORTS:
            self.unknown_packets += 1
        elif port == LOG_PORT and packet.channel == LOG_DATA_CHANNEL and len(packet.data) < LOG_DATA_HEADER_BYTES:
            self.truncated_packets += 1

    # -------------------------------------------------------- open, close

    async def open(self) -> None:
        """Start cflib's connection sequence; ``LinkEvents.on_connected`` says when it is done."""
        await asyncio.to_thread(self.cf.open_link, self.uri)
        self._open = True

    async def close(self, *, stop_motors: bool = True) -> None:
        """Close the link. cflib sends a zero-thrust setpoint first (motors off); with
        ``stop_motors=False`` the link is shut without it (a vehicle landing on its own lands)."""
        if not self._open:
            return
        self._open = False
        await asyncio.to_thread(close_crazyflie, self.cf, stop_motors=stop_motors)

    @property
    def is_open(self) -> bool:
        return self._open and self.cf.link is not None

    @property
    def protocol_version(self) -> int:
        return int(self.cf.platform.get_protocol_version())

    async def firmware_release(self, timeout_s: float) -> str | None:
        """The firmware's release tag (platform port, ``getFirmwareVersion``); ``None`` if it does not say."""
        answer: asyncio.Future[str] = self._loop.create_future()

        def version(packet) -> None:
            data = bytes(packet.data)
            if data[:1] == bytes((VERSION_GET_FIRMWARE,)):
                text = data[1:].split(b"\0", 1)[0].decode("ascii", "replace").strip()
                self._to_loop(lambda: _settle(answer, text))

        self.cf.add_header_callback(version, CRTPPort.PLATFORM, VERSION_COMMAND)
        try:
            request = CRTPPacket()
            request.set_header(CRTPPort.PLATFORM, VERSION_COMMAND)
            request.data = (VERSION_GET_FIRMWARE,)
            self.cf.send_packet(request)
            return await asyncio.wait_for(answer, timeout_s) or None
        except TimeoutError:
            return None
        finally:
            self.cf.remove_header_callback(version, CRTPPort.PLATFORM, VERSION_COMMAND)

    # ------------------------------------------------------- parameters

    def has_parameter(self, name: str) -> bool:
        return self.cf.param.toc.get_element_by_complete_name(name) is not None

    def parameter_read_only(self, name: str) -> bool:
        element = self.cf.param.toc.get_element_by_complete_name(name)
        return element is not None and element.access == element.RO_ACCESS

    def parameter_value(self, name: str) -> str | None:
        group, _, short = name.partition(".")
        return self.cf.param.values.get(group, {}).get(short)

    async def set_parameter(self, name: str, value: float, timeout_s: float) -> float:
        """Write a parameter and wait for the Crazyflie's echo; returns the stored value."""
        group, _, short = name.partition(".")
        answer: asyncio.Future[float] = self._loop.create_future()

        def updated(full_name: str, text: str) -> None:
            self._to_loop(lambda: _settle(answer, float(text)))

        self.cf.param.add_update_callback(group=group, name=short, cb=updated)
        try:
            self.cf.param.set_value(name, value)
            return await asyncio.wait_for(answer, timeout_s)
        finally:
            self.cf.param.remove_update_callback(group=group, name=short, cb=updated)

    # -------------------------------------------------------------- log

    def has_log_variable(self, name: str) -> bool:
        return self.cf.log.toc.get_element_by_complete_name(name) is not None

    def start_log(self, name: str, variables: Sequence[str], period_ms: int, on_data: Callable[[int, dict[str, float]], None]) -> LogStream:
        """Create and start a log block; ``on_data(timestamp_ms, values)`` runs on the loop for every sample."""
        config = LogConfig(name, period_ms)
        for variable in variables:
            config.add_variable(variable)
        stream = LogStream(config, period_ms)
        config.data_received_cb.add_callback(lambda timestamp, data, conf: self._to_loop(on_data, int(timestamp), data))
        config.started_cb.add_callback(lambda conf, started: self._to_loop(self._started, stream, bool(started)))
        config.error_cb.add_callback(lambda conf, message: self._to_loop(self._log_error, stream, str(message)))
        self.cf.log.add_config(config)
        config.start()
        return stream

    @staticmethod
    def _started(stream: LogStream, started: bool) -> None:
        if started and not stream.started.done():
            stream.started.set_result(True)

    @staticmethod
    def _log_error(stream: LogStream, message: str) -> None:
        if not stream.started.done():
            stream.started.set_exception(RuntimeError(f"log block {stream.name}: {message}"))

    # ---------------------------------------------------------- sending

    def send_velocity_world(self, vx_mps: float, vy_mps: float, vz_mps: float) -> None:
        with _quiet():
            self.cf.commander.send_velocity_world_setpoint(vx_mps, vy_mps, vz_mps, 0.0)

    def send_hover(self, vx_mps: float, vy_mps: float, z_m: float) -> None:
        with _quiet():
            self.cf.commander.send_hover_setpoint(vx_mps, vy_mps, 0.0, z_m)

    def send_notify_setpoint_stop(self, remain_valid_ms: int) -> None:
        self.cf.commander.send_notify_setpoint_stop(remain_valid_ms)

    def send_stop_setpoint(self) -> None:
        self.cf.commander.send_stop_setpoint()

    def takeoff(self, absolute_height_m: float, duration_s: float) -> None:
        self.cf.high_level_commander.takeoff(absolute_height_m, duration_s)

    def land(self, absolute_height_m: float, duration_s: float) -> None:
        self.cf.high_level_commander.land(absolute_height_m, duration_s)

    def request_arming(self, do_arm: bool) -> None:
        """The supervisor's arming request (cflib picks the port the firmware's protocol needs)."""
        with _quiet():
            self.cf.supervisor.send_arming_request(do_arm)

    def emergency_stop(self) -> None:
        with _quiet():
            self.cf.supervisor.send_emergency_stop()

    def send_external_pose(self, position_m: Sequence[float], quaternion_xyzw: Sequence[float]) -> None:
        self.cf.extpos.send_extpose(*position_m, *quaternion_xyzw)

    def send_external_position(self, position_m: Sequence[float]) -> None:
        self.cf.extpos.send_extpos(*position_m)


def close_crazyflie(cf: Crazyflie, *, stop_motors: bool = True) -> None:
    """``cf.close_link()`` without its 1 s wait for the packet dispatcher (blocking: run it in a thread).

    cflib's dispatcher thread waits up to a second for a packet before it
    sees that it should stop; it is told first and woken with an empty
    queue entry. With ``stop_motors=False`` the link closes without cflib's
    zero-thrust setpoint.
    """
    link = cf.link
    incoming = cf.incoming
    if incoming is not None and incoming.is_alive():
        incoming.stop()
        queue = getattr(link, "in_queue", None)
        if queue is not None:
            queue.put(None)
        incoming.join(timeout=1.0)
    if not stop_motors and link is not None:
        cf.link = None
        try:
            link.close()
        except Exception:  # closing a dead radio must not stop the GCS
            log.exception("closing the cflib link failed")
    try:
        cf.close_link()
    except Exception:  # as above: report, carry on closing
        log.exception("cflib close_link failed")


class _quiet(warnings.catch_warnings):
    """cflib warns on every setpoint to firmware older than protocol 9 and on legacy arming; we know."""

    def __enter__(self):
        result = super().__enter__()
        warnings.simplefilter("ignore", DeprecationWarning)
        warnings.simplefilter("ignore", UserWarning)
        return result


def _settle(future: asyncio.Future[T], value: T) -> None:
    """Give ``future`` its result unless it has one (or was cancelled)."""
    if not future.done():
        future.set_result(value)
