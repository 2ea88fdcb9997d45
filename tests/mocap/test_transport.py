"""Zenoh settings and in-process publish/subscribe over loopback."""

from __future__ import annotations

import json
import socket
import threading
import time

import pytest

from mocap.errors import ListenError, SettingsError, TransportError
from mocap.schema import MocapPose, decode_pose
from mocap.transport import (
    CONNECT_RETRY,
    DEFAULT_ENDPOINT,
    ENDPOINT_ENV,
    PosePublisher,
    PoseSubscriber,
    Role,
    ZenohSettings,
    default_endpoint,
    listening_endpoints,
    open_session,
    role_endpoints,
)
from sim.ports import bound_port, bound_socket

pytestmark = pytest.mark.wall_clock  # real time: tests/conftest.py starts these files first


def test_defaults_stay_on_loopback_with_scouting_off():
    entries = ZenohSettings().json5_entries()
    assert entries["mode"] == "peer"
    assert entries["listen/endpoints"] == ["tcp/127.0.0.1:0"]
    assert entries["connect/endpoints"] == []
    assert entries["scouting/multicast/enabled"] is False
    assert entries["adminspace/enabled"] is False


def test_tls_auth_router_and_client_mode_map_to_zenoh_keys(tmp_path):
    files = {}
    for name in ("ca.pem", "cert.pem", "key.pem"):
        files[name] = tmp_path / name
        files[name].write_text("-----BEGIN-----\n")
    settings = ZenohSettings(
        mode="client",
        router="tls/127.0.0.1:7447",
        tls_root_ca=str(files["ca.pem"]),
        tls_cert=str(files["cert.pem"]),
        tls_key=str(files["key.pem"]),
        tls_mutual=True,
        user="gcs",
        password="secret",
    )
    entries = settings.json5_entries()
    assert entries["mode"] == "client"
    assert entries["connect/endpoints"] == ["tls/127.0.0.1:7447"]
    assert entries["listen/endpoints"] == []
    tls = "transport/link/tls/"
    assert entries[tls + "root_ca_certificate"] == str(files["ca.pem"])
    assert entries[tls + "connect_certificate"] == entries[tls + "listen_certificate"] == str(files["cert.pem"])
    assert entries[tls + "connect_private_key"] == entries[tls + "listen_private_key"] == str(files["key.pem"])
    assert entries[tls + "enable_mtls"] is True
    assert entries["transport/auth/usrpwd/user"] == "gcs"
    assert entries["transport/auth/usrpwd/password"] == "secret"
    assert "secret" not in repr(settings)
    config = settings.to_zenoh_config()
    assert json.loads(config.get_json("mode")) == "client"
    assert json.loads(config.get_json("transport/auth/usrpwd/user")) == "gcs"
    assert json.loads(config.get_json("scouting/multicast/enabled")) is False


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"mode": "router"}, "mode"),
        ({"listen": ("127.0.0.1:7447",)}, "listen"),
        ({"connect": ("tcp/",)}, "connect"),
        ({"router": "nowhere"}, "router"),
        ({"mode": "client"}, "client mode needs"),
        ({"tls_cert": "/x.pem"}, "tls_cert/tls_key"),
        ({"tls_root_ca": "/no/such/ca.pem"}, "tls_root_ca: file not found"),
        ({"tls_mutual": True}, "tls_mutual"),
        ({"user": "gcs"}, "user/password"),
    ],
)
def test_bad_settings_name_the_field(kwargs, message):
    with pytest.raises(SettingsError, match=message):
        ZenohSettings(**kwargs)


