"""``flysafe mocap`` handlers, driven through our own argparse parser."""

from __future__ import annotations

import argparse
import json
import re
import signal

import pytest

from gcs.cli_mocap import add_mocap_commands, cmd_bridge, cmd_echo, format_pose
from mocap.schema import MocapPose
from tests.mocap.conftest import read_endpoints_line, spawn_module

POSE_LINE = re.compile(r"^cf1\s+t=\d+\.\d{6}s seq=\d+\s+pos_m=\(\s*[+-]\d+\.\d{4}, \s*[+-]\d+\.\d{4}, \s*[+-]\d+\.\d{4}\) q_wxyz=\(.*\)$")


def parser() -> argparse.ArgumentParser:
    root = argparse.ArgumentParser(prog="flysafe")
    root.add_argument("-v", "--verbose", action="count", default=0)  # as the main CLI has
    add_mocap_commands(root.add_subparsers(dest="command", required=True))
    return root


def run(argv: list[str]) -> int:
    args = parser().parse_args(argv)
    return args.func(args)


def test_subcommands_are_wired_to_handlers():
    args = parser().parse_args(
        ["mocap", "bridge", "--system", "mock", "--bodies", "cf1", "--rate-hz", "50", "--connect", "tcp/127.0.0.1:7447"]
    )
    assert args.func is cmd_bridge and args.system == "mock" and args.rate_hz == 50.0 and args.connect == ["tcp/127.0.0.1:7447"]
    args = parser().parse_args(["-vv", "mocap", "echo", "--count", "3", "--prefix", "lab/mocap"])
    assert args.func is cmd_echo and args.count == 3 and args.prefix == "lab/mocap" and args.verbose == 2
    with pytest.raises(SystemExit):
        parser().parse_args(["mocap", "bridge", "--system", "kinect"])


def test_mocap_without_a_subcommand_prints_help_and_fails(capsys):
    assert run(["mocap"]) == 2
    assert "bridge" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, message",
    [
        (["mocap", "bridge", "--system", "mock"], "--bodies"),
        (["mocap", "bridge", "--system", "mock", "--bodies", "cf 1"], "body name"),
        (["mocap", "bridge", "--system", "mock", "--bodies", "cf1", "--prefix", "a/*"], "prefix"),
        (["mocap", "bridge", "--system", "mock", "--bodies", "cf1", "--listen", "localhost"], "listen"),
        (["mocap", "bridge", "--system", "mock", "--bodies", "cf1", "--mocap-option", "port"], "KEY=VALUE"),
        (["mocap", "bridge", "--system", "mock", "--bodies", "cf1", "--user", "gcs"], "user/password"),
        (["mocap", "echo", "--count", "-1"], "--count"),
        (["mocap", "echo", "--mode", "client"], "client mode needs"),  # a client gets no default endpoint
    ],
)
def test_bad_options_exit_2_with_a_message_naming_them(argv, message, capsys, monkeypatch):
    monkeypatch.delenv("FLYSAFE_ZENOH_PASSWORD", raising=False)
    assert run(argv) == 2
    assert message in capsys.readouterr().err


def test_bridge_handler_runs_the_mock_and_writes_statistics(tmp_path):
    stats_path = tmp_path / "stats.json"
    code = run(
        [
            "mocap",
            "bridge",
            "--system",
            "mock",
            "--bodies",
            "cf1,cf2",
            "--rate-hz",
            "1000",
            "--frames",
            "4",
            "--stats-json",
            str(stats_path),
        ]
    )
    assert code == 0
    assert json.loads(stats_path.read_text())["published_per_body"] == {"cf1": 4, "cf2": 4}


def test_bridge_handler_reports_an_unreachable_package(monkeypatch, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "motioncapture", None)
    assert run(["mocap", "bridge", "--system", "vicon", "--host", "127.0.0.1"]) == 1
    assert "pip install motioncapture" in capsys.readouterr().err


def test_echo_prints_poses_from_a_bridge_process_and_exits_after_count(capsys, stop_children):
    bridge = spawn_module(
        "mocap.bridge", "--system", "mock", "--bodies", "cf1", "--rate-hz", "50", "--duration-s", "120", "--print-endpoints"
    )
    stop_children.append(bridge)
    endpoints = read_endpoints_line(bridge)
    assert endpoints and endpoints[0].startswith("tcp/127.0.0.1:")
    code = run(["mocap", "echo", "--count", "5", "--timeout-s", "30", "--listen", "tcp/127.0.0.1:0", "--connect", endpoints[0]])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    lines = captured.out.strip().splitlines()
    assert len(lines) == 5 and all(POSE_LINE.match(line) for line in lines), lines
    seqs = [int(re.search(r"seq=(\d+)", line).group(1)) for line in lines]
    assert seqs == sorted(seqs) and len(set(seqs)) == 5
    bridge.send_signal(signal.SIGTERM)
    assert bridge.wait(timeout=30) == 0  # a clean stop on SIGTERM


