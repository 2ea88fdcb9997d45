"""Poses over Zenoh: session settings, a pose publisher and a pose subscriber.

``zenoh`` is imported lazily, so :class:`ZenohSettings` can be built and
checked (by the CLI, by config code) on a machine without it.

Defaults keep traffic on the loopback interface: peer mode, multicast
scouting off. Peers find each other only through explicit endpoints (or a
router). The processes of one machine meet at the **mocap endpoint**,
``tcp/127.0.0.1:7447`` (``$FLYSAFE_MOCAP_ENDPOINT`` overrides it): whoever
publishes poses (a bridge, a simulated mocap system) listens there, whoever
consumes them (``flysafe mocap echo``, the GCS) connects there
(:func:`role_endpoints`). A peer keeps retrying its connect endpoints, so
either side may start first, and reconnects when the other side restarts.
"""

from __future__ import annotations

import json
import logging
import os
import re
import socket
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import TYPE_CHECKING, Any, ClassVar, Literal, Self, get_args

from mocap.errors import ListenError, SettingsError, TransportError
from mocap.schema import (
    DEFAULT_PREFIX,
    MocapPose,
    encode_frame,
    encode_pose,
    frame_key,
    pose_key,
    subscription_key,
    validate_prefix,
)

if TYPE_CHECKING:  # pragma: no cover
    import zenoh

log = logging.getLogger(__name__)

Mode = Literal["peer", "client"]
MODES: tuple[str, ...] = get_args(Mode)
DEFAULT_LISTEN = ("tcp/127.0.0.1:0",)
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
ENDPOINT_ENV = "FLYSAFE_MOCAP_ENDPOINT"
_ENDPOINT_RE = re.compile(r"[a-z][a-z0-9-]*/\S+")

