"""CSV export of any MCAP file: flattening, JSON and protobuf topics, topics that cannot be decoded."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.writer import Writer

from gcs.log.export import csv_name, export_csv, flatten
from gcs.log.raw import scan_mcap


def test_flatten_keys_objects_by_id_and_lists_by_position() -> None:
    value = {"t": 1.5, "vehicles": [{"id": "a", "p": {"x": 1}}, {"id": "b", "p": {"x": None}}], "goal": [3, 4], "ok": True}
    assert dict(flatten(value)) == {"t": 1.5, "vehicles.a.p.x": 1, "vehicles.b.p.x": None, "goal.0": 3, "goal.1": 4, "ok": True}
    assert dict(flatten([{"id": "a"}, {"id": "a"}])) == {"0.id": "a", "1.id": "a"}  # repeated ids: by position
    assert dict(flatten(7)) == {"value": 7}


def test_csv_names_are_safe_and_unique() -> None:
    taken: set[str] = set()
    assert csv_name("/flysafe/tick", taken) == "flysafe_tick.csv"
    assert csv_name("flysafe/tick", taken) == "flysafe_tick_2.csv"
    assert csv_name("/", taken) == "topic.csv"


def _pose_schema() -> tuple[bytes, type]:
    file = descriptor_pb2.FileDescriptorProto(name="test_pose.proto", package="test", syntax="proto3")
    message = file.message_type.add(name="Pose")
    message.field.add(name="x_m", number=1, type=descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE)
    message.field.add(name="name", number=2, type=descriptor_pb2.FieldDescriptorProto.TYPE_STRING)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(file)
    return descriptor_pb2.FileDescriptorSet(file=[file]).SerializeToString(), message_factory.GetMessageClass(
        pool.FindMessageTypeByName("test.Pose")
    )


def write_mixed_mcap(path: Path) -> None:
    schema_data, pose_class = _pose_schema()
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start()
        json_schema = writer.register_schema(name="demo.Value", encoding="jsonschema", data=b"{}")
        json_channel = writer.register_channel(topic="/demo/json", message_encoding="json", schema_id=json_schema)
        pose_schema = writer.register_schema(name="test.Pose", encoding="protobuf", data=schema_data)
        pose_channel = writer.register_channel(topic="/demo/pose", message_encoding="protobuf", schema_id=pose_schema)
        cdr_schema = writer.register_schema(name="x/msg/Y", encoding="ros2msg", data=b"float64 y")
        cdr_channel = writer.register_channel(topic="/demo/cdr", message_encoding="cdr", schema_id=cdr_schema)
        for step in range(3):
            time_ns = step * 500_000_000
            writer.add_message(json_channel, time_ns, json.dumps({"step": step, "v": {"x": step / 2}}).encode(), time_ns)
            writer.add_message(pose_channel, time_ns, pose_class(x_m=step + 0.25, name=f"cf{step}").SerializeToString(), time_ns)
            writer.add_message(cdr_channel, time_ns, b"\x00\x01", time_ns)
        writer.add_message(json_channel, 2_000_000_000, b"{not json", 2_000_000_000)
        writer.finish()


def test_export_decodes_json_and_protobuf_and_names_what_it_cannot(tmp_path: Path) -> None:
    path = tmp_path / "mixed.mcap"
    write_mixed_mcap(path)
    scan = scan_mcap(path)
    assert scan.complete and scan.topic_counts() == {"/demo/json": 4, "/demo/pose": 3, "/demo/cdr": 3}
    result = export_csv(scan, tmp_path / "csv")
    assert [(item.topic, item.rows) for item in result.files] == [("/demo/json", 3), ("/demo/pose", 3)]
    assert result.undecodable == 1
    assert "'cdr'" in result.skipped_topics["/demo/cdr"]
    with open(tmp_path / "csv" / "demo_pose.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [(row["log_time_s"], row["x_m"], row["name"]) for row in rows] == [
        ("0.000000000", "0.25", "cf0"),
        ("0.500000000", "1.25", "cf1"),
        ("1.000000000", "2.25", "cf2"),
    ]
    with open(tmp_path / "csv" / "demo_json.csv", newline="") as handle:
        assert [row["v.x"] for row in csv.DictReader(handle)] == ["0.0", "0.5", "1.0"]
