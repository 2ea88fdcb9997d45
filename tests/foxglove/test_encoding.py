"""The patched protobuf records and the plot metrics, against the SDK's own encoding and plain numpy."""

from __future__ import annotations

import math

import numpy as np
import pytest
from foxglove.messages import Color, Pose, PosesInFrame, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector3

from gcs.config.models import MissionConfig
from gcs.foxglove.metrics import min_separation_m
from gcs.foxglove.patch import PatchedRecords, PlaceholderNotFound, placeholders
from gcs.foxglove.scene import COMMAND_COLOURS, SceneEncoder, box_edges
from sim.kernel.neighbours import NEIGHBOUR_SEARCH_MIN_POINTS
from tests.foxglove.client import protobuf_class
from tests.foxglove.conftest import VEHICLE_IDS


def _sphere_update(position: tuple[float, float, float], colour: tuple[float, float, float, float]) -> bytes:
    x, y, z = position
    r, g, b, a = colour
    sphere = SpherePrimitive(
        pose=Pose(position=Vector3(x=x, y=y, z=z), orientation=Quaternion(w=1.0)),
        size=Vector3(x=0.2, y=0.2, z=0.2),
        color=Color(r=r, g=g, b=b, a=a),
    )
    return SceneUpdate(entities=[SceneEntity(frame_id="world", id="v", spheres=[sphere])]).encode()


def test_patched_records_are_the_bytes_the_sdk_writes_for_the_same_values() -> None:
    slots = placeholders(7)
    block = PatchedRecords([_sphere_update(tuple(slots[:3]), tuple(slots[3:]))] * 2, slots)
    values = np.array([[1.5, -2.25, 3.0, 0.2, 0.6, 1.0, 1.0], [4.0, 5.5, 0.75, 0.9, 0.1, 0.1, 0.5]])
    expected = b"".join(_sphere_update(tuple(row[:3]), tuple(row[3:])) for row in values)
    assert block.encode(values) == expected


def test_a_zero_written_into_a_slot_decodes_as_zero() -> None:
    slots = placeholders(7)
    block = PatchedRecords([_sphere_update(tuple(slots[:3]), tuple(slots[3:]))], slots)
    decoded = protobuf_class("foxglove.SceneUpdate", bytes(SceneUpdate.get_schema().data)).FromString(block.encode(np.zeros((1, 7))))
    sphere = decoded.entities[0].spheres[0]
    assert (sphere.pose.position.x, sphere.color.a, sphere.size.x) == (0.0, 0.0, 0.2)


def test_a_record_without_its_placeholder_is_refused() -> None:
    with pytest.raises(PlaceholderNotFound, match="record 1"):
        PatchedRecords([_sphere_update((7e11, 1.0, 1.0), (1.0, 1.0, 1.0, 1.0)), b"nothing here"], np.array([7e11]))
    block = PatchedRecords([_sphere_update((7e11, 1.0, 1.0), (1.0, 1.0, 1.0, 1.0))], np.array([7e11]))
    with pytest.raises(ValueError, match=r"expected shape \(1, 1\)"):
        block.encode(np.zeros((2, 1)))


def test_the_scene_colours_vehicles_by_command_and_hides_unknown_ones(mission_config: MissionConfig) -> None:
    encoder = SceneEncoder(mission_config)
    positions_m = np.array([[1.0, 2.0, 1.5], [3.0, 1.0, 2.0], [np.nan, 1.0, 1.0]])
    frame = encoder.encode(12.5, positions_m, np.array([0, 2, 0]), 0, np.array([np.nan] * 3))
    scene = protobuf_class("foxglove.SceneUpdate", bytes(SceneUpdate.get_schema().data)).FromString(frame.scene)
    entities = {entity.id: entity for entity in scene.entities}
    assert list(entities) == ["fence", "goal-1", "global-best", *VEHICLE_IDS]
    bravo = entities["bravo"].spheres[0].color
    assert (bravo.r, bravo.g, bravo.b, bravo.a) == tuple(COMMAND_COLOURS[2])
    assert entities["charlie"].spheres[0].color.a == 0.0 and entities["charlie"].texts[0].color.a == 0.0
    assert entities["global-best"].spheres[0].color.a == 0.0  # no best yet
    assert entities["alpha"].texts[0].pose.position.z > 1.5
    poses = protobuf_class("foxglove.PosesInFrame", bytes(PosesInFrame.get_schema().data)).FromString(frame.poses)
    assert (poses.timestamp.seconds, poses.timestamp.nanos) == (12, 500_000_000)
    assert frame.time_ns == 12_500_000_000
    header = PosesInFrame(timestamp=Timestamp(12, 500_000_000), frame_id="world").encode()
    assert frame.poses.startswith(header)