def test_echo_times_out_when_nothing_arrives(capsys):
    assert run(["mocap", "echo", "--count", "1", "--timeout-s", "0.2"]) == 1
    assert "timed out" in capsys.readouterr().err


def test_format_pose_shows_quality_when_present():
    line = format_pose(MocapPose("cf1", 1_500_000_000, (1.0, -2.0, 0.25), (1.0, 0.0, 0.0, 0.0), 0.75, 12))
    assert line.startswith("cf1") and "t=1.500000s" in line and "seq=12" in line
    assert "pos_m=(  +1.0000,   -2.0000,   +0.2500)" in line and line.endswith("quality=0.750")


def test_echo_reads_frame_samples_and_reports_refusals(capsys):
    from gcs.cli_mocap import _poses_of
    from mocap.schema import encode_frame, encode_pose, frame_key

    now_ns = 2_000_000_000_000_000_000
    good = encode_pose(MocapPose("cf1", now_ns, (1.0, 2.0, 3.0)))
    frame = encode_frame([good, encode_pose(MocapPose("cf2", now_ns + 10**12, (0.0, 0.0, 1.0)))])
    poses = _poses_of("flysafe/mocap", frame_key("flysafe/mocap"), frame, now_ns, 0)
    assert [p.body for p in poses] == ["cf1"]
    assert _poses_of("flysafe/mocap", "flysafe/mocap/cf2", good, now_ns, 0) == []
    assert _poses_of("flysafe/mocap", frame_key("flysafe/mocap"), b"xx", now_ns, 0) == []
    err = capsys.readouterr().err
    assert "future_timestamp" in err and "key_mismatch" in err and "bad_size" in err


def test_echo_without_endpoints_says_where_it_waits_and_ends_cleanly_on_ctrl_c(stop_children):
    import os
    import select
    import socket
    import subprocess
    import sys

    from tests.mocap.conftest import DEADLINE_S, REPO_ROOT

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{probe.getsockname()[1]}"  # nothing listens there
    env = {**os.environ, "FLYSAFE_MOCAP_ENDPOINT": endpoint}
    echo = subprocess.Popen(
        [sys.executable, "-m", "gcs.cli", "mocap", "echo"],
        cwd=REPO_ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    stop_children.append(echo)
    ready, _, _ = select.select([echo.stderr], [], [], DEADLINE_S)
    first_line = echo.stderr.readline() if ready else ""
    assert first_line.strip() == f"mocap echo: waiting for poses under flysafe/mocap/** (connecting to {endpoint}) ..."
    echo.send_signal(signal.SIGINT)
    stdout, stderr = echo.communicate(timeout=DEADLINE_S)
    assert echo.returncode == 0 and stdout == "" and "Traceback" not in stderr, stderr


def test_echo_keeps_saying_why_nothing_arrives(capsys):
    import queue

    from gcs.cli_mocap import _echo_loop

    waited = []

    def notice(waited_s: float) -> str:
        waited.append(waited_s)
        return f"no pose after {waited_s:.2f} s: no peer reached yet"

    code = _echo_loop(queue.SimpleQueue(), "flysafe/mocap", 1, 0.3, notice, notice_every_s=0.05, where="connecting to tcp/127.0.0.1:7447")
    err = capsys.readouterr().err
    assert code == 1 and waited and waited == sorted(waited)
    assert "no peer reached yet" in err
    assert err.strip().splitlines()[-1] == "mocap echo: timed out after 0.3 s with 0 of 1 poses (connecting to tcp/127.0.0.1:7447)"


@pytest.mark.parametrize(
    "extra, zenoh, message",
    [
        (["--duration-s", "0"], {}, "error: --duration-s: must be positive, got 0.0"),
        (["--dropout", "1.5"], {}, "dropout must be in [0, 1)"),
        (
            [],
            {"connect": ["tcp/10.0.0.5:7447"]},
            "error: mocap.zenoh.listen: the simulated mocap system needs a tcp/127.0.0.1:PORT endpoint",
        ),
    ],
)
def test_mocap_sim_refuses_bad_options_and_unreachable_missions(tmp_path, capsys, extra, zenoh, message):
    import yaml

    from gcs.config.loader import load_mission
    from tests.mocap.conftest import REPO_ROOT

    mission = load_mission(REPO_ROOT / "examples" / "sim-mocap.yaml").model_dump(mode="json")
    mission["mocap"]["zenoh"].update(zenoh)
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(mission))
    assert run(["mocap", "sim", str(path), *extra]) == 2
    assert message in capsys.readouterr().err
