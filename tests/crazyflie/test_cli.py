"""``flysafe sim crazyflie``: the sub-command, through the ``flysafe`` parser."""

from __future__ import annotations

import argparse
import json
import socket
import threading

import pytest

from gcs.cli import build_parser
from gcs.cli_sim_crazyflie import main
from sim.ports import free_port_range
from sim.sitl.crazyflie.crtp import NULL_HEADER, Packet, Port, decode

pytestmark = pytest.mark.wall_clock  # real time: tests/conftest.py starts these files first


def parser() -> argparse.ArgumentParser:
    """The real ``flysafe`` parser: ``sim crazyflie`` is wired in where ``sim mavlink`` is."""
    return build_parser()


def test_defaults_are_cflibs_scan_ports_and_the_papers_lab() -> None:
    args = parser().parse_args(["sim", "crazyflie"])
    assert (args.count, args.base_port, args.arena_max, args.duration, args.auto_arm) == (1, 19850, (3.9, 1.8, 2.5), None, False)
    assert (args.firmware, args.protocol_version, args.positioning, args.battery, args.downlink_loss) == (
        "2026.08",
        None,
        "truth",
        None,
        0.0,
    )
    legacy = parser().parse_args(["sim", "crazyflie", "--firmware", "2024.2", "--battery", "0.3", "--positioning", "external"])
    assert (legacy.firmware, legacy.battery, legacy.positioning) == ("2024.2", 0.3, "external")


def test_the_command_runs_vehicles_that_answer_crtp_on_their_ports(tmp_path, capsys) -> None:
    base = free_port_range(2)
    stats_path = tmp_path / "stats.json"
    args = parser().parse_args(
        [
            "sim",
            "crazyflie",
            "--count",
            "2",
            "--base-port",
            str(base),
            "--duration",
            "1.5",
            "--stats",
            str(stats_path),
            "--param",
            "stabilizer.estimator=2",
            "--firmware",
            "2024.2",
        ]
    )
    results: list[int] = []
    runner = threading.Thread(target=lambda: results.append(args.func(args)))
    runner.start()
    answers = []
    try:
        for index in range(2):
            probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            probe.settimeout(0.1)
            try:
                for _ in range(30):  # until the vehicle is up
                    probe.sendto(bytes((NULL_HEADER,)), ("127.0.0.1", base + index))
                    probe.sendto(Packet(Port.PARAM, 1, (0).to_bytes(2, "little")).encode(), ("127.0.0.1", base + index))
                    try:
                        while len(answers) < 2 * (index + 1):
                            answers.append(decode(probe.recv(64)))
                        break
                    except TimeoutError:
                        continue
            finally:
                probe.close()
    finally:
        runner.join(timeout=10.0)
    assert results == [0]
    assert sorted(packet.is_null for packet in answers) == [False, False, True, True]
    assert all(packet.data == b"\x00\x00\x00\x02" for packet in answers if packet.port == Port.PARAM), (
        "stabilizer.estimator (id 0) is 2 on both"
    )
    output = capsys.readouterr().out
    assert "2 SITL Crazyflie(s) on 127.0.0.1, firmware 2023.11, CRTP protocol 7, auto-arming" in output and "collisions: 0" in output
    assert f"udp://127.0.0.1:{base + 1}" in output
    stats = json.loads(stats_path.read_text())
    assert stats["firmware"] == "2023.11" and [vehicle["port"] for vehicle in stats["vehicles"]] == [base, base + 1]


def test_bad_input_is_refused_with_a_clear_message(capsys) -> None:
    with pytest.raises(SystemExit):
        parser().parse_args(["sim", "crazyflie", "--count", "0"])
    assert "--count 0: must be within 1..250" in capsys.readouterr().err
    assert main(["sim", "crazyflie", "--param", "nope.nothing=1", "--duration", "0.1", "--base-port", str(free_port_range(1))]) == 2
    assert "has no parameter 'nope.nothing'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parser().parse_args(["sim", "crazyflie", "--battery", "1.5"])
    assert "--battery: expected a fraction within 0..1, got 1.5" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        parser().parse_args(["sim", "crazyflie", "--firmware", "2019.09"])
    assert "invalid choice: '2019.09'" in capsys.readouterr().err
    assert main(["sim", "crazyflie", "--base-port", "80", "--duration", "0.1"]) == 2
    assert "must lie within 1024..65535" in capsys.readouterr().err


def test_the_true_poses_go_out_over_zenoh_for_a_simulated_mocap(capsys) -> None:
    from mocap.schema import decode_pose, is_frame_key, split_frame
    from mocap.simulated import TRUTH_PREFIX
    from mocap.transport import PoseSubscriber, ZenohSettings, listening_endpoints, open_session

    session = open_session(ZenohSettings(listen=("tcp/127.0.0.1:0",), adminspace=True))  # the system picks the port, the session keeps it
    (endpoint,) = listening_endpoints(session)
    args = parser().parse_args(
        [
            "sim",
            "crazyflie",
            "--count",
            "2",
            "--base-port",
            str(free_port_range(2)),
            "--duration",
            "3",
            "--truth-connect",
            endpoint,
            "--truth-rate-hz",
            "20",
        ]
    )
    bodies: dict[str, tuple[float, ...]] = {}
    lock = threading.Lock()

    def on_payload(key: str, payload: bytes) -> None:
        records = split_frame(payload) if is_frame_key(TRUTH_PREFIX, key) else [payload]
        with lock:
            for record in records:
                pose = decode_pose(record)
                bodies[pose.body] = pose.position_m

    results: list[int] = []
    runner = threading.Thread(target=lambda: results.append(args.func(args)))
    runner.start()
    try:
        subscriber = PoseSubscriber(session, on_payload, TRUTH_PREFIX)
        for _ in range(60):
            with lock:
                if set(bodies) == {"cf1", "cf2"}:
                    break
            threading.Event().wait(0.05)
        subscriber.close()
    finally:
        session.close()
        runner.join(timeout=10.0)
    assert results == [0]
    assert set(bodies) == {"cf1", "cf2"}, bodies
    assert all(position[2] == 0.0 for position in bodies.values()), "on the floor"
    assert "true poses on Zenoh under flysafe/sim/truth at 20 Hz" in capsys.readouterr().out