def test_publisher_to_subscriber_between_two_sessions_on_loopback():
    received: list[tuple[str, bytes]] = []
    arrived = threading.Event()

    def on_payload(key: str, payload: bytes) -> None:
        received.append((key, payload))
        if len(received) >= 3:
            arrived.set()

    listener = open_session(ZenohSettings(adminspace=True))
    try:
        endpoints = listening_endpoints(listener)
        assert endpoints and all(e.startswith("tcp/127.0.0.1:") for e in endpoints)
        subscriber = PoseSubscriber(listener, on_payload, prefix="test/mocap")
        talker = open_session(ZenohSettings(listen=(), connect=tuple(endpoints)))
        try:
            with PosePublisher(talker, prefix="test/mocap") as publisher:
                publisher.declare(["cf1", "cf2"])
                assert publisher.wait_for_subscribers(30.0)
                publisher.publish(MocapPose("cf1", time.time_ns(), (1.0, 2.0, 3.0)))
                publisher.publish(MocapPose("cf2", time.time_ns(), (4.0, 5.0, 6.0), quality=0.5))
                publisher.publish_payload("cf1", b"not a pose")
                assert publisher.published_count == 3
                assert arrived.wait(30.0)
        finally:
            talker.close()
        subscriber.close()
        subscriber.close()  # idempotent
    finally:
        listener.close()
    keys = [key for key, _ in received]
    assert keys == ["test/mocap/cf1", "test/mocap/cf2", "test/mocap/cf1"]
    assert decode_pose(received[1][1]).position_m == (4.0, 5.0, 6.0)
    assert received[2][1] == b"not a pose"


def test_subscriber_survives_a_failing_callback():
    session = open_session(ZenohSettings())
    try:
        calls = threading.Event()

        def explode(key: str, payload: bytes) -> None:
            calls.set()
            raise RuntimeError("boom")

        subscriber = PoseSubscriber(session, explode)
        session.put("flysafe/mocap/cf1", b"x")  # same session: delivered locally
        assert calls.wait(30.0)
        deadline = time.monotonic() + 30.0
        while subscriber.callback_errors == 0 and time.monotonic() < deadline:
            time.sleep(0.005)
        assert subscriber.callback_errors == 1
        subscriber.close()
    finally:
        session.close()


EPHEMERAL_ENDPOINT = "tcp/127.0.0.1:0"
"""A listener on it gets a port from the system and keeps it (ask :func:`listening_endpoints` which)."""