def test_the_fence_outline_has_the_twelve_edges_of_the_box() -> None:
    points = box_edges(np.zeros(3), np.array([2.0, 3.0, 4.0])).reshape(12, 2, 3)
    lengths = np.linalg.norm(points[:, 1] - points[:, 0], axis=-1)
    assert sorted(lengths.tolist()) == [2.0] * 4 + [3.0] * 4 + [4.0] * 4
    assert len({tuple(edge) for edge in np.sort(points, axis=1).reshape(12, 6).tolist()}) == 12  # no edge twice
    assert set(map(tuple, points.reshape(-1, 3).tolist())) == {(x, y, z) for x in (0.0, 2.0) for y in (0.0, 3.0) for z in (0.0, 4.0)}


def test_min_separation_of_small_and_large_swarms() -> None:
    assert math.isnan(min_separation_m(np.array([[0.0, 0.0, 1.0], [np.nan, 0.0, 0.0]]), 1.0))
    assert min_separation_m(np.array([[0.0, 0.0, 1.0], [np.nan, 0.0, 0.0], [0.0, 3.0, 5.0], [0.0, 0.0, 1.5]]), 1.0) == 0.5
    rng = np.random.default_rng(2)
    large = rng.uniform(0.0, 40.0, (NEIGHBOUR_SEARCH_MIN_POINTS + 44, 3))
    difference = large[:, None, :] - large[None, :, :]
    distances = np.sqrt((difference**2).sum(-1))[np.triu_indices(len(large), k=1)]
    assert min_separation_m(large, 5.0) == pytest.approx(distances.min(), rel=1e-12)
    assert min_separation_m(large * 1000.0, 5.0) == math.inf  # no pair within the search radius


def test_obstacles_are_drawn_as_cubes_and_cylinders_with_their_names(mission_config: MissionConfig) -> None:
    obstacles = [
        {"name": "pillar", "cylinder": {"center_m": [1.0, 1.0], "radius_m": 0.25, "z_min_m": 0.0, "z_max_m": 2.0}},
        {"box": {"min_m": [2.0, 0.5, 0.0], "max_m": [3.0, 1.5, 1.0]}},
    ]
    config = MissionConfig.model_validate({**mission_config.model_dump(), "obstacles": obstacles})
    frame = SceneEncoder(config).encode(1.0, np.zeros((3, 3)), np.zeros(3, dtype=int), 0, np.zeros(3))
    scene = protobuf_class("foxglove.SceneUpdate", bytes(SceneUpdate.get_schema().data)).FromString(frame.scene)
    entity = {entity.id: entity for entity in scene.entities}["obstacles"]
    (cylinder,) = entity.cylinders
    (cube,) = entity.cubes
    assert (cylinder.pose.position.x, cylinder.pose.position.z, cylinder.size.x, cylinder.size.z) == (1.0, 1.0, 0.5, 2.0)
    assert (cube.pose.position.x, cube.pose.position.y, cube.pose.position.z) == (2.5, 1.0, 0.5)
    assert (cube.size.x, cube.size.y, cube.size.z) == (1.0, 1.0, 1.0)
    assert [text.text for text in entity.texts] == ["pillar", "obstacles[1]"]
