"""The GCS's console publisher, its access control and its settings; ``flysafe ui``'s refusals of bad input."""

from __future__ import annotations

import json
import socket
import threading

import numpy as np
import pytest
from pydantic import ValidationError

from drivers.events import Event
from drivers.state import VehicleState
from gcs.cli import main
from gcs.config.loader import load_mission
from gcs.config.models import ConsoleConfig, ConsoleOperatorsConfig
from gcs.config.public import public_record
from gcs.remote.access import console_access_control
from gcs.remote.keys import ConsoleKeyError, ConsoleKeys, mission_chunk
from gcs.remote.publisher import ConsolePublisher
from gcs.remote.server import DEFAULT_CONSOLE_ENDPOINT, console_settings
from mocap.transport import ZenohFields, ZenohSettings, open_session
from sim.ports import bound_port, bound_socket
from tests.remote.conftest import EXAMPLE

DEADLINE_S = 30.0


class Samples:
    """Every sample under a key expression on a session, by key."""

    def __init__(self, session, key_expr: str) -> None:
        self.by_key: dict[str, list[bytes]] = {}
        self._changed = threading.Condition()
        self._subscriber = session.declare_subscriber(key_expr, self._on)

    def _on(self, sample) -> None:
        with self._changed:
            self.by_key.setdefault(str(sample.key_expr), []).append(sample.payload.to_bytes())
            self._changed.notify_all()

    def wait_for(self, *keys: str, timeout_s: float) -> bool:
        """Wait until a sample of every one of ``keys`` has arrived (they come on separate puts)."""
        with self._changed:
            return self._changed.wait_for(lambda: all(key in self.by_key for key in keys), timeout_s)


@pytest.fixture
def session():
    opened = open_session(ZenohSettings(listen=()))  # alone: puts reach the same session's subscribers
    yield opened
    opened.close()


def test_states_are_coalesced_and_events_beyond_the_limit_drop_the_oldest_counted(session):
    keys = ConsoleKeys.of("unit test")
    samples = Samples(session, f"{keys.root}/**")
    publisher = ConsolePublisher(session, keys, rate_hz=10.0, event_limit=3, full_every_s=3600.0, now_s=lambda: 7.0)
    publisher.flush()  # the first flush is a full one (nothing to send yet)
    for step in range(5):
        publisher.on_state(VehicleState("cf1", float(step), position_m=np.array([step, 0.0, 1.0])))
    for number in range(5):
        publisher.on_event(Event(float(number), None, f"event {number}"))
    publisher.flush()
    assert samples.wait_for(keys.states, keys.events, timeout_s=DEADLINE_S)
    states = json.loads(samples.by_key[keys.states][-1])
    assert states["time_s"] == 7.0 and [row[1] for row in states["states"]] == [4.0]  # only the latest of cf1
    (events,) = (json.loads(payload) for payload in samples.by_key[keys.events])
    assert [event["reason"] for event in events] == ["event 2", "event 3", "event 4"]
    stats = publisher.stats()
    assert (stats.events_dropped, stats.events_sent, stats.states_sent, stats.put_errors) == (2, 3, 1, 0)
    publisher.close()


def test_the_access_control_lets_anyone_watch_and_only_operators_command():
    keys = ConsoleKeys.of("m")
    acl = console_access_control(keys, usernames=["op"], cert_common_names=["operator"])
    assert acl["default_permission"] == "deny"
    rules = {rule["id"]: rule for rule in acl["rules"]}
    assert rules["command"] == {
        "id": "command",
        "permission": "allow",
        "flows": ["ingress"],
        "messages": ["query"],
        "key_exprs": [keys.command],
    }
    policies = {tuple(policy["subjects"]): policy["rules"] for policy in acl["policies"]}
    assert policies[("operator-users", "operator-certs")] == ["command"]
    assert "command" not in policies[("anyone",)]
    read_only = console_access_control(keys)
    assert {subject["id"] for subject in read_only["subjects"]} == {"anyone"}  # commands reach the GCS, which refuses them


