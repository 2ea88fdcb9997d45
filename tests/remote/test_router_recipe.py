"""The lab recipe of docs/security.md, "Through a Zenoh router", run as written: its router configuration,
on 127.0.0.1, between a GCS, an operator's console and a viewer's, each in its own process (the GCS in this one)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from gcs.config.models import ConsoleOperatorsConfig
from gcs.outcome import Outcome, Phase
from gcs.remote.link import NO_ANSWER
from mocap.transport import ZenohFields
from tests.mocap.conftest import read_endpoints_line, wait_process
from tests.remote.conftest import REPO_ROOT, events_of, flysafe, held_mission, resume, started
from tests.tls_certs import LabCerts, make_lab_certs

pytestmark = pytest.mark.wall_clock

DOC = REPO_ROOT / "docs" / "security.md"


def recipe_router_config(certs: LabCerts) -> str:
    """The ``json5`` block of the doc's router section, on 127.0.0.1 (an ephemeral port) with the tests' certificates."""
    section = DOC.read_text(encoding="utf-8").split("### Through a Zenoh router", 1)[1]
    match = re.search(r"```json5\n(.*?)```", section, re.DOTALL)
    assert match, "docs/security.md: the router section has no json5 block"
    text = match.group(1)
    router = certs["router"]
    for written, here in {'"tls/10.0.0.1:7447"': '"tls/127.0.0.1:0"', '"ca.pem"': json.dumps(certs.ca),
                          '"router.pem"': json.dumps(router.cert), '"router.key"': json.dumps(router.key)}.items():  # fmt: skip
        assert written in text, f"docs/security.md router config: {written} not found"
        text = text.replace(written, here)
    return text


def tls_options(certs: LabCerts, name: str) -> list[str]:
    identity = certs[name]
    return ["--tls-root-ca", certs.ca, "--tls-cert", identity.cert, "--tls-key", identity.key, "--tls-mutual"]


async def test_the_documented_router_lets_only_the_operator_command_the_gcs(tmp_path: Path):
    certs = make_lab_certs(tmp_path / "certs", names=("gcs", "operator", "viewer", "router"))
    config_path = tmp_path / "router.json5"
    config_path.write_text(recipe_router_config(certs))
    router = subprocess.Popen(
        [sys.executable, "-m", "tests.remote.router", str(config_path)],
        cwd=REPO_ROOT, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        (endpoint,) = read_endpoints_line(router)
        gcs = certs["gcs"]
        zenoh = ZenohFields(mode="client", router=endpoint, tls_root_ca=certs.ca, tls_cert=gcs.cert, tls_key=gcs.key, tls_mutual=True)
        # Behind a router the GCS sees the router's identity: it trusts the router's rules for who may command.
        mission = held_mission(zenoh, ConsoleOperatorsConfig(cert_common_names=["router"]))
        task, _ = await started(mission)
        try:
            via_router = ["--mode", "client", "--router", endpoint, "--command-timeout-s", "2", "--timeout-s", "45"]
            viewer = await wait_process(
                flysafe("ui", "--send", "land_all", "--name", "viewer", *via_router, *tls_options(certs, "viewer")), 60
            )
            operator = await wait_process(
                flysafe("ui", "--send", "land_all", "--name", "op", *via_router, *tls_options(certs, "operator")), 60
            )
        finally:
            if mission.phase is not Phase.LAND:
                resume(mission)
            summary = await task
    finally:
        router.terminate()
        router.communicate(timeout=10)
    returncode, stdout, stderr = viewer
    assert returncode == 1 and json.loads(stdout.splitlines()[-1])["reason"] == NO_ANSWER, stderr  # the router dropped it
    returncode, stdout, stderr = operator
    assert returncode == 0 and json.loads(stdout.splitlines()[-1])["accepted"], stderr
    remote = [(event.command, event.accepted, event.source) for event in events_of(mission, "operator") if event.source != "test"]
    assert remote == [("land_all", True, "remote console op")]
    assert summary.outcome is Outcome.ABORTED
