"""A console from elsewhere, across processes on 127.0.0.1: commands refused and accepted, a console killed mid-flight.

The GCS is a real fast mission in the test process, publishing on its own
Zenoh session; each console is ``flysafe ui`` in a child process.
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
from pathlib import Path
from typing import Any

import pytest

from gcs.config.models import ConsoleOperatorsConfig
from gcs.log.reader import read_flight_log
from gcs.outcome import Outcome, Phase
from gcs.remote.link import NO_ANSWER
from mocap.transport import ZenohFields, ZenohSettings, connected_peers, open_session
from tests.mocap.conftest import wait_process, wait_until
from tests.remote.conftest import MAX_STEPS, events_of, flysafe, held_mission, resume, started
from tests.tls_certs import LabCerts, make_lab_certs

CHILD_S = 90.0
"""The most a console child may take (its session timeout, 45 s, and its command's)."""

pytestmark = pytest.mark.wall_clock  # real time: tests/conftest.py starts these files first


@pytest.fixture(scope="module")
def certs(tmp_path_factory) -> LabCerts:
    return make_lab_certs(tmp_path_factory.mktemp("certs"))


def send(endpoint: str, command: str, name: str, *auth: str) -> Any:
    # A generous session timeout (within CHILD_S): on a busy machine the child's imports and the TLS handshake
    # take their time.
    return flysafe("ui", "--connect", endpoint, "--send", command, "--name", name, "--command-timeout-s", "1", "--timeout-s", "45", *auth)


async def test_a_read_only_gcs_refuses_a_remote_command_with_an_event_on_the_bus_and_in_the_log(tmp_path):
    log_path = tmp_path / "flight.mcap"
    mission = held_mission(ZenohFields(listen=("tcp/127.0.0.1:0",)), log_path=log_path)
    task, (endpoint,) = await started(mission)
    try:
        returncode, stdout, stderr = await wait_process(send(endpoint, "land_all", "bench"), CHILD_S)
    finally:
        resumed = resume(mission)
        summary = await task
    assert resumed
    assert returncode == 1, stderr
    answer = json.loads(stdout.splitlines()[-1])
    assert answer == {"command": {"kind": "land_all"}, "accepted": False, "reason": "this GCS takes no remote commands (read-only console)"}
    (refused,) = events_of(mission, "remote_command_refused")
    assert refused.console == "bench" and refused.command == "land all"
    assert summary.outcome is Outcome.TIMEOUT and summary.steps == MAX_STEPS  # flew its whole search: the land-all never took
    assert [event["kind"] for event in read_flight_log(log_path).events].count("remote_command_refused") == 1


def operator_setup(kind: str, tmp_path: Path, certs: LabCerts) -> tuple[ZenohFields, ConsoleOperatorsConfig, list[str], list[str]]:
    """The GCS's console settings and operators, and the options of an operator's and a viewer's console."""
    if kind == "usrpwd":
        users = tmp_path / "users.txt"
        users.write_text("op:s3cret\nviewer:look\n")
        zenoh = ZenohFields(listen=("tcp/127.0.0.1:0",), credentials_file=str(users))
        return (
            zenoh,
            ConsoleOperatorsConfig(usernames=["op"]),
            ["--user", "op", "--password", "s3cret"],
            ["--user", "viewer", "--password", "look"],
        )
    gcs, operator, viewer = certs["gcs"], certs["operator"], certs["viewer"]
    zenoh = ZenohFields(listen=("tls/127.0.0.1:0",), tls_root_ca=certs.ca, tls_cert=gcs.cert, tls_key=gcs.key, tls_mutual=True)

    def options(identity) -> list[str]:
        return ["--tls-root-ca", certs.ca, "--tls-cert", identity.cert, "--tls-key", identity.key, "--tls-mutual"]

    return zenoh, ConsoleOperatorsConfig(cert_common_names=["operator"]), options(operator), options(viewer)


@pytest.mark.parametrize("kind", ["usrpwd", "mtls"])
async def test_only_the_operator_identity_commands_a_gcs_with_operators(kind, tmp_path, certs):
    zenoh, operators, operator_auth, viewer_auth = operator_setup(kind, tmp_path, certs)
    mission = held_mission(zenoh, operators)
    task, (endpoint,) = await started(mission)
    try:
        # The viewer's answer first: the operator's land-all ends the (fast) mission and closes its session, and a
        # viewer still starting then would find no GCS at all.
        viewer_result = await wait_process(send(endpoint, "land_all", "viewer-console", *viewer_auth), CHILD_S)
        if kind == "usrpwd":  # a goal moved from a script, then one outside the fence, refused by the GCS
            moved, outside = [
                await wait_process(send(endpoint, "set_goal", "op-console", *operator_auth, "--goal", "2", "--position", position), CHILD_S)
                for position in ("6,4,2", "6,4,9")
            ]
            assert moved[0] == 0 and json.loads(moved[1].splitlines()[-1])["accepted"], moved[2]
            assert outside[0] == 1 and "fence" in json.loads(outside[1].splitlines()[-1])["reason"], outside
            assert mission.goals_m[1].tolist() == [6.0, 4.0, 2.0]
        operator_result = await wait_process(send(endpoint, "land_all", "op-console", *operator_auth), CHILD_S)
    finally:
        if mission.phase is not Phase.LAND:  # held still: the operator's land-all did not come
            resume(mission)
        summary = await task
    returncode, stdout, stderr = viewer_result
    assert returncode == 1, stderr
    assert json.loads(stdout.splitlines()[-1])["reason"] == NO_ANSWER  # the GCS's access control dropped it
    returncode, stdout, stderr = operator_result
    assert returncode == 0, stderr
    assert json.loads(stdout.splitlines()[-1]) == {"command": {"kind": "land_all"}, "accepted": True, "reason": ""}
    remote = [event for event in events_of(mission, "operator") if event.source != "test"]
    goal_commands = [("set_goal", True, "remote console op-console"), ("set_goal", False, "remote console op-console")]
    expected = (goal_commands if kind == "usrpwd" else []) + [("land_all", True, "remote console op-console")]
    assert [(event.command, event.accepted, event.source) for event in remote] == expected
    assert summary.outcome is Outcome.ABORTED


async def test_a_console_killed_mid_flight_leaves_the_mission_to_fly_on_and_end_normally():
    mission = held_mission(ZenohFields(listen=("tcp/127.0.0.1:0",)))
    task, (endpoint,) = await started(mission)
    # --nice 0: on the test machine the suite's other workers are the load, and a niced console could take
    # longer than the wait below to start; the default priority drop is what the benchmark measures.
    console = flysafe("-v", "ui", "--connect", endpoint, "--headless", "--nice", "0")
    try:
        assert mission.console is not None
        publisher = mission.console.publisher
        assert await wait_until(lambda: publisher.matched(), timeout_s=30.0), console.stderr
        os.kill(console.pid, signal.SIGKILL)
        console.wait(10)
        assert await wait_until(lambda: not publisher.matched(), timeout_s=30.0)
    finally:
        if console.poll() is None:
            console.kill()
        resumed = resume(mission)
        summary = await task
    assert resumed
    assert summary.outcome is Outcome.TIMEOUT and summary.steps == MAX_STEPS
    assert mission.console is not None and mission.console.stats().put_errors == 0


async def test_a_console_flooding_commands_is_answered_busy_or_refused_and_the_mission_flies_on():
    mission = held_mission(ZenohFields(listen=("tcp/127.0.0.1:0",)))
    task, (endpoint,) = await started(mission)
    flood = open_session(ZenohSettings(listen=(), connect=(endpoint,)))
    try:
        assert await wait_until(lambda: connected_peers(flood) == 1, timeout_s=30.0)
        payload = json.dumps({"command": {"kind": "emergency_stop"}, "console": "flood"}).encode()
        replies = [flood.get(f"flysafe/console/{mission.config.name}/command", payload=payload, timeout=5.0) for _ in range(200)]
        answers = await asyncio.to_thread(lambda: [reply for handler in replies for reply in handler])
    finally:
        flood.close()
        resumed = resume(mission)
        summary = await task
    assert resumed and summary.outcome is Outcome.TIMEOUT and summary.steps == MAX_STEPS  # no emergency stop took
    server = mission.console
    assert server is not None
    assert server.commands_busy + server.commands_refused == 200 == len(answers)
    assert server.commands_busy > 0  # the bounded queue answered some at once, without the worker
