"""One tick as Foxglove's well-known messages: a ``SceneUpdate`` and a ``PosesInFrame``.

The scene, all in the ``world`` frame (ENU metres):

- one entity per vehicle, its id the vehicle's id: a sphere (the body,
  coloured by the supervisor's command: blue fly, yellow hold, orange land,
  red stop), the id as a text label, and the downdraft column below it as a
  translucent cylinder (when the downdraft rule is on);
- ``fence``: the arena as a grey box outline and the geofence inside it;
- ``obstacles`` (with obstacles in the mission): each box as a translucent
  red cube and each cylinder as a translucent red cylinder, its name above it;
- ``goal-1`` ...: each goal as a sphere of its detection radius (green
  found, red searched now, grey later);
- ``global-best``: the swarm's best position so far, a small magenta sphere.

A vehicle whose position is unknown is drawn fully transparent at the
origin; its pose in ``PosesInFrame`` stays NaN. Entities have no lifetime
(they live until replaced) and carry no timestamp of their own: the
message's log time is the tick's time, and the entities are in the fixed
frame, so no transform lookup needs one. Every update carries the whole
scene, so a client that joins late or seeks in a log sees it all at once.

The vehicle, global-best and pose records are encoded once by the SDK and
their numbers patched per tick (:mod:`gcs.foxglove.patch`); only the goals'
colours are encoded again, when the goal being searched changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from foxglove.messages import (
    Color,
    CubePrimitive,
    CylinderPrimitive,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    PosesInFrame,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from gcs.config.models import MissionConfig
from gcs.config.obstacles import obstacle_set
from gcs.foxglove.patch import PatchedRecords, placeholders
from gcs.foxglove.topics import WORLD_FRAME

if TYPE_CHECKING:
    from gcs.log.records import TickRecord

COMMAND_COLOURS = np.array(
    [
        (0.20, 0.60, 1.00, 1.0),  # Command.FLY
        (1.00, 0.80, 0.10, 1.0),  # Command.HOLD
        (1.00, 0.45, 0.10, 1.0),  # Command.LAND
        (0.90, 0.10, 0.10, 1.0),  # Command.STOP
    ]
)
"""RGBA of a vehicle's sphere, indexed by :class:`gcs.safety.Command` value."""

MIN_BODY_DIAMETER_M = 0.12
"""Spheres are drawn at least this large, so a 5 cm vehicle stays visible."""
LABEL_ABOVE_M = 0.15
"""The id label floats this far above the body."""
COLUMN_ALPHA = 0.18
TEXT_ALPHA = 1.0

_IDENTITY = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
_FOUND = Color(r=0.15, g=0.80, b=0.30, a=0.8)
_CURRENT = Color(r=0.95, g=0.20, b=0.20, a=0.8)
_LATER = Color(r=0.60, g=0.60, b=0.60, a=0.4)
_ARENA = Color(r=0.70, g=0.70, b=0.70, a=1.0)
_GEOFENCE = Color(r=1.00, g=0.55, b=0.00, a=0.8)
_WHITE = Color(r=1.0, g=1.0, b=1.0, a=1.0)
_OBSTACLE = Color(r=0.85, g=0.15, b=0.15, a=0.35)

# slot columns of one vehicle's record
_SPHERE_XYZ = slice(0, 3)
_SPHERE_RGBA = slice(3, 7)
_TEXT_XYZ = slice(7, 10)
_TEXT_ALPHA = 10
_COLUMN_XYZ = slice(11, 14)
_COLUMN_ALPHA = 14


@dataclass(frozen=True)
class FoxgloveFrame:
    """One tick's encoded messages (protobuf bytes) and its log time."""

    time_ns: int
    scene: bytes
    poses: bytes


def time_ns(time_s: float) -> int:
    """``time_s`` as whole nanoseconds (0 for a time that is not finite and >= 0)."""
    return round(time_s * 1e9) if math.isfinite(time_s) and time_s >= 0 else 0


def _vector(values: np.ndarray) -> Vector3:
    x, y, z = (float(value) for value in values)
    return Vector3(x=x, y=y, z=z)


def _pose(values: np.ndarray) -> Pose:
    return Pose(position=_vector(values), orientation=_IDENTITY)


