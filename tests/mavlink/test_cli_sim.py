"""``flysafe sim mavlink``: the sub-command, tested through a parser built here (as gcs/cli.py will)."""

from __future__ import annotations

import argparse
import json
import socket
import threading

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.cli_sim import add_sim_commands, main
from sim.battery import BatteryParams, voltage_v
from sim.sitl.mavlink.placement import free_px4_base_port

pytestmark = pytest.mark.wall_clock  # real time: tests/conftest.py starts these files first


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
    args = parser().parse_args(
        [
            "sim",
            "mavlink",
            "--count",
            "2",
            "--autopilot",
            "ardupilot",
            "--base-port",
            str(base),
            "--duration-s",
            "1.5",
            "--stats-json",
            str(stats_path),
            "--layout",
            "grid",
            "--param",
            "DISARM_DELAY=5",
        ]
    )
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
    assert main(["sim", "mavlink", "--param", "COM_OF_LOSS_T", "--duration-s", "0.1", "--base-port", str(free_px4_base_port(1))]) == 2
    assert "expected NAME=NUMBER" in capsys.readouterr().err
    assert main(["sim", "mavlink", "--param", "NO_SUCH=1", "--duration-s", "0.1", "--base-port", str(free_px4_base_port(1))]) == 2
    assert "has no parameter 'NO_SUCH'" in capsys.readouterr().err


def test_battery_drop_and_radio_options() -> None:
    args = parser().parse_args(
        ["sim", "mavlink", "--count", "2", "--battery", "1,0.3", "--battery-cells", "4", "--drop", "0.2", "--radio-status"]
    )
    assert args.battery == (1.0, 0.3) and args.battery_cells == 4 and args.drop == 0.2 and args.radio_status
    defaults = parser().parse_args(["sim", "mavlink"])
    assert defaults.battery is None and defaults.battery_cells == 1 and defaults.drop == 0.0 and not defaults.radio_status


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--battery", "1.5"], "'1.5': expected a number within 0..1 or a list of them"),
        (["--battery", "full"], "'full': expected a number within 0..1 or a list of them"),
        (["--drop", "1"], "--drop 1: must be within 0..1 (1 would lose every frame)"),
        (["--battery-cells", "0"], "--battery-cells 0: must be within 1..14"),
    ],
)
def test_bad_battery_and_drop_options_say_why(argv: list[str], message: str, capsys) -> None:
    with pytest.raises(SystemExit):
        parser().parse_args(["sim", "mavlink", *argv])
    assert message in capsys.readouterr().err


def test_one_charge_per_vehicle_or_one_for_all(capsys) -> None:
    base = str(free_px4_base_port(2))
    assert main(["sim", "mavlink", "--count", "2", "--battery", "1,0.5,0.2", "--duration-s", "0.1", "--base-port", base]) == 2
    assert "--battery: 3 charges for 2 vehicles (give one, or one per vehicle)" in capsys.readouterr().err


def test_a_part_used_4s_battery_and_the_radio_are_on_the_wire() -> None:
    base = free_px4_base_port(1)
    args = parser().parse_args(
        [
            "sim",
            "mavlink",
            "--base-port",
            str(base),
            "--duration-s",
            "2.5",
            "--battery",
            "0.3",
            "--battery-cells",
            "4",
            "--radio-status",
        ]
    )
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", base))
    listener.settimeout(3.0)
    results: list[int] = []
    runner = threading.Thread(target=lambda: results.append(args.func(args)))
    runner.start()
    seen: dict[str, object] = {}
    try:
        parse = mavlink.MAVLink(None)
        while not {"SYS_STATUS", "BATTERY_STATUS", "RADIO_STATUS"} <= set(seen):
            data, _ = listener.recvfrom(65535)
            for message in parse.parse_buffer(data) or []:
                seen.setdefault(message.get_type(), message)
    finally:
        runner.join(timeout=10.0)
        listener.close()
    assert results == [0]
    expected_mv = float(voltage_v(0.3, 0.0, BatteryParams(cell_count=4))) * 1000.0
    assert seen["SYS_STATUS"].voltage_battery == pytest.approx(expected_mv, abs=5)
    assert seen["SYS_STATUS"].battery_remaining in (30, 31)
    cells = [value for value in seen["BATTERY_STATUS"].voltages if value != 65535]
    assert len(cells) == 4 and sum(cells) == pytest.approx(expected_mv, abs=5)
    radio = seen["RADIO_STATUS"]
    assert (radio.get_srcSystem(), radio.get_srcComponent()) == (51, mavlink.MAV_COMP_ID_TELEMETRY_RADIO)
