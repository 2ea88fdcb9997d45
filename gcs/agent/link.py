"""The agents' Zenoh link: one session, publishers and a subscriber that hands payloads over (keys: :mod:`gcs.agent.keys`).

Used by both sides: the agent processes (:mod:`gcs.agent.process`) and the
GCS's fleet of agents (:mod:`gcs.agent.fleet`). The session comes from
:func:`mocap.transport.open_session` (the project's Zenoh settings and
errors); Zenoh calls the subscriber on its own thread, and the payload goes
straight to ``on_payload`` (which must only hand it over: a queue).
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable, Iterable
from typing import Any

from gcs.config.models import AgentZenohConfig
from mocap.cli_options import PASSWORD_ENV
from mocap.errors import SettingsError
from mocap.transport import ZenohSettings, connected_peers, open_session

log = logging.getLogger(__name__)

Handler = Callable[[str, bytes], None]
"""Called on a Zenoh thread with (key expression, payload)."""

NO_AUTH = AgentZenohConfig()


def link_scheme(auth: AgentZenohConfig) -> str:
    """The link of the loopback endpoints: ``tls`` when the agents' network uses TLS, else ``tcp``."""
    return "tls" if auth.tls else "tcp"


def agent_password(auth: AgentZenohConfig) -> str | None:
    """The password this session presents: the mission's, else ``$FLYSAFE_ZENOH_PASSWORD`` (None without a user).

    Raises :class:`SettingsError` naming the key when a user has no password anywhere.
    """
    if auth.user is None:
        return None
    password = auth.password if auth.password is not None else os.environ.get(PASSWORD_ENV) or None
    if password is None:
        raise SettingsError(
            f"algorithm.decentralised.zenoh.password: user {auth.user!r} has no password: set it there or in ${PASSWORD_ENV}"
        )
    return password


def peer_settings(listen: str | None, connect: Iterable[str], router: str | None, auth: AgentZenohConfig = NO_AUTH) -> ZenohSettings:
    """A peer on the loopback endpoints given, multicast scouting off; with ``router``, a client of that router alone.

    A Zenoh router routes for its clients; peers it expects to reach each other directly, which peers on
    several hosts without listening endpoints cannot. ``auth`` adds TLS and user/password
    (:func:`agent_password`); a client leaves the credentials file to the router. Raises
    :class:`SettingsError` naming the field (files are checked here, before anything opens).
    """
    fields: dict[str, Any] = {
        "tls_root_ca": auth.tls_root_ca,
        "tls_cert": auth.tls_cert,
        "tls_key": auth.tls_key,
        "tls_mutual": auth.tls_mutual,
        "user": auth.user,
        "password": agent_password(auth),
        "access_control_file": auth.access_control_file,
    }
    try:
        if router is not None:
            return ZenohSettings(mode="client", listen=(), router=router, **fields)
        return ZenohSettings(
            mode="peer", listen=(listen,) if listen else (), connect=tuple(connect), credentials_file=auth.credentials_file, **fields
        )
    except SettingsError as error:
        raise SettingsError(f"algorithm.decentralised.zenoh.{error}") from error


class AgentLink:
    """One Zenoh session with the publishers of ``publish_keys`` and subscribers on ``subscribe_keys``."""

    def __init__(self, settings: ZenohSettings, publish_keys: Iterable[str], subscribe_keys: Iterable[str], on_payload: Handler) -> None:
        self.settings = settings
        self._session: Any = open_session(settings)
        self._on_payload = on_payload
        self.callback_errors = 0
        self._publishers: dict[str, Any] = {key: self._session.declare_publisher(key, express=True) for key in publish_keys}
        self._subscribers: list[Any] = [self._session.declare_subscriber(key, self._on_sample) for key in subscribe_keys]
        self.bytes_sent = 0
        self.messages_sent = 0

    def _on_sample(self, sample: Any) -> None:
        try:
            self._on_payload(str(sample.key_expr), sample.payload.to_bytes())
        except Exception:
            self.callback_errors += 1
            log.exception("agent link callback failed")

    def put(self, key: str, payload: bytes) -> None:
        self._publishers[key].put(payload)
        self.bytes_sent += len(payload)
        self.messages_sent += 1

    def peers(self) -> int:
        return connected_peers(self._session)

    def close(self) -> None:
        for entity in [*self._subscribers, *self._publishers.values()]:
            try:
                entity.undeclare()
            except Exception as error:  # noqa: BLE001 - the session may be closing: zenoh raises ZError or RuntimeError
                log.debug("undeclare: %s", error)
        self._subscribers, self._publishers = [], {}
        try:
            self._session.close()
        except Exception as error:  # noqa: BLE001 - closing twice, or after the peer went
            log.debug("session close: %s", error)
