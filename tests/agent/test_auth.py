"""The agents' network with authentication, across processes on 127.0.0.1: mutual TLS and user/password.

An authenticated decentralised mission flies; a peer without the
credentials, or with wrong ones, hears nothing of it; an agent on a
companion computer with a foreign certificate is refused by the router and
says so, while one with the lab's certificate joins and answers its ticks.
"""

from __future__ import annotations

import asyncio
import json
import re
import shlex
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from gcs.agent.fleet import AgentFleet
from gcs.agent.link import peer_settings
from gcs.agent.process import EXIT_NO_NETWORK, parse_args
from gcs.config.dry_run import load_checked_mission
from gcs.config.loader import MissionFileError, load_mission
from gcs.config.models import AgentZenohConfig, MissionConfig
from gcs.config.public import public_record
from gcs.mission import Mission, Outcome
from mocap.cli_options import PASSWORD_ENV
from mocap.errors import SettingsError
from mocap.transport import import_zenoh, listening_endpoints
from tests.mocap.conftest import REPO_ROOT, spawn_module, spawn_script, wait_process
from tests.tls_certs import LabCerts, make_lab_certs

pytestmark = pytest.mark.wall_clock  # real processes and Zenoh in real time

EXAMPLE = REPO_ROOT / "examples" / "sim-decentralised.yaml"
PEER = REPO_ROOT / "tests" / "remote" / "zenoh_peer.py"
STEPS = 4
SECRET = "s3cret-agents"


@pytest.fixture(scope="module")
def certs(tmp_path_factory) -> LabCerts:
    return make_lab_certs(tmp_path_factory.mktemp("certs"), names=("gcs", "agent", "router"))


def with_agents(config: MissionConfig, vehicles: int, **decentralised: Any) -> MissionConfig:
    """``config`` with its first ``vehicles`` vehicles, a few steps and goals it cannot find, and these agent settings."""
    settings = config.algorithm.decentralised.model_copy(update={"reply_timeout_s": 5.0, **decentralised})
    return config.model_copy(
        update={
            "vehicles": config.vehicles[:vehicles],
            "algorithm": config.algorithm.model_copy(update={"decentralised": settings}),
            "loop": config.loop.model_copy(update={"max_steps": STEPS}),
            "goals": config.goals.model_copy(update={"detection_radius_m": 1e-6}),
        }
    )


def mtls(certs: LabCerts, name: str = "gcs") -> AgentZenohConfig:
    identity = certs[name]
    return AgentZenohConfig(tls_root_ca=certs.ca, tls_cert=identity.cert, tls_key=identity.key, tls_mutual=True)


def test_a_decentralised_mission_flies_over_mutual_tls(certs: LabCerts) -> None:
    config = with_agents(load_mission(EXAMPLE), 2, zenoh=mtls(certs))
    mission = Mission(config, fast=True, log_path=False)
    summary = asyncio.run(mission.run())
    assert summary.outcome is Outcome.TIMEOUT and summary.steps == STEPS, summary.notes
    stats = mission.agent_stats
    assert stats is not None and stats.ticks == STEPS and stats.late_replies == 0
    assert set(stats.received) == {0, 1} and min(stats.received.values()) >= STEPS - 2  # each heard the other over TLS


def test_with_user_and_password_the_agents_fly_and_a_peer_without_them_hears_nothing(tmp_path: Path, monkeypatch) -> None:
    users = tmp_path / "users.txt"
    users.write_text(f"agents:{SECRET}\nviewer:look\n")
    monkeypatch.setenv(PASSWORD_ENV, SECRET)  # the password is in no file and on no command line
    config = with_agents(load_mission(EXAMPLE), 2, zenoh=AgentZenohConfig(user="agents", credentials_file=str(users)))

    async def scenario() -> tuple[dict[str, int], list[bool], list[list[str]], str]:
        fleet = await AgentFleet.start(config)
        try:
            assert fleet.link is not None
            (gcs_endpoint,) = fleet.link.settings.listen
            mission_file = (fleet._workdir / "mission.json").read_text()
            logins = {"good": ["--user", "viewer", "--password", "look"], "wrong": ["--user", "agents", "--password", "guess"], "none": []}
            peers = {
                who: spawn_script(
                    PEER, "subscribe", "flysafe/agents/**", "--count", "6", "--timeout-s", "2", "--connect", gcs_endpoint, *options
                )
                for who, options in logins.items()
            }
            answered = []
            step = 0
            while any(peer.poll() is None for peer in peers.values()) and step < 500:  # tick while any peer listens
                positions = np.array([[1.0, 1.0, 1.0], [2.0, 1.0, 1.0]])
                replies = await fleet.exchange(step, 0.1 * step, 0, positions, np.zeros((2, 3)), np.array([-2.0, -1.0]))
                answered.append(bool(replies.replied.all()))
                step += 1
                await asyncio.sleep(0.02)
            received = {}
            for who, peer in peers.items():
                returncode, stdout, stderr = await wait_process(peer)
                assert returncode == 0, stderr
                received[who] = json.loads(stdout.splitlines()[-1])["received"]
            return received, answered, [list(map(str, process.args)) for process in fleet.processes], mission_file  # type: ignore[arg-type]
        finally:
            await fleet.close()

    received, answered, commands, mission_file = asyncio.run(scenario())
    # --count 6 stops the good peer after six samples; a burst can bring more before it stops
    assert received["good"] >= 6 and received["wrong"] == received["none"] == 0, received
    assert answered and all(answered)
    assert all(SECRET not in " ".join(command) for command in commands) and SECRET not in mission_file


