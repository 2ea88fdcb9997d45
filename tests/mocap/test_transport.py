"""Zenoh settings and in-process publish/subscribe over loopback."""

from __future__ import annotations

import json
import threading
import time

import pytest

from mocap.errors import SettingsError
from mocap.schema import MocapPose, decode_pose
from mocap.transport import (
    PosePublisher,
    PoseSubscriber,
    ZenohSettings,
    listening_endpoints,
    open_session,
)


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
