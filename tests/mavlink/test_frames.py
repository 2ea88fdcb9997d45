"""ENU <-> NED: the driver's one conversion module, and the SITL's own, agree with the definitions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from drivers.mavlink import frames
from drivers.mavlink.flavours import ARDUPILOT, PX4, ModeKind
from sim.sitl.mavlink import frames as sitl_frames
from sim.sitl.mavlink.modes import ARDUCOPTER_MODES, PX4_MODES, Behaviour

finite = st.floats(min_value=-1e4, max_value=1e4, allow_nan=False)
vectors = arrays(np.float64, (5, 3), elements=finite)


def rotation_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_enu_to_ned_swaps_east_north_and_flips_up() -> None:
    assert frames.enu_to_ned(np.array([1.0, 2.0, 3.0])).tolist() == [2.0, 1.0, -3.0]
    assert frames.ned_to_enu(np.array([2.0, 1.0, -3.0])).tolist() == [1.0, 2.0, 3.0]
    east, north, up = np.eye(3)
    assert frames.enu_to_ned(north).tolist() == [1.0, 0.0, 0.0]
    assert frames.enu_to_ned(east).tolist() == [0.0, 1.0, 0.0]
    assert frames.enu_to_ned(up).tolist() == [0.0, 0.0, -1.0]


@settings(deadline=None)  # a busy machine can take longer than 200 ms for one example
@given(vectors)
def test_round_trips_and_both_sides_agree(vectors_enu: np.ndarray) -> None:
    assert np.array_equal(frames.ned_to_enu(frames.enu_to_ned(vectors_enu)), vectors_enu)
    assert np.array_equal(frames.enu_to_ned(vectors_enu), sitl_frames.enu_to_ned(vectors_enu))
    assert np.array_equal(frames.ned_to_enu(vectors_enu), sitl_frames.ned_to_enu(vectors_enu))
    assert frames.enu_to_ned(vectors_enu).shape == (5, 3)


@settings(deadline=None)
@given(vectors, arrays(np.float64, 3, elements=finite))
def test_local_frame_is_offset_by_the_origin(positions_enu: np.ndarray, origin_enu: np.ndarray) -> None:
    local = frames.world_to_local_ned(positions_enu, origin_enu)
    assert np.allclose(frames.local_ned_to_world(local, origin_enu), positions_enu, atol=1e-9)
    assert np.allclose(local, frames.enu_to_ned(positions_enu - origin_enu))


def test_level_attitudes_map_nose_directions() -> None:
    nose_north_ned = np.array([1.0, 0.0, 0.0, 0.0])
    body_to_enu = rotation_matrix(frames.attitude_ned_to_enu(nose_north_ned))
    assert np.allclose(body_to_enu @ [1, 0, 0], [0, 1, 0])  # forward: north
    assert np.allclose(body_to_enu @ [0, 1, 0], [-1, 0, 0])  # left: west
    assert np.allclose(body_to_enu @ [0, 0, 1], [0, 0, 1])  # up: up
    nose_east_ned = frames.euler_to_quaternion(0.0, 0.0, math.pi / 2)
    q_enu = frames.attitude_ned_to_enu(nose_east_ned)
    assert np.allclose(np.abs(q_enu), [1.0, 0.0, 0.0, 0.0], atol=1e-12)  # ENU yaw 0 faces east


@settings(max_examples=50, deadline=None)
@given(st.floats(-1.5, 1.5), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
def test_attitude_round_trip_and_euler(roll: float, pitch: float, yaw: float) -> None:
    q_ned = frames.euler_to_quaternion(roll, pitch, yaw)
    assert frames.quaternion_to_euler(q_ned) == pytest.approx((roll, pitch, yaw), abs=1e-9)
    q_enu = frames.attitude_ned_to_enu(q_ned)
    back = frames.attitude_enu_to_ned(q_enu)
    assert np.allclose(rotation_matrix(back), rotation_matrix(q_ned), atol=1e-9)
    ned_to_enu = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1]])
    frd_to_flu = np.diag([1, -1, -1])
    assert np.allclose(rotation_matrix(q_enu), ned_to_enu @ rotation_matrix(q_ned) @ frd_to_flu, atol=1e-9)


def test_driver_and_sitl_agree_on_every_mode() -> None:
    kinds = {
        Behaviour.MANUAL: ModeKind.MANUAL,
        Behaviour.HOLD: ModeKind.HOLD,
        Behaviour.OFFBOARD: ModeKind.OFFBOARD,
        Behaviour.LAND: ModeKind.LAND,
        Behaviour.TAKEOFF: ModeKind.TAKEOFF,
        Behaviour.RETURN: ModeKind.RETURN,
        Behaviour.MISSION: ModeKind.MISSION,
    }
    for flavour, modes in ((PX4, PX4_MODES), (ARDUPILOT, ARDUCOPTER_MODES)):
        for mode in modes:
            decoded = flavour.decode_mode(mode.custom_mode)
            assert decoded.name == mode.name and decoded.kind is kinds[mode.behaviour], mode
    assert PX4.decode_mode(PX4.offboard_custom).name == "OFFBOARD" and PX4.set_mode_params(PX4.hold_custom) == (1.0, 4.0, 3.0)
    assert ARDUPILOT.set_mode_params(ARDUPILOT.offboard_custom) == (1.0, 4.0, 0.0)
    assert PX4.decode_mode(123).kind is ModeKind.UNKNOWN