ROUTER_TLS = {"root_ca_certificate": "", "listen_certificate": "", "listen_private_key": "", "enable_mtls": True}


def _tls_router(certs: LabCerts) -> tuple[Any, str]:
    """A router-mode Zenoh session with mutual TLS on a free 127.0.0.1 port (what ``zenohd`` is on the ground network)."""
    zenoh = import_zenoh()
    router = certs["router"]
    config = zenoh.Config()
    config.insert_json5("mode", '"router"')
    config.insert_json5("listen/endpoints", '["tls/127.0.0.1:0"]')
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("adminspace/enabled", "true")
    tls = {**ROUTER_TLS, "root_ca_certificate": certs.ca, "listen_certificate": router.cert, "listen_private_key": router.key}
    config.insert_json5("transport/link/tls", json.dumps(tls))
    session = zenoh.open(config)
    (endpoint,) = listening_endpoints(session)
    return session, endpoint


def test_through_a_tls_router_an_agent_with_a_foreign_certificate_is_refused_and_the_lab_one_joins(tmp_path: Path, certs) -> None:
    router, endpoint = _tls_router(certs)
    auth = AgentZenohConfig(tls_root_ca=certs.ca, tls_mutual=True, tls_cert=certs["gcs"].cert, tls_key=certs["gcs"].key)
    config = with_agents(load_mission(EXAMPLE), 1, router=endpoint, spawn=False, zenoh=auth, start_timeout_s=30.0)
    mission_file = tmp_path / "mission.yaml"
    mission_file.write_text(yaml.safe_dump(config.model_dump(mode="json")))

    def companion(cert: str, key: str) -> subprocess.Popen[str]:
        return spawn_module("gcs.agent", "--mission", str(mission_file), "--vehicle", "sim1", "--router", endpoint,
                            "--tls-cert", cert, "--tls-key", key)  # fmt: skip

    async def scenario() -> tuple[tuple[int, str, str], list[bool]]:
        impostor = companion(certs.impostor.cert, certs.impostor.key)
        refused = await wait_process(impostor)
        agent = companion(certs["agent"].cert, certs["agent"].key)
        try:
            fleet = await AgentFleet.start(config)  # waits until the lab's agent has announced itself
        except BaseException:
            agent.kill()
            raise
        try:
            answered = []
            for step in range(3):
                replies = await fleet.exchange(step, 0.1 * step, 0, np.array([[1.0, 1.0, 1.0]]), np.zeros((1, 3)), np.array([-2.0]))
                answered.append(bool(replies.replied[0]))
            return refused, answered
        finally:
            await fleet.close()
            await wait_process(agent)

    try:
        (code, _, stderr), answered = asyncio.run(scenario())
    finally:
        router.close()
    assert code == EXIT_NO_NETWORK and "error: agent sim1: Zenoh:" in stderr, stderr
    assert answered == [True, True, True]


