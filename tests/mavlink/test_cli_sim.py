"""``flysafe sim mavlink``: the sub-command, tested through a parser built here (as gcs/cli.py will)."""

from __future__ import annotations

import argparse
import json
import socket
import threading

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.cli_sim import add_sim_commands, main
from sim.mavlink_sitl.placement import free_px4_base_port


def parser() -> argparse.ArgumentParser:
    root = argparse.ArgumentParser(prog="flysafe")
    commands = root.add_subparsers(dest="command", required=True)
    add_sim_commands(commands)
    return root


def test_defaults_are_the_px4_sitl_layout() -> None:
    args = parser().parse_args(["sim", "mavlink"])
    assert (args.count, args.autopilot, args.base_port, args.first_system_id) == (1, "px4", 14540, 1)
    assert args.arena_max == (10.0, 10.0, 5.0) and args.duration is None


def test_the_command_runs_vehicles_where_px4_puts_them_and_reports_collisions(tmp_path, capsys) -> None:
    base = free_px4_base_port(2)
    stats_path = tmp_path / "stats.json"
    args = parser().parse_args([
        "sim", "mavlink", "--count", "2", "--autopilot", "ardupilot", "--base-port", str(base),
        "--duration", "1.5", "--stats", str(stats_path), "--layout", "grid", "--param", "DISARM_DELAY=5",
    ])
    listeners = []
    for index in range(2):
        listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        listener.bind(("127.0.0.1", base + index))
        listener.settimeout(3.0)
        listeners.append(listener)
    results: list[int] = []
    runner = threading.Thread(target=lambda: results.append(args.func(args)))
    runner.start()
    try:
        heartbeats = []
        for index, listener in enumerate(listeners):
            parse = mavlink.MAVLink(None)
            while not heartbeats[index:]:
                data, sender = listener.recvfrom(65535)
                for message in parse.parse_buffer(data) or []:
                    if message.get_type() == "HEARTBEAT":
                        heartbeats.append((message, sender))
                        break
    finally:
        runner.join(timeout=10.0)
        for listener in listeners:
            listener.close()
    assert results == [0]
    for index, (heartbeat, sender) in enumerate(heartbeats):
        assert heartbeat.get_srcSystem() == index + 1 and heartbeat.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        assert sender == ("127.0.0.1", base + 40 + index)
    output = capsys.readouterr().out
    assert "2 ArduCopter SITL vehicle(s) on 127.0.0.1" in output and "collisions: 0" in output
    stats = json.loads(stats_path.read_text())
    assert stats["autopilot"] == "ardupilot" and stats["collisions"] == 0
    assert [vehicle["port"] for vehicle in stats["vehicles"]] == [base + 40, base + 41]


def test_bad_input_is_refused_with_a_clear_message(capsys) -> None:
    with pytest.raises(SystemExit):
        parser().parse_args(["sim", "mavlink", "--count", "0"])
    assert "--count 0: must be within 1..250" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parser().parse_args(["sim", "mavlink", "--arena-max", "10,10"])
    assert main(["sim", "mavlink", "--param", "COM_OF_LOSS_T", "--duration", "0.1", "--base-port", str(free_px4_base_port(1))]) == 2
    assert "expected NAME=NUMBER" in capsys.readouterr().err
    assert main(["sim", "mavlink", "--param", "NO_SUCH=1", "--duration", "0.1", "--base-port", str(free_px4_base_port(1))]) == 2
    assert "has no parameter 'NO_SUCH'" in capsys.readouterr().err
