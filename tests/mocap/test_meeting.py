"""Where a simulated mocap process meets the GCS (no network)."""

from __future__ import annotations

import pytest

from mocap.errors import SettingsError
from mocap.meeting import MeetingPoint, check_spawnable, is_loopback_endpoint, simulated_mocap_meeting_point
from mocap.transport import DEFAULT_ENDPOINT, ZenohSettings


def test_loopback_endpoints_are_tcp_on_127_0_0_1_or_localhost():
    assert is_loopback_endpoint("tcp/127.0.0.1:7447") and is_loopback_endpoint("tcp/localhost:7447")
    assert not is_loopback_endpoint("tcp/127.0.0.1:0") and is_loopback_endpoint("tcp/127.0.0.1:0", fixed_port=False)
    assert not any(map(is_loopback_endpoint, ["tcp/10.0.0.2:7447", "udp/127.0.0.1:7447", "tcp/127.0.0.2:7447", "tcp/127.0.0.1"]))


def test_it_listens_where_the_gcs_connects_else_connects_where_the_gcs_listens():
    gcs = ZenohSettings(listen=(), connect=(DEFAULT_ENDPOINT, "tcp/10.0.0.2:7447"))
    assert simulated_mocap_meeting_point(gcs) == MeetingPoint(listen=(DEFAULT_ENDPOINT,))
    listening = ZenohSettings(listen=("tcp/127.0.0.1:0",))
    with pytest.raises(SettingsError, match=r"^listen: .*tcp/127\.0\.0\.1:PORT endpoint"):
        simulated_mocap_meeting_point(listening)  # the port is not known yet
    assert simulated_mocap_meeting_point(listening, port_known=True).connect == ("tcp/127.0.0.1:0",)
    assert simulated_mocap_meeting_point(listening, ["tcp/127.0.0.1:40001"]).arguments() == ["--connect", "tcp/127.0.0.1:40001"]
    with pytest.raises(SettingsError, match=r"got listen=\[\], connect=\['tcp/10\.0\.0\.2:7447'\]"):
        simulated_mocap_meeting_point(ZenohSettings(listen=(), connect=("tcp/10.0.0.2:7447",)))


def test_a_spawned_process_carries_no_credentials_or_certificates(tmp_path):
    check_spawnable(ZenohSettings(listen=(), connect=(DEFAULT_ENDPOINT,)))
    with pytest.raises(SettingsError, match=r"^user: .*spawn: false.*flysafe mocap sim"):
        check_spawnable(ZenohSettings(listen=(), connect=(DEFAULT_ENDPOINT,), user="gcs", password="secret"))
    ca = tmp_path / "ca.pem"
    ca.write_text("-----BEGIN-----\n")
    with pytest.raises(SettingsError, match=r"^tls_root_ca: "):
        check_spawnable(ZenohSettings(listen=(), connect=("tls/127.0.0.1:7447",), tls_root_ca=str(ca)))