def _free_endpoint() -> str:
    """A port free a moment ago: only for a listener that must come *after* a peer dialling it."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{probe.getsockname()[1]}"


def test_roles_meet_at_the_mocap_endpoint_unless_endpoints_are_given(monkeypatch):
    monkeypatch.delenv(ENDPOINT_ENV, raising=False)
    assert default_endpoint() == DEFAULT_ENDPOINT == "tcp/127.0.0.1:7447"
    assert role_endpoints(Role.PUBLISHER) == ((DEFAULT_ENDPOINT,), ())
    assert role_endpoints(Role.SUBSCRIBER) == ((), (DEFAULT_ENDPOINT,))
    assert role_endpoints(Role.PUBLISHER, connect=["tcp/10.0.0.5:7447"]) == ((), ("tcp/10.0.0.5:7447",))
    assert role_endpoints(Role.SUBSCRIBER, listen=["tcp/127.0.0.1:0"]) == (("tcp/127.0.0.1:0",), ())
    assert role_endpoints(Role.SUBSCRIBER, router="tcp/127.0.0.1:7448") == ((), ())
    monkeypatch.setenv(ENDPOINT_ENV, "tcp/127.0.0.1:17447")
    assert role_endpoints(Role.SUBSCRIBER) == ((), ("tcp/127.0.0.1:17447",))
    monkeypatch.setenv(ENDPOINT_ENV, "localhost")
    with pytest.raises(SettingsError, match=ENDPOINT_ENV):
        default_endpoint()


def test_a_peer_keeps_retrying_its_connect_endpoints_and_a_client_does_not():
    entries = ZenohSettings(listen=(), connect=(DEFAULT_ENDPOINT,)).json5_entries()
    assert entries["connect/timeout_ms"] == -1 and entries["connect/exit_on_failure"] is False
    assert entries["connect/retry"] == CONNECT_RETRY
    config = ZenohSettings(listen=(), connect=(DEFAULT_ENDPOINT,)).to_zenoh_config()
    assert json.loads(config.get_json("connect/retry"))["period_max_ms"] == CONNECT_RETRY["period_max_ms"]
    assert "connect/retry" not in ZenohSettings(mode="client", connect=(DEFAULT_ENDPOINT,)).json5_entries()


def test_a_subscriber_started_first_receives_once_the_publisher_appears():
    endpoint = _free_endpoint()
    arrived = threading.Event()
    reader = open_session(ZenohSettings(listen=(), connect=(endpoint,)))  # nothing listens there yet
    try:
        subscriber = PoseSubscriber(reader, lambda key, payload: arrived.set(), prefix="test/late")
        writer = open_session(ZenohSettings(listen=(endpoint,)))
        try:
            with PosePublisher(writer, prefix="test/late") as publisher:
                publisher.declare(["cf1"])
                assert publisher.wait_for_subscribers(30.0)
                publisher.publish(MocapPose("cf1", time.time_ns(), (1.0, 2.0, 3.0)))
                assert arrived.wait(30.0)
        finally:
            writer.close()
        subscriber.close()
    finally:
        reader.close()


def test_a_taken_listen_port_is_an_error_naming_the_endpoint():
    first = open_session(ZenohSettings(listen=(EPHEMERAL_ENDPOINT,), adminspace=True))
    try:
        (endpoint,) = listening_endpoints(first)
        with pytest.raises(ListenError) as caught:
            open_session(ZenohSettings(listen=(endpoint,)))
    finally:
        first.close()
    assert caught.value.endpoint == endpoint
    assert (
        str(caught.value)
        == f"cannot listen on {endpoint}: the port is already in use (is another bridge or mocap process listening there?)"
    )


def test_a_client_with_nothing_to_reach_fails_at_once_saying_so():
    with bound_socket(socket.SOCK_STREAM) as closed_port:  # bound, never listening: connections are refused
        endpoint = f"tcp/127.0.0.1:{bound_port(closed_port)}"
        with pytest.raises(TransportError, match=r"client mode: nothing answers at tcp/127\.0\.0\.1:"):
            open_session(ZenohSettings(mode="client", connect=(endpoint,)))


def test_credentials_belong_to_the_listening_side(tmp_path):
    users = tmp_path / "users.txt"
    users.write_text("gcs:secret\n")
    settings = ZenohSettings(listen=(DEFAULT_ENDPOINT,), credentials_file=str(users))
    assert settings.json5_entries()["transport/auth/usrpwd/dictionary_file"] == str(users)
    with pytest.raises(SettingsError, match="needs credentials_file"):
        ZenohSettings(listen=(DEFAULT_ENDPOINT,), user="gcs", password="secret")
    with pytest.raises(SettingsError, match="only a peer that listens"):
        ZenohSettings(listen=(), connect=(DEFAULT_ENDPOINT,), credentials_file=str(users))
    with pytest.raises(SettingsError, match="credentials_file: file not found"):
        ZenohSettings(credentials_file=str(tmp_path / "missing.txt"))
    ZenohSettings(listen=(), connect=(DEFAULT_ENDPOINT,), user="gcs", password="secret")  # a connecting side only presents them


@pytest.mark.parametrize("password, delivered", [("secret", True), ("wrong", False)])
def test_user_password_authentication_over_loopback(tmp_path, password, delivered):
    users = tmp_path / "users.txt"
    users.write_text("gcs:secret\n")
    arrived = threading.Event()
    writer = open_session(ZenohSettings(listen=(EPHEMERAL_ENDPOINT,), credentials_file=str(users), adminspace=True))
    try:
        (endpoint,) = listening_endpoints(writer)
        reader = open_session(ZenohSettings(listen=(), connect=(endpoint,), user="gcs", password=password))
        try:
            PoseSubscriber(reader, lambda key, payload: arrived.set(), prefix="test/auth")
            with PosePublisher(writer, prefix="test/auth") as publisher:
                publisher.declare(["cf1"])
                matched = publisher.wait_for_subscribers(30.0 if delivered else 2.0)
                publisher.publish(MocapPose("cf1", time.time_ns(), (1.0, 2.0, 3.0)))
                assert matched is delivered
                assert arrived.wait(30.0 if delivered else 0.5) is delivered
        finally:
            reader.close()
    finally:
        writer.close()


def test_a_publisher_without_subscribers_is_not_matched():
    session = open_session(ZenohSettings(listen=()))
    try:
        with PosePublisher(session, prefix="test/alone") as publisher:
            publisher.declare(["cf1"])
            assert not publisher.all_matched()
            assert publisher.wait_for_subscribers(0.05) is False
            subscriber = PoseSubscriber(session, lambda key, payload: None, prefix="test/alone")
            assert publisher.wait_for_subscribers(30.0)
            subscriber.close()
    finally:
        session.close()