@pytest.mark.parametrize(
    ("zenoh", "router", "message"),
    [
        ({"user": "op"}, None, "algorithm.decentralised.zenoh.credentials_file: with user and no router"),
        ({"credentials_file": "users.txt"}, None, "algorithm.decentralised.zenoh.user: with credentials_file and no router"),
        ({"tls_root_ca": "ca.pem"}, None, "algorithm.decentralised.zenoh.tls_cert: with TLS and no router every agent"),
        ({"tls_cert": "a.pem"}, None, "algorithm.decentralised.zenoh.tls_cert/tls_key: give both"),
        ({"password": "x"}, None, "algorithm.decentralised.zenoh.password: given without user"),
        ({"tls_root_ca": "ca.pem"}, "tcp/127.0.0.1:7447", "algorithm.decentralised.router: 'tcp/127.0.0.1:7447': TLS"),
        ({"user": "op", "credentials_file": "u.txt"}, "tcp/127.0.0.1:7447", "zenoh.credentials_file: with a router only the router"),
        ({"secret": "x"}, None, "algorithm.decentralised.zenoh.secret"),
    ],
)
def test_agent_authentication_that_cannot_work_is_refused_naming_the_key(tmp_path: Path, zenoh, router, message) -> None:
    raw = yaml.safe_load(EXAMPLE.read_text())
    raw["algorithm"]["decentralised"].update({"zenoh": zenoh, "router": router})
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(MissionFileError) as refused:
        load_mission(path)
    assert message in refused.value.report()


def test_the_password_comes_from_the_environment_and_its_absence_is_named(tmp_path: Path, monkeypatch) -> None:
    users = tmp_path / "users.txt"
    users.write_text("agents:pw\n")
    auth = AgentZenohConfig(user="agents", credentials_file=str(users))
    monkeypatch.delenv(PASSWORD_ENV, raising=False)
    with pytest.raises(SettingsError, match=r"algorithm\.decentralised\.zenoh\.password: user 'agents' has no password"):
        peer_settings("tcp/127.0.0.1:7461", (), None, auth)
    monkeypatch.setenv(PASSWORD_ENV, "pw")
    entries = peer_settings("tcp/127.0.0.1:7461", (), None, auth).json5_entries()
    assert entries["transport/auth/usrpwd/password"] == "pw" and entries["transport/auth/usrpwd/dictionary_file"] == str(users)
    client = peer_settings(None, (), "tcp/127.0.0.1:7447", auth.model_copy(update={"credentials_file": None})).json5_entries()
    assert client["mode"] == "client" and "transport/auth/usrpwd/dictionary_file" not in client
    config = with_agents(load_mission(EXAMPLE), 1, zenoh=auth.model_copy(update={"password": "in-the-file"}))
    assert public_record(config)["algorithm"]["decentralised"]["zenoh"]["password"] is None  # what the agents and the log get
    with pytest.raises(SettingsError, match=r"algorithm\.decentralised\.zenoh\.tls_root_ca: file not found"):
        peer_settings(None, (), "tls/127.0.0.1:7447", AgentZenohConfig(tls_root_ca=str(tmp_path / "missing.pem")))


def test_the_documented_companion_commands_parse() -> None:
    lines = [line for name in ("decentralised.md", "security.md") for line in (REPO_ROOT / "docs" / name).read_text().splitlines()]
    commands = [found.group(1) for line in lines if (found := re.match(r"(?:[A-Z_]+=\S+ )?python -m gcs\.agent (.+)$", line))]
    assert len(commands) >= 4
    for command in commands:
        args = parse_args(shlex.split(command))
        assert args.mission == "mission.yaml" and args.router and (args.tls_cert or args.user), command


def test_validate_checks_the_agents_files_and_password_before_anything_starts(tmp_path: Path, monkeypatch) -> None:
    raw = yaml.safe_load(EXAMPLE.read_text())
    raw["algorithm"]["decentralised"]["zenoh"] = {"user": "agents", "credentials_file": str(tmp_path / "users.txt")}
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(raw))
    monkeypatch.setenv(PASSWORD_ENV, "pw")
    with pytest.raises(MissionFileError) as refused:
        load_checked_mission(path)
    assert refused.value.problems == [f"algorithm.decentralised.zenoh.credentials_file: file not found: {tmp_path / 'users.txt'}"]
    (tmp_path / "users.txt").write_text("agents:pw\n")
    assert load_checked_mission(path).algorithm.decentralised.zenoh.user == "agents"
    monkeypatch.delenv(PASSWORD_ENV)
    with pytest.raises(MissionFileError) as refused:
        load_checked_mission(path)
    assert refused.value.problems == [
        f"algorithm.decentralised.zenoh.password: user 'agents' has no password: set it there or in ${PASSWORD_ENV}"
    ]
