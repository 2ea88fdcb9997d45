"""Obstacle geometry (signed distance, normals) and the obstacle field of FFPSO-LIN / FFPSO-GRAV."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from gcs.obstacles import Box, Cylinder, ObstacleSet
from gcs.swarm.mix import AlgorithmMix
from gcs.swarm.obstacle_field import obstacle_field
from gcs.swarm.params import SIMULATION_PRESET, AlgorithmName
from gcs.swarm.update import next_velocity

BOX = Box("box", (1.0, 2.0, 0.0), (2.0, 4.0, 1.5))
CYLINDER = Cylinder("pillar", (4.0, 1.0), 0.5, 0.5, 3.0)
OBSTACLES = ObstacleSet.of([BOX, CYLINDER])


def reference_distance(points):
    """Distances by the nearest surface point, computed another way: clamping per shape."""
    box_low, box_high = np.array(BOX.min_m), np.array(BOX.max_m)
    nearest = np.clip(points, box_low, box_high)
    outside = np.linalg.norm(points - nearest, axis=-1)
    inside = np.min(np.concatenate([points - box_low, box_high - points], axis=-1), axis=-1)
    box = np.where(outside > 0, outside, -inside)
    horizontal = points[:, :2] - np.array(CYLINDER.center_m)
    radial = np.linalg.norm(horizontal, axis=-1)
    radial_out = np.maximum(radial - CYLINDER.radius_m, 0.0)
    z_out = np.maximum(np.maximum(CYLINDER.z_min_m - points[:, 2], points[:, 2] - CYLINDER.z_max_m), 0.0)
    cylinder_out = np.hypot(radial_out, z_out)
    cylinder_in = np.minimum(CYLINDER.radius_m - radial, np.minimum(points[:, 2] - CYLINDER.z_min_m, CYLINDER.z_max_m - points[:, 2]))
    cylinder = np.where(cylinder_out > 0, cylinder_out, -cylinder_in)
    return np.stack([box, cylinder], axis=-1)


def test_signed_distances_match_the_nearest_surface_point():
    points = np.random.default_rng(3).uniform([-1, -1, -1], [6, 6, 4], (2000, 3))
    np.testing.assert_allclose(OBSTACLES.signed_distance_m(points), reference_distance(points), atol=1e-12)
    np.testing.assert_allclose(OBSTACLES.inflated(0.2).signed_distance_m(points), reference_distance(points) - 0.2, atol=1e-12)


def test_normals_are_unit_and_point_where_the_distance_grows():
    points = np.random.default_rng(4).uniform([-1, -1, -1], [6, 6, 4], (500, 3))
    distance, normal = OBSTACLES.distance_and_normal(points)
    np.testing.assert_allclose(np.linalg.norm(normal, axis=-1), 1.0)
    step = 1e-6
    for index in range(len(OBSTACLES)):
        ahead = OBSTACLES.signed_distance_m(points + step * normal[:, index])[:, index]
        assert np.all(ahead - distance[:, index] >= step * (1 - 1e-3)), "along its normal the distance grows at the full rate"


def test_inside_and_shapes_of_batches():
    assert OBSTACLES.containing((1.5, 3.0, 1.0)) == [0]
    assert OBSTACLES.containing((4.0, 1.0, 0.2)) == []  # under the raised pillar
    batch = np.zeros((4, 7, 3))
    distance, normal = OBSTACLES.distance_and_normal(batch)
    assert distance.shape == (4, 7, 2) and normal.shape == (4, 7, 2, 3)
    assert ObstacleSet.of([]).inside(batch).shape == (4, 7)


@pytest.mark.parametrize("algorithm", [AlgorithmName.FFPSO_LIN, AlgorithmName.FFPSO_GRAV])
def test_the_field_pushes_along_the_normal_within_the_safety_distance_only(algorithm):
    params = SIMULATION_PRESET
    grav = algorithm is AlgorithmName.FFPSO_GRAV
    near = np.array([[0.7, 3.0, 1.0]])  # 0.3 m west of the box
    far = np.array([[0.5, 3.0, 1.0]])  # 0.5 m west: beyond S = 0.4 m
    field = obstacle_field(near, ObstacleSet.of([BOX]), params, grav)
    expected = 0.3**-params.p if grav else params.safety_distance_m - 0.3
    np.testing.assert_allclose(field, [[-expected, 0.0, 0.0]])
    np.testing.assert_allclose(obstacle_field(far, ObstacleSet.of([BOX]), params, grav), 0.0)


def test_the_grav_field_is_capped_at_and_inside_the_surface():
    params = SIMULATION_PRESET
    inside = np.array([[1.1, 3.0, 1.0]])
    field = obstacle_field(inside, ObstacleSet.of([BOX]), params, True)
    np.testing.assert_allclose(field, [[-(params.grav_min_gap_m**-params.p), 0.0, 0.0]])


def _update(algorithm, position, obstacles, params=SIMULATION_PRESET, velocity=None):
    rng = np.random.default_rng(5)
    velocity = np.random.default_rng(1).uniform(-1, 1, position.shape) if velocity is None else velocity
    best = position + 0.3
    global_best = position.mean(axis=-2) + 1.0
    return next_velocity(algorithm, velocity, position, best, global_best, params, rng, obstacles=obstacles)


@pytest.mark.parametrize("algorithm", list(AlgorithmName))
def test_no_obstacles_leave_every_update_bit_for_bit_unchanged(algorithm):
    position = np.random.default_rng(2).uniform(0, 5, (6, 3))
    without = _update(algorithm, position, None)
    assert np.array_equal(without, _update(algorithm, position, ObstacleSet.of([])))
    with_far_obstacle = _update(algorithm, position, ObstacleSet.of([Box("far", (50, 50, 50), (51, 51, 51))]))
    assert np.array_equal(without, with_far_obstacle)


def test_pso_and_pso_ca_get_no_field_and_ffpso_does():
    position = np.array([[0.7, 3.0, 1.0], [3.0, 0.0, 2.0]])
    for algorithm in (AlgorithmName.PSO, AlgorithmName.PSO_CA):
        assert np.array_equal(_update(algorithm, position, None), _update(algorithm, position, OBSTACLES))
    for algorithm in (AlgorithmName.FFPSO_LIN, AlgorithmName.FFPSO_GRAV):
        assert not np.array_equal(_update(algorithm, position, None), _update(algorithm, position, OBSTACLES))


def test_a_mixed_batch_gives_each_swarm_its_own_algorithms_obstacle_field():
    algorithms = list(AlgorithmName)
    position = np.random.default_rng(8).uniform(0.5, 2.5, (len(algorithms), 5, 3))
    params = SIMULATION_PRESET.with_changes(theta1=0.0, theta2=0.0)  # no random terms: each swarm alone draws other numbers
    velocity = np.random.default_rng(9).uniform(-1, 1, position.shape)
    mixed = _update(AlgorithmMix.of(algorithms, [1] * len(algorithms)), position, OBSTACLES, params, velocity)
    for index, algorithm in enumerate(algorithms):
        alone = _update(algorithm, position[index : index + 1], OBSTACLES, params, velocity[index : index + 1])
        np.testing.assert_allclose(mixed[index], alone[0], atol=1e-12)


points = hnp.arrays(float, (3,), elements=st.floats(-2.0, 7.0, allow_nan=False))


@settings(max_examples=200, deadline=None, derandomize=True)
@given(points, points, st.floats(0.0, 0.5))
def test_the_signed_distance_is_convex_along_its_normal_and_1_lipschitz(x, y, clearance_m):
    """What the supervisor's rule rests on: d(y) >= d(x) + n(x) . (y - x), and |d(x) - d(y)| <= |x - y|."""
    obstacles = OBSTACLES.inflated(clearance_m)
    distance_x, normal_x = obstacles.distance_and_normal(x)
    distance_y = obstacles.signed_distance_m(y)
    assert np.all(distance_y >= distance_x + normal_x @ (y - x) - 1e-9)
    assert np.all(np.abs(distance_y - distance_x) <= np.linalg.norm(y - x) + 1e-9)
