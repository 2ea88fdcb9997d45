"""Authentication that works, across processes on 127.0.0.1: user/password and mutual TLS.

The listening side checks who connects (a credentials file, or a CA and
mutual TLS); a peer that cannot prove who it is receives nothing and can
publish nothing; one that can gets every sample. The bridge runs as its own
process; the GCS's hub (a :class:`MocapLink`) is the other side.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from mocap.errors import SettingsError
from mocap.hub import MocapHub
from mocap.service import MocapLink
from mocap.transport import ZenohSettings
from sim.kernel.clock import WallClock
from tests.mocap.conftest import read_endpoints_line, spawn_module, spawn_script, wait_process, wait_until
from tests.tls_certs import LabCerts, make_lab_certs

pytestmark = pytest.mark.wall_clock  # real time: tests/conftest.py starts these files first

PEER = Path(__file__).resolve().parents[1] / "remote" / "zenoh_peer.py"
FRAMES = 20


@pytest.fixture(scope="module")
def certs(tmp_path_factory) -> LabCerts:
    return make_lab_certs(tmp_path_factory.mktemp("certs"))


@pytest.fixture
def users(tmp_path) -> Path:
    path = tmp_path / "users.txt"
    path.write_text("op:s3cret\nviewer:look\n")
    return path


def listener_options(kind: str, users: Path, certs: LabCerts) -> list[str]:
    """Options of a process that listens and checks who connects."""
    if kind == "usrpwd":
        return ["--listen", "tcp/127.0.0.1:0", "--credentials-file", str(users)]
    gcs = certs["gcs"]
    return ["--listen", "tls/127.0.0.1:0", "--tls-root-ca", certs.ca, "--tls-cert", gcs.cert, "--tls-key", gcs.key, "--tls-mutual"]


def listener_fields(kind: str, users: Path, certs: LabCerts) -> dict[str, Any]:
    if kind == "usrpwd":
        return {"listen": ("tcp/127.0.0.1:0",), "credentials_file": str(users)}
    gcs = certs["gcs"]
    return {"listen": ("tls/127.0.0.1:0",), "tls_root_ca": certs.ca, "tls_cert": gcs.cert, "tls_key": gcs.key, "tls_mutual": True}


def peer_fields(kind: str, who: str, certs: LabCerts) -> dict[str, Any]:
    """How a connecting peer presents itself: ``good``, ``wrong`` (bad password / foreign CA) or ``none``."""
    if kind == "usrpwd":
        return {"good": {"user": "op", "password": "s3cret"}, "wrong": {"user": "op", "password": "guess"}, "none": {}}[who]
    if who == "none":
        return {"tls_root_ca": certs.ca}  # trusts the GCS, shows no certificate
    identity = certs["operator"] if who == "good" else certs.impostor
    return {"tls_root_ca": certs.ca, "tls_cert": identity.cert, "tls_key": identity.key, "tls_mutual": True}


def peer_options(fields: dict[str, Any]) -> list[str]:
    names = {"user": "--user", "password": "--password", "tls_root_ca": "--tls-root-ca", "tls_cert": "--tls-cert", "tls_key": "--tls-key"}
    options = [item for name, value in fields.items() if name in names for item in (names[name], str(value))]
    return options + (["--tls-mutual"] if fields.get("tls_mutual") else [])


@pytest.mark.parametrize("kind", ["usrpwd", "mtls"])
async def test_a_bridge_serves_every_pose_to_an_authenticated_hub_and_none_to_others(kind, users, certs, stop_children):
    bridge = spawn_module(
        "mocap.bridge", "--system", "mock", "--bodies", "cf1", "--rate-hz", "50", "--frames", str(FRAMES),
        "--wait-subscribers-s", "20", "--print-endpoints", *listener_options(kind, users, certs),
    )  # fmt: skip
    stop_children.append(bridge)
    (endpoint,) = read_endpoints_line(bridge)
    assert endpoint.startswith("tcp/127.0.0.1:" if kind == "usrpwd" else "tls/127.0.0.1:")
    hubs = {who: MocapHub(WallClock(), bodies={"cf1": "cf1"}) for who in ("wrong", "none", "good")}
    links = [MocapLink(hub, ZenohSettings(listen=(), connect=(endpoint,), **peer_fields(kind, who, certs))) for who, hub in hubs.items()]
    try:
        for link in links:  # the refused ones first: the bridge publishes once the good one has subscribed
            await link.open_async()
        returncode, _, stderr = await wait_process(bridge)
        assert returncode == 0, stderr
        assert await wait_until(lambda: hubs["good"].stats().accepted == FRAMES, timeout_s=10.0)
    finally:
        for link in links:
            link.close()
    assert hubs["good"].stats().received == FRAMES
    assert hubs["wrong"].stats().received == 0
    assert hubs["none"].stats().received == 0


@pytest.mark.parametrize("kind", ["usrpwd", "mtls"])
async def test_a_peer_that_cannot_authenticate_publishes_nothing_into_a_listening_hub(kind, users, certs, stop_children):
    hub = MocapHub(WallClock())
    async with MocapLink(hub, ZenohSettings(adminspace=True, **listener_fields(kind, users, certs))) as link:
        (endpoint,) = link.endpoints()
        peers = {who: publisher(endpoint, kind, who, certs) for who in ("wrong", "none", "good")}
        stop_children.extend(peers.values())
        matched = {}
        for who, peer in peers.items():  # all three at once
            returncode, stdout, stderr = await wait_process(peer)
            assert returncode == 0, stderr
            matched[who] = json.loads(stdout.splitlines()[-1])["matched"]
        assert await wait_until(lambda: hub.stats().received == 10, timeout_s=10.0)
    assert matched == {"wrong": False, "none": False, "good": True}  # the refused ones never saw the hub's subscriber
    assert hub.stats().received == 10  # every sample of the authenticated peer, none of the others (refused as poses: not 76 bytes)


def publisher(endpoint: str, kind: str, who: str, certs: LabCerts):
    """A peer process that publishes 10 samples on a pose key (waiting 20 s for a subscriber if it should find one, else 1.5 s)."""
    wait_s = "20" if who == "good" else "1.5"
    options = peer_options(peer_fields(kind, who, certs))
    return spawn_script(PEER, "publish", "flysafe/mocap/cf1", "--count", "10", "--wait-s", wait_s, "--connect", endpoint, *options)


def test_credentials_and_access_control_files_are_checked_before_anything_opens(tmp_path):
    bad = tmp_path / "users.txt"
    bad.write_text("op s3cret\n")
    with pytest.raises(SettingsError, match=r"credentials_file: .*users.txt line 1: expected user:password"):
        ZenohSettings(credentials_file=str(bad))
    empty = tmp_path / "empty.txt"
    empty.write_text("\n")
    with pytest.raises(SettingsError, match="holds no user:password line"):
        ZenohSettings(credentials_file=str(empty))
    locked = tmp_path / "locked.txt"
    locked.write_text("op:s3cret\n")
    locked.chmod(0)
    try:
        if not locked.stat().st_mode & 0o444 and not _can_read(locked):
            with pytest.raises(SettingsError, match="credentials_file: file not readable"):
                ZenohSettings(credentials_file=str(locked))
    finally:
        locked.chmod(0o600)
    with pytest.raises(SettingsError, match="access_control_file: file not found"):
        ZenohSettings(access_control_file=str(tmp_path / "acl.json5"))
    with pytest.raises(SettingsError, match="tls_cert: file not found"):
        ZenohSettings(tls_cert=str(tmp_path / "c.pem"), tls_key=str(tmp_path / "k.pem"))


def _can_read(path: Path) -> bool:
    try:
        path.read_bytes()
    except PermissionError:
        return False
    return True


MOCAP_ACCESS = """{
  // the hub takes poses only from the bridge's identity; anyone who got in may see that it subscribes
  enabled: true,
  default_permission: "deny",
  rules: [
    {id: "poses-in", permission: "allow", flows: ["ingress"], messages: ["put"], key_exprs: ["flysafe/mocap/**"]},
    {id: "subscribe-out", permission: "allow", flows: ["egress"], messages: ["declare_subscriber"], key_exprs: ["flysafe/mocap/**"]},
  ],
  subjects: [{id: "bridge", usernames: ["bridge"]}, {id: "anyone"}],
  policies: [
    {rules: ["poses-in"], subjects: ["bridge"]},
    {rules: ["subscribe-out"], subjects: ["anyone"]},
  ],
}
"""


async def test_access_control_lets_only_the_bridge_identity_publish_poses_into_the_hub(tmp_path, stop_children):
    users = tmp_path / "users.txt"
    users.write_text("bridge:b1\nviewer:look\n")
    access = tmp_path / "mocap-access.json5"
    access.write_text(MOCAP_ACCESS)
    hub = MocapHub(WallClock())
    settings = ZenohSettings(listen=("tcp/127.0.0.1:0",), credentials_file=str(users), access_control_file=str(access), adminspace=True)
    async with MocapLink(hub, settings) as link:
        (endpoint,) = link.endpoints()
        peers = {
            user: spawn_script(
                PEER,
                "publish",
                "flysafe/mocap/cf1",
                "--count",
                "10",
                "--wait-s",
                "20",
                "--connect",
                endpoint,
                "--user",
                user,
                "--password",
                password,
            )
            for user, password in (("viewer", "look"), ("bridge", "b1"))
        }
        stop_children.extend(peers.values())
        matched = {}
        for user, peer in peers.items():
            returncode, stdout, stderr = await wait_process(peer)
            assert returncode == 0, stderr
            matched[user] = json.loads(stdout.splitlines()[-1])["matched"]
        assert await wait_until(lambda: hub.stats().received == 10, timeout_s=10.0)
    assert matched == {"viewer": True, "bridge": True}  # both got in and saw the hub subscribe
    assert hub.stats().received == 10  # only the bridge's samples passed the access control