#: How a peer retries its connect endpoints until they answer (never gives up):
#: first after 0.1 s, then doubling up to once a second.
CONNECT_RETRY = {"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2}

PayloadCallback = Callable[[str, bytes], None]
"""Called on a Zenoh thread with (key expression, payload bytes)."""


def import_zenoh() -> Any:
    """The ``zenoh`` module, or a TransportError saying how to get it."""
    try:
        import zenoh
    except ImportError as error:  # pragma: no cover - zenoh is a dependency
        raise TransportError("the 'eclipse-zenoh' package is required for mocap transport: pip install eclipse-zenoh") from error
    return zenoh


def _check_endpoints(name: str, endpoints: Iterable[str]) -> tuple[str, ...]:
    checked = tuple(endpoints)
    for endpoint in checked:
        if not isinstance(endpoint, str) or _ENDPOINT_RE.fullmatch(endpoint) is None:
            raise SettingsError(f"{name}: {endpoint!r} is not a Zenoh endpoint like 'tcp/127.0.0.1:7447'")
    return checked


def default_endpoint() -> str:
    """The mocap endpoint of this machine: ``$FLYSAFE_MOCAP_ENDPOINT`` or ``tcp/127.0.0.1:7447``."""
    value = os.environ.get(ENDPOINT_ENV, "").strip()
    if not value:
        return DEFAULT_ENDPOINT
    return _check_endpoints(f"${ENDPOINT_ENV}", (value,))[0]


class Role(Enum):
    """Which side of the mocap endpoint a process takes when no endpoint is given."""

    PUBLISHER = "publisher"  # listens on the mocap endpoint (bridge, simulated mocap)
    SUBSCRIBER = "subscriber"  # connects to it (echo, the GCS)


def role_endpoints(
    role: Role, listen: Iterable[str] = (), connect: Iterable[str] = (), router: str | None = None, mode: str = "peer"
) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """``(listen, connect)``: the given endpoints, or the role's default when none is given.

    A peer publisher with no endpoints listens on :func:`default_endpoint`;
    a peer subscriber with none connects to it. Any endpoint given (listen,
    connect or a router) replaces the default entirely. A client gets no
    default: it must be told its router.
    """
    listen, connect = tuple(listen), tuple(connect)
    if listen or connect or router or mode != "peer":
        return listen, connect
    if role is Role.PUBLISHER:
        return (default_endpoint(),), ()
    return (), (default_endpoint(),)


def _check_file(name: str, path: str | None) -> None:
    """A SettingsError naming ``name`` when ``path`` is given but is no readable file."""
    if path is None:
        return
    if not os.path.isfile(path):
        raise SettingsError(f"{name}: file not found: {path}")
    if not os.access(path, os.R_OK):
        raise SettingsError(f"{name}: file not readable (permissions): {path}")


def check_credentials_file(path: str, name: str = "credentials_file") -> None:
    """Every non-blank line of a credentials (Zenoh dictionary) file must be ``user:password``."""
    try:
        with open(path, encoding="utf-8") as handle:
            lines = handle.read().splitlines()
    except (OSError, UnicodeDecodeError) as error:
        raise SettingsError(f"{name}: cannot read {path}: {error}") from error
    entries = [(number, line.strip()) for number, line in enumerate(lines, start=1) if line.strip()]
    if not entries:
        raise SettingsError(f"{name}: {path} holds no user:password line (nobody could connect)")
    for number, line in entries:
        user, sep, password = line.partition(":")
        if not sep or not user or not password:
            raise SettingsError(f"{name}: {path} line {number}: expected user:password")


def read_access_control(path: str, name: str = "access_control_file") -> str:
    """The text of an access-control file (Zenoh's ``access_control`` section, JSON5); Zenoh checks its content."""
    try:
        with open(path, encoding="utf-8") as handle:
            text = handle.read()
    except (OSError, UnicodeDecodeError) as error:
        raise SettingsError(f"{name}: cannot read {path}: {error}") from error
    if not text.strip():
        raise SettingsError(f"{name}: {path} is empty")
    return text


@dataclass(frozen=True)
class ZenohFields:
    """How a process joins the Zenoh network, as a mission file's ``mocap.zenoh`` gives it.

    - ``mode``: ``peer`` (default) or ``client`` (a client only connects, to
      ``connect`` endpoints or ``router``; ``listen`` is not used).
    - ``listen`` / ``connect``: endpoints such as ``tcp/127.0.0.1:7447``;
      none at all (nor a ``router``) means the role's default endpoint
      (:func:`role_endpoints`).
    - ``router``: a router endpoint, added to the connect endpoints.
    - ``multicast_scouting``: discover peers by UDP multicast (off: only
      explicit endpoints are used, nothing leaves the configured interfaces).
    - ``tls_root_ca`` / ``tls_cert`` / ``tls_key``: PEM paths for ``tls/``
      endpoints; ``tls_mutual`` makes both sides present certificates.
    - ``user`` / ``password``: Zenoh user-password authentication, what this
      process presents when it connects.
    - ``credentials_file``: the ``user:password`` lines (one per line) a
      listening peer accepts; Zenoh checks incoming sessions only against
      this file, so a peer that listens with ``user`` set needs it.
    - ``access_control_file``: a JSON5 file holding Zenoh's
      ``access_control`` section (rules, subjects by user name or
      certificate common name, policies): who may publish or subscribe what.

    Plain fields only: :class:`ZenohSettings` adds the checks. Pydantic
    validates this type where a config model declares it (unknown keys are
    refused, through ``__pydantic_config__``), so mocap needs no pydantic.
    """

    __pydantic_config__: ClassVar[dict[str, Any]] = {"extra": "forbid"}

    mode: Mode = "peer"
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    router: str | None = None
    multicast_scouting: bool = False
    tls_root_ca: str | None = None
    tls_cert: str | None = None
    tls_key: str | None = None
    tls_mutual: bool = False
    user: str | None = None
    password: str | None = field(default=None, repr=False)
    credentials_file: str | None = None
    access_control_file: str | None = None


@dataclass(frozen=True)
class ZenohSettings(ZenohFields):
    """How a mocap process joins the Zenoh network: :class:`ZenohFields`, checked, plus

    - ``listen`` defaults to ``tcp/127.0.0.1:0`` (a port the system picks);
    - ``adminspace``: answer admin-space queries (read only), which lets
      :func:`listening_endpoints` report the ports actually bound;
    - ``access_control``: Zenoh's ``access_control`` section as a mapping,
      for code that builds its own rules (the console does); it replaces
      ``access_control_file``'s.

    Every check raises :class:`SettingsError` naming the field.
    """

    listen: tuple[str, ...] = DEFAULT_LISTEN
    adminspace: bool = False
    access_control: Mapping[str, Any] | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise SettingsError(f"mode: {self.mode!r} is not one of {', '.join(MODES)}")
        object.__setattr__(self, "listen", _check_endpoints("listen", self.listen))
        object.__setattr__(self, "connect", _check_endpoints("connect", self.connect))
        if self.router is not None:
            _check_endpoints("router", (self.router,))
        if self.mode == "client" and not self.connect_endpoints:
            raise SettingsError("connect: client mode needs at least one connect endpoint or a router")
        if (self.tls_cert is None) != (self.tls_key is None):
            raise SettingsError("tls_cert/tls_key: give both the certificate and its private key, or neither")
        if self.tls_mutual and (self.tls_cert is None or self.tls_root_ca is None):
            raise SettingsError("tls_mutual: needs tls_root_ca, tls_cert and tls_key")
        for name in ("tls_root_ca", "tls_cert", "tls_key"):
            _check_file(name, getattr(self, name))
        if (self.user is None) != (self.password is None):
            raise SettingsError("user/password: give both, or neither")
        _check_file("credentials_file", self.credentials_file)
        if self.credentials_file is not None:
            check_credentials_file(self.credentials_file)
        _check_file("access_control_file", self.access_control_file)
        if self.access_control_file is not None:
            read_access_control(self.access_control_file)
        listens = self.mode == "peer" and bool(self.listen)
        if self.credentials_file is not None and not listens:
            raise SettingsError("credentials_file: only a peer that listens checks credentials; this one only connects")
        if self.user is not None and listens and self.credentials_file is None:
            raise SettingsError(
                "user/password: a peer that listens needs credentials_file (lines user:password) to check who connects; "
                f"it listens on {', '.join(self.listen)}"
            )

    @property
    def connect_endpoints(self) -> tuple[str, ...]:
        return self.connect + ((self.router,) if self.router else ())

    def json5_entries(self) -> dict[str, Any]:
        """The Zenoh configuration keys this maps to, as plain values."""
        entries: dict[str, Any] = {
            "mode": self.mode,
            "connect/endpoints": list(self.connect_endpoints),
            "scouting/multicast/enabled": self.multicast_scouting,
            "adminspace/enabled": self.adminspace,
        }
        if self.mode == "peer":
            entries["listen/endpoints"] = list(self.listen)
            # keep retrying the connect endpoints in the background: the peer may start later
            entries["connect/timeout_ms"] = -1
            entries["connect/exit_on_failure"] = False
            entries["connect/retry"] = dict(CONNECT_RETRY)
        else:
            entries["listen/endpoints"] = []
        tls = "transport/link/tls/"
        if self.tls_root_ca is not None:
            entries[tls + "root_ca_certificate"] = self.tls_root_ca
        if self.tls_cert is not None:
            entries[tls + "listen_certificate"] = self.tls_cert
            entries[tls + "listen_private_key"] = self.tls_key
            entries[tls + "connect_certificate"] = self.tls_cert
            entries[tls + "connect_private_key"] = self.tls_key
        if self.tls_mutual:
            entries[tls + "enable_mtls"] = True
        if self.user is not None:
            entries["transport/auth/usrpwd/user"] = self.user
            entries["transport/auth/usrpwd/password"] = self.password
        if self.credentials_file is not None:
            entries["transport/auth/usrpwd/dictionary_file"] = self.credentials_file
        if self.access_control is not None:
            entries["access_control"] = dict(self.access_control)
        return entries

    def to_zenoh_config(self) -> zenoh.Config:
        zenoh = import_zenoh()
        config = zenoh.Config()
        for key, value in self.json5_entries().items():
            try:
                config.insert_json5(key, json.dumps(value))
            except Exception as error:
                raise TransportError(f"zenoh config {key}={value!r} rejected: {error}") from error
        if self.access_control is None and self.access_control_file is not None:
            try:
                config.insert_json5("access_control", read_access_control(self.access_control_file))
            except SettingsError:
                raise
            except Exception as error:
                raise TransportError(f"access_control_file: {self.access_control_file} rejected by Zenoh: {error}") from error
        return config


_LISTEN_PROBLEMS = (
    ("Address already in use", "the port is already in use (is another bridge or mocap process listening there?)"),
    ("Cannot assign requested address", "the address is not one of this machine's"),
    ("Permission denied", "permission denied"),
)
_BOUND_RE = re.compile(r"bound to (\S+?): \[")


def _listen_error(settings: ZenohSettings, message: str) -> ListenError | None:
    """A ListenError naming the endpoint when Zenoh could not open a listener, else None."""
    for marker, problem in _LISTEN_PROBLEMS:
        if marker in message:
            found = _BOUND_RE.search(message)
            endpoint = found.group(1) if found else ", ".join(settings.listen)
            return ListenError(endpoint, problem)
    return None


def settings_for(role: Role, fields: dict[str, Any], *, adminspace: bool = False) -> ZenohSettings:
    """ZenohSettings from plain fields (a mission file's ``mocap.zenoh``), the role's default endpoint applied."""
    listen, connect = role_endpoints(
        role, fields.get("listen") or (), fields.get("connect") or (), fields.get("router"), fields.get("mode", "peer")
    )
    return ZenohSettings(**{**fields, "listen": listen, "connect": connect, "adminspace": adminspace})


def open_session(settings: ZenohSettings) -> zenoh.Session:
    """Open a Zenoh session (close it, or use it as a context manager).

    Raises :class:`ListenError` naming the endpoint when a listen endpoint
    cannot be opened, :class:`TransportError` otherwise.
    """
    zenoh = import_zenoh()
    config = settings.to_zenoh_config()
    try:
        return zenoh.open(config)
    except Exception as error:
        listen_error = _listen_error(settings, str(error))
        if listen_error is not None:
            raise listen_error from error
        if settings.mode == "client" and "Unable to connect" in str(error):
            raise TransportError(
                f"client mode: nothing answers at {', '.join(settings.connect_endpoints)} "
                "(a client does not wait; start the router or bridge first, or use peer mode, which keeps retrying)"
            ) from error
        raise TransportError(
            f"could not open a Zenoh session ({settings.mode}, listen={list(settings.listen)}, "
            f"connect={list(settings.connect_endpoints)}): {error}"
        ) from error


_TCP_ENDPOINT_RE = re.compile(r"tcp/(\[[^\]]+\]|[^:/\[\]]+):(\d{1,5})")


def tcp_endpoint_taken(endpoint: str, timeout_s: float = 0.5) -> bool:
    """True when something already accepts TCP connections at ``endpoint`` (``tcp/host:port``; other links: False)."""
    found = _TCP_ENDPOINT_RE.fullmatch(endpoint)
    if found is None or int(found.group(2)) == 0:
        return False
    host = found.group(1).strip("[]")
    try:
        with socket.create_connection((host, int(found.group(2))), timeout=timeout_s):
            return True
    except OSError:
        return False


def describe_endpoints(settings: ZenohSettings) -> str:
    """``"listening on A, connecting to B"``: where a session meets its peers, for messages."""
    parts = []
    if settings.mode == "peer" and settings.listen:
        parts.append("listening on " + ", ".join(settings.listen))
    if settings.connect_endpoints:
        parts.append("connecting to " + ", ".join(settings.connect_endpoints))
    return ", ".join(parts) or "no endpoints"


def connected_peers(session: zenoh.Session) -> int:
    """How many peers and routers the session is connected to right now."""
    info = session.info
    return len(list(info.peers_zid())) + len(list(info.routers_zid()))


def json_replies(session: zenoh.Session, key_expr: str, timeout_s: float) -> Iterator[Any]:
    """The JSON payloads of the replies to a query on ``key_expr`` (blocking); error replies and payloads that are not JSON are skipped."""
    for reply in session.get(key_expr, timeout=timeout_s):
        sample = reply.ok
        if sample is None:
            continue
        try:
            yield json.loads(sample.payload.to_bytes())
        except ValueError:
            continue


def listening_endpoints(session: zenoh.Session, timeout_s: float = 2.0) -> list[str]:
    """The endpoints ``session`` actually listens on (needs ``adminspace``).

    Useful with an ephemeral port (``tcp/127.0.0.1:0``) to tell a peer
    where to connect.
    """
    zid = str(session.zid())
    for info in json_replies(session, f"@/{zid}/*", timeout_s):
        if isinstance(info, dict) and isinstance(info.get("locators"), list):
            return [str(locator) for locator in info["locators"]]
    raise TransportError("listening endpoints unknown: open the session with adminspace=True")


def _is_matching(status: Any) -> bool:
    """A publisher's matching status as a bool (zenoh-python returns a MatchingStatus, always truthy)."""
    return bool(getattr(status, "matching", status))


class PosePublisher:
    """Publishes MocapPose samples, one Zenoh publisher per body key.

    Samples go at real-time priority and, when a transmit queue is full,
    wait for it rather than being dropped: on a healthy link nothing is lost.
    They are not marked express: Zenoh then batches samples only under
    back-pressure, which measured the same latency as express samples at a
    fraction of the CPU for bursts of 100 bodies per frame.
    """

    def __init__(self, session: zenoh.Session, prefix: str = DEFAULT_PREFIX, *, source: str = "bridge") -> None:
        self._zenoh = import_zenoh()
        self._session = session
        self._prefix = validate_prefix(prefix)
        self._frame_key = frame_key(self._prefix, source)
        self._publishers: dict[str, Any] = {}
        self.published_count = 0
        self._closed = False

    @property
    def prefix(self) -> str:
        return self._prefix

    def declare(self, bodies: Iterable[str]) -> None:
        """Declare the bodies' publishers up front (before waiting for subscribers)."""
        for body in bodies:
            self._publisher(body)

    def declare_frame(self) -> None:
        """Declare the frame publisher up front (before waiting for subscribers)."""
        self._publisher(None)

    def _publisher(self, body: str | None) -> Any:
        """The publisher of ``body``'s key, or of the frame key for None."""
        publisher = self._publishers.get(body)  # type: ignore[arg-type]
        if publisher is None:
            if self._closed:
                raise TransportError("publisher is closed")
            zenoh = self._zenoh
            publisher = self._session.declare_publisher(
                self._frame_key if body is None else pose_key(self._prefix, body),
                congestion_control=zenoh.CongestionControl.BLOCK,
                priority=zenoh.Priority.REAL_TIME,
                express=False,
            )
            self._publishers[body] = publisher  # type: ignore[index]
        return publisher

    def publish(self, pose: MocapPose) -> None:
        self.publish_payload(pose.body, encode_pose(pose))

    def publish_payload(self, body: str, payload: bytes) -> None:
        """Publish already encoded bytes on the body's key (any bytes: also for tests)."""
        self._publisher(body).put(payload)
        self.published_count += 1

    def publish_frame(self, records: list[bytes]) -> None:
        """Publish encoded pose records as one frame sample on ``<prefix>/_frame/<source>``."""
        self._publisher(None).put(encode_frame(records))
        self.published_count += len(records)

    def all_matched(self) -> bool:
        """True once every declared key has at least one subscriber."""
        return bool(self._publishers) and all(_is_matching(p.matching_status) for p in self._publishers.values())

    def wait_for_subscribers(self, timeout_s: float, poll_s: float = 0.01) -> bool:
        """Block (wall clock) until :meth:`all_matched`, at most ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while not self.all_matched():
            if time.monotonic() >= deadline:
                return False
            time.sleep(poll_s)
        return True

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for publisher in self._publishers.values():
            try:
                publisher.undeclare()
            except Exception as error:  # noqa: BLE001 - the session already closed: zenoh raises ZError or RuntimeError
                log.debug("undeclare publisher: %s", error)
        self._publishers.clear()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


class PoseSubscriber:
    """Calls ``on_payload(key, payload)`` for every sample under ``<prefix>/**``.

    The callback runs on a Zenoh thread: keep it short and hand data over
    (the mocap hub's ``on_payload`` does). Exceptions raised by the callback
    are logged and counted, never propagated into Zenoh.
    """

    def __init__(self, session: zenoh.Session, on_payload: PayloadCallback, prefix: str = DEFAULT_PREFIX) -> None:
        self._put_kind = import_zenoh().SampleKind.PUT
        self._on_payload = on_payload
        self._prefix = validate_prefix(prefix)
        self.callback_errors = 0
        self.deletes_ignored = 0
        self._subscriber: zenoh.Subscriber[None] | None = session.declare_subscriber(subscription_key(self._prefix), self._on_sample)

    @property
    def prefix(self) -> str:
        return self._prefix

    def _on_sample(self, sample: Any) -> None:
        if sample.kind != self._put_kind:
            self.deletes_ignored += 1
            return
        try:
            self._on_payload(str(sample.key_expr), sample.payload.to_bytes())
        except Exception:
            self.callback_errors += 1
            log.exception("mocap subscriber callback failed")

    def close(self) -> None:
        if self._subscriber is None:
            return
        try:
            self._subscriber.undeclare()
        except Exception as error:  # noqa: BLE001 - the session already closed: zenoh raises ZError or RuntimeError
            log.debug("undeclare subscriber: %s", error)
        self._subscriber = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
