"""plan_landing_spots: every vehicle lands on a clear spot; a vehicle already clear keeps its own."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gcs.config.models import ArenaConfig, SafetyConfig
from gcs.obstacles import Box, Cylinder, ObstacleSet
from gcs.safety import SafetyInputError
from gcs.safety.geofence import Geofence
from gcs.safety.landing_spots import NoClearSpot, SpotReason, plan_landing_spots

FENCE = Geofence.from_config(ArenaConfig(min_m=(0.0, 0.0, 0.0), max_m=(6.0, 6.0, 3.0)), SafetyConfig())  # x, y within 0.2 .. 5.8 m
CLEARANCE_M = 0.4
CRATE = Box("crate", (2.0, 2.0, 0.0), (3.0, 3.0, 0.5))
PILLAR = Cylinder("pillar", (4.5, 4.5), 0.3, 0.0, 3.0)
OBSTACLES = ObstacleSet.of([CRATE, PILLAR])
GROWN_M = 0.2  # a vehicle's radius plus the obstacle margin


def _plan(positions, grounded=None, hovering=None, obstacles=None, **options):
    positions = np.array(positions, dtype=float)
    ids = [f"v{index}" for index in range(len(positions))]
    return plan_landing_spots(
        positions, ids, fence=FENCE, clearance_m=CLEARANCE_M, grounded_m=grounded, hovering_m=hovering,
        obstacles=obstacles, obstacle_clearance_m=GROWN_M, **options,
    )  # fmt: skip


def _distance(a, b):
    return float(np.hypot(*(np.asarray(a, dtype=float)[:2] - np.asarray(b, dtype=float)[:2])))


def test_vehicles_already_clear_keep_their_spots_and_nothing_moves():
    plan = _plan([[1.0, 1.0, 1.0], [1.0, 2.0, 1.0], [5.0, 1.0, 1.5]], grounded=[[3.0, 5.0, 0.0]], obstacles=OBSTACLES)
    assert not plan.moved.any()
    assert plan.reasons == (SpotReason.CLEAR,) * 3
    assert np.array_equal(plan.spots_xy_m, [[1.0, 1.0], [1.0, 2.0], [5.0, 1.0]])


def test_the_upper_of_a_stack_keeps_its_spot_only_while_the_lower_is_in_the_air():
    stack = [[1.0, 1.0, 1.0], [1.0, 1.05, 2.3]]
    both = _plan(stack)
    assert both.moved.tolist() == [False, True], "of two conflicting spots the lower vehicle's is kept"
    assert both.reasons[1] is SpotReason.OTHER_SPOT
    upper_later = _plan([stack[1]], grounded=[[1.0, 1.0, 0.0]])  # the lower one has landed
    assert upper_later.moved.tolist() == [True] and upper_later.reasons == (SpotReason.GROUNDED_VEHICLE,)
    assert _distance(upper_later.spots_xy_m[0], (1.0, 1.0)) > CLEARANCE_M
    assert _distance(upper_later.spots_xy_m[0], stack[1]) < CLEARANCE_M + 0.2, "the nearest clear spot, not any"


def test_a_vehicle_above_a_low_box_is_moved_out_of_its_grown_footprint_to_the_nearest_side():
    plan = _plan([[2.9, 2.5, 1.2]], obstacles=OBSTACLES)
    assert plan.reasons == (SpotReason.OBSTACLE,)
    spot = plan.spots_xy_m[0]
    assert spot[0] >= 3.0 + GROWN_M - 1e-9 and abs(spot[1] - 2.5) < 1e-9, "out through the nearest face, east"
    assert spot[0] - 2.9 < 0.5


def test_a_vehicle_outside_the_fence_lands_inside_it():
    plan = _plan([[0.1, 3.0, 1.0]])
    assert plan.reasons == (SpotReason.OUTSIDE_FENCE,)
    assert FENCE.low_m[0] <= plan.spots_xy_m[0, 0] <= FENCE.high_m[0]


def test_a_moved_spot_keeps_clear_of_the_vehicles_still_hovering_and_of_the_margin():
    hovering = [[1.5, 1.0, 2.0]]  # where the nearest spot east would be
    plan = _plan([[1.0, 1.0, 1.0]], grounded=[[1.0, 1.0, 0.0]], hovering=hovering, move_margin_m=0.05)
    spot = plan.spots_xy_m[0]
    assert _distance(spot, (1.0, 1.0)) > CLEARANCE_M + 0.05
    assert _distance(spot, hovering[0]) > CLEARANCE_M + 0.05


def test_a_spot_behind_a_wall_is_not_chosen_when_the_way_there_goes_through_it():
    wall = Box("wall", (1.0, 0.0, 0.0), (1.2, 6.0, 3.0))  # full height: no way over it
    crate = Box("crate", (1.4, 2.0, 0.0), (3.0, 4.0, 0.5))  # low, right beside the wall, under the vehicle
    plan = _plan([[1.5, 3.0, 1.0]], obstacles=ObstacleSet.of([wall, crate]))
    spot = plan.spots_xy_m[0]
    assert plan.reasons == (SpotReason.OBSTACLE,)
    assert spot[0] > 1.2 + GROWN_M, "the floor just west of the wall is nearer, but the way there goes through the wall"
    assert abs(spot[1] - 3.0) > 1.0 + GROWN_M, "out of the crate's footprint to the north or south instead"


def test_a_full_fence_raises_naming_the_vehicle():
    small = Geofence.from_config(ArenaConfig(min_m=(0.0, 0.0, 0.0), max_m=(1.0, 1.0, 2.0)), SafetyConfig())
    with pytest.raises(NoClearSpot, match="v0: no clear landing spot within the geofence") as caught:
        plan_landing_spots(np.array([[0.5, 0.5, 1.0]]), ["v0"], fence=small, clearance_m=CLEARANCE_M, grounded_m=[[0.5, 0.5, 0.0]])
    assert caught.value.vehicle_id == "v0" and caught.value.reason is SpotReason.GROUNDED_VEHICLE


def test_bad_inputs_are_named():
    with pytest.raises(SafetyInputError, match="positions_m must have shape"):
        plan_landing_spots(np.zeros((2, 2)), ["a", "b"], fence=FENCE, clearance_m=CLEARANCE_M)
    with pytest.raises(SafetyInputError, match="positions_m must be finite"):
        plan_landing_spots(np.array([[np.nan, 1.0, 1.0]]), ["a"], fence=FENCE, clearance_m=CLEARANCE_M)
    with pytest.raises(SafetyInputError, match="clearance_m must be a positive"):
        plan_landing_spots(np.ones((1, 3)), ["a"], fence=FENCE, clearance_m=0.0)
    with pytest.raises(SafetyInputError, match="1 vehicle ids for 2 positions"):
        plan_landing_spots(np.ones((2, 3)), ["a"], fence=FENCE, clearance_m=CLEARANCE_M)


_points = st.lists(
    st.tuples(st.floats(0.3, 5.7), st.floats(0.3, 5.7), st.floats(0.5, 2.8)),
    min_size=1,
    max_size=7,
)


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(airborne=_points, grounded=st.lists(st.tuples(st.floats(0.0, 6.0), st.floats(0.0, 6.0)), max_size=5), with_obstacles=st.booleans())
def test_every_spot_is_clear_inside_the_fence_and_apart_and_a_clear_vehicle_keeps_its_own(airborne, grounded, with_obstacles):
    positions = np.array(airborne)
    grounded_xy = np.array(grounded, dtype=float).reshape(-1, 2)
    obstacles = OBSTACLES if with_obstacles else None
    plan = _plan(positions, grounded=grounded_xy, obstacles=obstacles)
    spots = plan.spots_xy_m
    assert np.all(spots >= FENCE.low_m[:2]) and np.all(spots <= FENCE.high_m[:2])
    if obstacles is not None:
        assert not obstacles.inflated(GROWN_M).covers_xy(spots).any(), "outside every grown footprint"
    apart = np.hypot(*(spots[:, None, :] - spots[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(apart, np.inf)
    assert apart.min() > CLEARANCE_M, "every two spots farther apart than the clearance"
    if grounded_xy.size:
        to_ground = np.hypot(*(spots[:, None, :] - grounded_xy[None, :, :]).transpose(2, 0, 1))
        assert to_ground.min() > CLEARANCE_M, "and than the clearance from every vehicle on the ground"
    # a vehicle clear of everything (fence, footprints, the ground, every other vehicle) keeps its own spot
    own = positions[:, :2]
    clear = np.all((own >= FENCE.low_m[:2]) & (own <= FENCE.high_m[:2]), axis=1)
    if obstacles is not None:
        clear &= ~obstacles.inflated(GROWN_M).covers_xy(own).any(axis=-1)
    others = np.hypot(*(own[:, None, :] - own[None, :, :]).transpose(2, 0, 1))
    np.fill_diagonal(others, np.inf)
    clear &= others.min(axis=1) > CLEARANCE_M
    if grounded_xy.size:
        clear &= np.hypot(*(own[:, None, :] - grounded_xy[None, :, :]).transpose(2, 0, 1)).min(axis=1) > CLEARANCE_M
    assert not plan.moved[clear].any()
    assert np.array_equal(spots[~plan.moved], own[~plan.moved]), "a spot kept is the vehicle's own"
