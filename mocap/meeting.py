"""Where a simulated mocap process meets the GCS of a simulated mission.

It takes a bridge's place: when the GCS connects to loopback endpoints (by
default the mocap endpoint ``tcp/127.0.0.1:7447``), it listens there, so
``flysafe mocap echo`` finds it too. Otherwise, when the GCS listens as a
peer on loopback, it connects there.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

from mocap.errors import SettingsError
from mocap.transport import ZenohSettings

_LOOPBACK_RE = re.compile(r"tcp/(?:127\.0\.0\.1|localhost):(\d{1,5})")


def is_loopback_endpoint(endpoint: str, *, fixed_port: bool = True) -> bool:
    """True for ``tcp/127.0.0.1:PORT`` or ``tcp/localhost:PORT`` (with ``fixed_port``: not port 0)."""
    found = _LOOPBACK_RE.fullmatch(endpoint)
    return found is not None and (not fixed_port or int(found.group(1)) != 0)


@dataclass(frozen=True)
class MeetingPoint:
    """The simulated mocap process listens on ``listen``, or connects to ``connect``."""

    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()

    def arguments(self) -> list[str]:
        """``--listen E`` / ``--connect E`` options of ``python -m mocap.simulated``."""
        options: list[str] = []
        for endpoint in self.listen:
            options += ["--listen", endpoint]
        for endpoint in self.connect:
            options += ["--connect", endpoint]
        return options


def simulated_mocap_meeting_point(gcs: ZenohSettings, gcs_listening: Sequence[str] = (), *, port_known: bool = False) -> MeetingPoint:
    """Where the simulated mocap system of a GCS with settings ``gcs`` goes.

    ``gcs_listening``: the endpoints the GCS actually bound (port 0
    resolved); without them only fixed loopback ports of ``gcs.listen``
    count, unless ``port_known`` (the caller will learn the bound port, as a
    mission spawning the process does). Raises SettingsError (field
    ``listen``) when there is no loopback endpoint to meet at.
    """
    listen = tuple(endpoint for endpoint in gcs.connect if is_loopback_endpoint(endpoint))
    if listen:
        return MeetingPoint(listen=listen)
    if gcs.mode == "peer":
        bound = tuple(gcs_listening) or tuple(e for e in gcs.listen if is_loopback_endpoint(e, fixed_port=not port_known))
        connect = tuple(endpoint for endpoint in bound if is_loopback_endpoint(endpoint, fixed_port=not port_known))
        if connect:
            return MeetingPoint(connect=connect)
    raise SettingsError(
        "listen: the simulated mocap system needs a tcp/127.0.0.1:PORT endpoint: one mocap.zenoh.connect lists "
        "(it listens there, as a bridge would; the default is tcp/127.0.0.1:7447) or one the GCS listens on as a peer "
        f"(it connects there); got listen={list(gcs.listen)}, connect={list(gcs.connect)}"
    )


def check_spawnable(gcs: ZenohSettings) -> None:
    """Raise SettingsError when a spawned simulated mocap process could not join a GCS with settings ``gcs``.

    The process is started on plain loopback TCP with no credentials or
    certificates, so a GCS that needs them has to run it by hand
    (``spawn: false`` and ``flysafe mocap sim MISSION``, which takes the
    mission's Zenoh settings).
    """
    needs = [name for name in ("user", "tls_cert", "tls_root_ca") if getattr(gcs, name) is not None]
    if needs:
        raise SettingsError(
            f"{needs[0]}: mocap.simulate.spawn starts the simulated mocap system without credentials or TLS; "
            "set mocap.simulate.spawn: false and run `flysafe mocap sim MISSION`, which takes the mission's Zenoh settings"
        )