def test_console_settings_listen_on_the_console_endpoint_and_carry_the_access_control():
    keys = ConsoleKeys.of("m")
    settings = console_settings(ConsoleConfig(publish=True), keys)
    assert settings.listen == (DEFAULT_CONSOLE_ENDPOINT,) and settings.connect == ()
    assert settings.json5_entries()["access_control"]["enabled"] is True
    assert console_settings(ConsoleConfig(zenoh=ZenohFields(listen=("tcp/127.0.0.1:0",))), keys).listen == ("tcp/127.0.0.1:0",)


def test_operators_need_authentication_and_the_config_names_the_key(tmp_path):
    with pytest.raises(ValidationError, match=r"console.operators.usernames: needs console.zenoh.credentials_file"):
        ConsoleConfig(operators=ConsoleOperatorsConfig(usernames=["op"]))
    with pytest.raises(ValidationError, match=r"console.operators.cert_common_names: needs console.zenoh.tls_mutual"):
        ConsoleConfig(operators=ConsoleOperatorsConfig(cert_common_names=["operator"]))
    with pytest.raises(ValidationError, match=r"console.zenoh.access_control_file: the console builds its access control"):
        ConsoleConfig(zenoh=ZenohFields(access_control_file="acl.json5"))


def test_keys_and_the_public_config():
    assert mission_chunk("sim search/2*") == "sim_search_2_"
    keys = ConsoleKeys.of("sim-search", "lab/consoles")
    assert (keys.states, keys.command, keys.discovery) == (
        "lab/consoles/sim-search/states",
        "lab/consoles/sim-search/command",
        "lab/consoles/*/info",
    )
    with pytest.raises(ConsoleKeyError, match=r"console.prefix"):
        ConsoleKeys.of("m", "lab/**")
    config = load_mission(EXAMPLE)
    secret = config.model_copy(update={"mocap": config.mocap.model_copy(update={"zenoh": ZenohFields(user="gcs", password="s3cret")})})
    record = public_record(secret)
    assert record["mocap"]["zenoh"]["user"] == "gcs" and record["mocap"]["zenoh"]["password"] is None
    assert "s3cret" not in json.dumps(record)


def test_ui_refuses_bad_input_before_connecting(capsys):
    assert main(["ui", "--send", "land"]) == 2
    assert "land: needs a vehicle id" in capsys.readouterr().err
    assert main(["ui", "--send", "set_goal", "--goal", "2"]) == 2
    assert "set_goal: needs --goal N" in capsys.readouterr().err
    assert main(["ui", "--send", "set_goal", "--goal", "2", "--position", "1,2"]) == 2
    assert "--position: three finite numbers of metres as X,Y,Z, got '1,2'" in capsys.readouterr().err
    assert main(["ui", "--send", "set_goal", "--goal", "0", "--position", "1,2,1"]) == 2
    assert "--goal: goals count from 1, got 0" in capsys.readouterr().err
    assert main(["ui", "--send", "land_all", "--goal", "1"]) == 2
    assert "land_all: takes no --goal or --position" in capsys.readouterr().err
    assert main(["ui", "--connect", "nowhere"]) == 2
    assert "is not a Zenoh endpoint" in capsys.readouterr().err
    assert main(["ui", "--nice", "-5"]) == 2
    assert "--nice: a console only lowers its priority (0 or more), got -5" in capsys.readouterr().err


def test_ui_says_when_no_gcs_would_have_it(capsys):
    with bound_socket(socket.SOCK_STREAM) as closed:  # bound, never listening: every connection is refused
        endpoint = f"tcp/127.0.0.1:{bound_port(closed)}"
        assert main(["ui", "--connect", endpoint, "--timeout-s", "0.3", "--send", "land_all"]) == 2
    assert "no session with a GCS within 0.3 s: nothing listens at the endpoint, or it refused" in capsys.readouterr().err