def box_edges(low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """(24, 3) the 12 edges of an axis-aligned box, two points each (a ``LINE_LIST``)."""
    bits = (np.arange(8)[:, None] >> np.arange(3)) & 1  # corner k has axis a at high when bit a of k is set
    corners = np.where(bits == 1, np.asarray(high, dtype=float), np.asarray(low, dtype=float))
    starts, axes = np.nonzero(bits == 0)  # an edge from each corner along each axis where it is low
    ends = starts | (1 << axes)
    return np.stack([corners[starts], corners[ends]], axis=1).reshape(-1, 3)


def _points(points_m: np.ndarray) -> list[Point3]:
    return [Point3(x=x, y=y, z=z) for x, y, z in np.asarray(points_m, dtype=float).tolist()]


class SceneEncoder:
    """Encodes the ticks of one mission (its vehicles in config order) as Foxglove messages."""

    def __init__(self, config: MissionConfig) -> None:
        self.vehicle_ids = tuple(vehicle.id for vehicle in config.vehicles)
        self._count = len(self.vehicle_ids)
        radii_m = np.array([vehicle.radius_m for vehicle in config.vehicles], dtype=float)
        self._label_lift_m = np.maximum(radii_m * 2.0, MIN_BODY_DIAMETER_M) / 2.0 + LABEL_ABOVE_M
        downdraft = config.safety.downdraft
        self._column_depth_m = downdraft.vertical_m if downdraft.enabled else None
        self._column_radius_m = downdraft.radius_m
        self._arena_low = np.array(config.arena.min_m, dtype=float)
        self._arena_high = np.array(config.arena.max_m, dtype=float)
        self._margin_m = config.safety.geofence_margin_m
        self._goals_m = np.array(config.goals.positions_m, dtype=float)
        self._goal_radius_m = config.goals.detection_radius_m
        self._obstacles = obstacle_set(config.obstacles)
        self._static: dict[int, bytes] = {}
        slot_count = 15 if self._column_depth_m is not None else 11
        self._slots = placeholders(slot_count)
        self._vehicles = PatchedRecords(
            [
                self._vehicle_record(vehicle_id, radius_m, self._slots)
                for vehicle_id, radius_m in zip(self.vehicle_ids, radii_m, strict=True)
            ],
            self._slots,
        )
        best_slots = placeholders(4, base=8.0e11)
        self._best = PatchedRecords([self._best_record(best_slots)], best_slots)
        pose_slots = placeholders(3, base=9.0e11)
        pose_record = PosesInFrame(poses=[_pose(pose_slots)]).encode()
        self._poses = PatchedRecords([pose_record] * self._count, pose_slots)

    # -- records, encoded once -------------------------------------------------

    def _vehicle_record(self, vehicle_id: str, radius_m: float, slots: np.ndarray) -> bytes:
        diameter_m = max(2.0 * radius_m, MIN_BODY_DIAMETER_M)
        r, g, b, a = (float(value) for value in slots[_SPHERE_RGBA])
        cylinders = []
        if self._column_depth_m is not None:
            radius = self._column_radius_m
            cylinders.append(
                CylinderPrimitive(
                    pose=_pose(slots[_COLUMN_XYZ]),
                    size=Vector3(x=2.0 * radius, y=2.0 * radius, z=self._column_depth_m),
                    bottom_scale=1.0,
                    top_scale=1.0,
                    color=Color(r=1.0, g=0.55, b=0.0, a=float(slots[_COLUMN_ALPHA])),
                )
            )
        entity = SceneEntity(
            frame_id=WORLD_FRAME,
            id=vehicle_id,
            spheres=[
                SpherePrimitive(
                    pose=_pose(slots[_SPHERE_XYZ]),
                    size=Vector3(x=diameter_m, y=diameter_m, z=diameter_m),
                    color=Color(r=r, g=g, b=b, a=a),
                )
            ],
            cylinders=cylinders,
            texts=[
                TextPrimitive(
                    pose=_pose(slots[_TEXT_XYZ]),
                    billboard=True,
                    font_size=14.0,
                    scale_invariant=True,
                    color=Color(r=1.0, g=1.0, b=1.0, a=float(slots[_TEXT_ALPHA])),
                    text=vehicle_id,
                )
            ],
        )
        return SceneUpdate(entities=[entity]).encode()

    def _best_record(self, slots: np.ndarray) -> bytes:
        entity = SceneEntity(
            frame_id=WORLD_FRAME,
            id="global-best",
            spheres=[
                SpherePrimitive(
                    pose=_pose(slots[:3]),
                    size=Vector3(x=0.1, y=0.1, z=0.1),
                    color=Color(r=0.9, g=0.2, b=0.9, a=float(slots[3])),
                )
            ],
        )
        return SceneUpdate(entities=[entity]).encode()

    def _static_scene(self, goal_index: int) -> bytes:
        """The fence and the goals, coloured for ``goal_index`` (cached per goal index)."""
        cached = self._static.get(goal_index)
        if cached is not None:
            return cached
        margin = np.full(3, self._margin_m)
        fence = SceneEntity(
            frame_id=WORLD_FRAME,
            id="fence",
            lines=[
                LinePrimitive(
                    type=LinePrimitiveLineType.LineList,
                    pose=_pose(np.zeros(3)),
                    thickness=0.03,
                    points=_points(box_edges(self._arena_low, self._arena_high)),
                    color=_ARENA,
                ),
                LinePrimitive(
                    type=LinePrimitiveLineType.LineList,
                    pose=_pose(np.zeros(3)),
                    thickness=0.015,
                    points=_points(box_edges(self._arena_low + margin, self._arena_high - margin)),
                    color=_GEOFENCE,
                ),
            ],
        )
        diameter_m = 2.0 * self._goal_radius_m
        goals = [
            SceneEntity(
                frame_id=WORLD_FRAME,
                id=f"goal-{index + 1}",
                spheres=[
                    SpherePrimitive(
                        pose=_pose(position_m),
                        size=Vector3(x=diameter_m, y=diameter_m, z=diameter_m),
                        color=_FOUND if index < goal_index else _CURRENT if index == goal_index else _LATER,
                    )
                ],
                texts=[
                    TextPrimitive(
                        pose=_pose(position_m + np.array([0.0, 0.0, self._goal_radius_m + LABEL_ABOVE_M])),
                        billboard=True,
                        font_size=14.0,
                        scale_invariant=True,
                        color=_WHITE,
                        text=f"goal {index + 1}",
                    )
                ],
            )
            for index, position_m in enumerate(self._goals_m)
        ]
        obstacles = [self._obstacle_entity()] if len(self._obstacles) else []
        encoded = SceneUpdate(entities=[fence, *obstacles, *goals]).encode()
        self._static[goal_index] = encoded
        return encoded

    def _obstacle_entity(self) -> SceneEntity:
        """Every obstacle: boxes as cubes, cylinders as cylinders, each named by a label above it."""
        obstacles = self._obstacles
        size_m = 2.0 * obstacles.half_extent_m
        cubes, cylinders = [], []
        for centre, size, is_cylinder in zip(obstacles.centre_m, size_m, obstacles.cylinder.tolist(), strict=True):
            extent = Vector3(x=float(size[0]), y=float(size[1]), z=float(size[2]))
            if is_cylinder:
                cylinders.append(CylinderPrimitive(pose=_pose(centre), size=extent, bottom_scale=1.0, top_scale=1.0, color=_OBSTACLE))
            else:
                cubes.append(CubePrimitive(pose=_pose(centre), size=extent, color=_OBSTACLE))
        tops = obstacles.centre_m + np.column_stack([np.zeros((len(obstacles), 2)), obstacles.half_extent_m[:, 2] + LABEL_ABOVE_M])
        texts = [
            TextPrimitive(pose=_pose(top), billboard=True, font_size=12.0, scale_invariant=True, color=_WHITE, text=name)
            for top, name in zip(tops, obstacles.names, strict=True)
        ]
        return SceneEntity(frame_id=WORLD_FRAME, id="obstacles", cubes=cubes, cylinders=cylinders, texts=texts)

    # -- per tick ----------------------------------------------------------------

    def vehicle_values(self, positions_m: np.ndarray, commands: np.ndarray) -> np.ndarray:
        """(N, K) the numbers of every vehicle's record this tick."""
        positions_m = np.asarray(positions_m, dtype=float)
        known = np.all(np.isfinite(positions_m), axis=-1)
        shown = np.where(known[:, None], positions_m, 0.0)
        values = np.empty((self._count, len(self._slots)))
        values[:, _SPHERE_XYZ] = shown
        colours = COMMAND_COLOURS[np.clip(np.asarray(commands, dtype=np.int64), 0, len(COMMAND_COLOURS) - 1)]
        colours[:, 3] = np.where(known, colours[:, 3], 0.0)
        values[:, _SPHERE_RGBA] = colours
        values[:, _TEXT_XYZ] = shown
        values[:, _TEXT_XYZ.stop - 1] += self._label_lift_m
        values[:, _TEXT_ALPHA] = np.where(known, TEXT_ALPHA, 0.0)
        if self._column_depth_m is not None:
            values[:, _COLUMN_XYZ] = shown
            values[:, _COLUMN_XYZ.stop - 1] -= self._column_depth_m / 2.0
            values[:, _COLUMN_ALPHA] = np.where(known, COLUMN_ALPHA, 0.0)
        return values

    def encode(
        self,
        time_s: float,
        positions_m: np.ndarray,
        commands: np.ndarray,
        goal_index: int,
        global_best_position_m: np.ndarray,
    ) -> FoxgloveFrame:
        """One tick's scene and poses; arrays in the order of :attr:`vehicle_ids`."""
        best = np.asarray(global_best_position_m, dtype=float)
        best_known = bool(np.all(np.isfinite(best)))
        best_values = np.append(np.where(best_known, best, 0.0), 1.0 if best_known else 0.0)[None, :]
        scene = b"".join(
            (
                self._static_scene(int(goal_index)),
                self._best.encode(best_values),
                self._vehicles.encode(self.vehicle_values(positions_m, commands)),
            )
        )
        stamp = Timestamp.from_epoch_secs(time_s) if math.isfinite(time_s) and time_s >= 0 else Timestamp(0, 0)
        header = PosesInFrame(timestamp=stamp, frame_id=WORLD_FRAME).encode()
        poses = header + self._poses.encode(np.asarray(positions_m, dtype=float))
        return FoxgloveFrame(time_ns(time_s), scene, poses)

    def encode_tick(self, record: TickRecord) -> FoxgloveFrame:
        """:meth:`encode` of one flight-log tick record."""
        if record.vehicle_ids != self.vehicle_ids:
            raise ValueError(f"tick vehicles {record.vehicle_ids} are not the mission's {self.vehicle_ids}")
        return self.encode(record.time_s, record.positions_m, record.commands, record.goal_index, record.global_best_position_m)
