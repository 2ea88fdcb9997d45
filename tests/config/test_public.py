"""What leaves the GCS (the flight log, a remote console's view) carries no password, and reads back anywhere."""

from __future__ import annotations

from pathlib import Path

from mcap.reader import make_reader

from gcs.config.loader import parse_mission
from gcs.config.public import TRANSPORT_SECTIONS, config_of_public_record, public_record, without_path, without_secrets
from gcs.log import FlightLogWriter, read_flight_log

PASSWORD = "s3cret-Zenoh-pw"


def secret_mission(tmp_path: Path):
    credentials = tmp_path / "credentials.txt"
    credentials.write_text(f"op:{PASSWORD}\ngcs:{PASSWORD}\n")
    return parse_mission(
        f"""
name: secret
arena: {{max_m: [10, 10, 5]}}
vehicles: [{{id: sim1, driver: sim}}]
goals: {{positions_m: [[3, 5, 2.5]]}}
mocap: {{zenoh: {{mode: client, connect: ["tcp/127.0.0.1:7447"], user: gcs, password: "{PASSWORD}"}}}}
console:
  publish: true
  zenoh: {{listen: ["tcp/127.0.0.1:7448"], credentials_file: "{credentials}"}}
  operators: {{usernames: [op]}}
"""
    ), credentials


def test_secrets_are_taken_out_at_any_depth_and_their_presence_kept():
    record = {"a": {"password": "x", "user": "u"}, "b": [{"password": "y"}], "c": {"password": None}}
    assert without_secrets(record) == {"a": {"password": None, "user": "u"}, "b": [{"password": None}], "c": {"password": None}}


def test_the_flight_log_holds_no_password_and_reads_back_without_the_gcs_files(tmp_path: Path):
    mission, credentials = secret_mission(tmp_path)
    assert PASSWORD not in str(public_record(mission))
    path = tmp_path / "secret.mcap"
    with FlightLogWriter(path, mission):
        pass
    with path.open("rb") as stream:  # every message, decompressed: the password is nowhere in the file
        data = b"".join(message.data for _schema, _channel, message in make_reader(stream).iter_messages())
    assert b"secret" in data and PASSWORD.encode() not in data
    credentials.unlink()  # a replay on another machine: the GCS's credentials file is not there
    config = read_flight_log(path).mission_config()
    assert config.name == "secret" and config.mocap.zenoh.password is None and not config.console.operators.usernames


def test_a_public_record_keeps_the_mission_itself(tmp_path: Path):
    mission, _credentials = secret_mission(tmp_path)
    again = config_of_public_record(public_record(mission))
    assert (again.arena, again.vehicles, again.goals, again.safety) == (mission.arena, mission.vehicles, mission.goals, mission.safety)
    assert again.console.publish and again.mocap.zenoh.user is None


def test_a_reader_drops_every_transport_section_and_nothing_else():
    record = {
        "mocap": {"zenoh": {"user": "u"}, "bodies": 1},
        "console": {"zenoh": {}, "operators": {}, "publish": True},
        "algorithm": {"name": "pso", "decentralised": {"zenoh": {"tls_cert": "gcs.pem"}, "loss": 0.1}},
    }
    readable = record
    for path in TRANSPORT_SECTIONS:
        readable = without_path(readable, path)
    assert readable == {"mocap": {"bodies": 1}, "console": {"publish": True}, "algorithm": {"name": "pso", "decentralised": {"loss": 0.1}}}
    assert record["algorithm"]["decentralised"]["zenoh"] == {"tls_cert": "gcs.pem"}  # the record itself is left as it was
