"""Single-view occlusion of the open gripper (gpnet.grasp.occlusion): the ball-query op
against its naive twin, the shadow geometry of a wall, the far pad of a grasp seen across
the object, and the inference filter that uses it."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gpnet.grasp import Grasps
from gpnet.grasp.collision import gripper_boxes
from gpnet.grasp.occlusion import (
    box_grid,
    gripper_sample_points,
    occluded_fraction,
    occluded_points,
    occluded_points_naive,
)
from gpnet.gripper import load_gripper

SPEC = load_gripper()
CAMERA = np.array([0.5, 0.0, 0.1])  # looking along world −X at objects near the origin


def wall(x: float, half: float = 0.05, spacing: float = 0.002, z0: float = 0.1) -> np.ndarray:
    """A square of points in the plane ``x = const`` facing the camera, centred at (x, 0, z0)."""
    axis = np.arange(-half, half + 1e-9, spacing)
    y, z = np.meshgrid(axis, axis + z0, indexing="ij")
    return np.stack([np.full(y.size, x), y.ravel(), z.ravel()], 1)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), ray_radius=st.sampled_from([0.002, 0.004, 0.01]),
       margin=st.sampled_from([0.0, 0.003]))
def test_matches_the_naive_twin(seed, ray_radius, margin):
    rng = np.random.default_rng(seed)
    points = rng.uniform(-0.05, 0.05, (400, 3)) + [0, 0, 0.1]
    queries = rng.uniform(-0.08, 0.08, (300, 3)) + [0, 0, 0.1]
    camera = rng.uniform(-1, 1, 3)
    camera = 0.6 * camera / np.linalg.norm(camera) + [0, 0, 0.1]
    fast = occluded_points(queries, points, camera, ray_radius, margin)
    naive = occluded_points_naive(queries, points, camera, ray_radius, margin)
    np.testing.assert_array_equal(fast, naive)


def test_behind_a_wall_is_occluded_and_in_front_or_beside_is_not():
    points = wall(0.0)
    queries = np.array([[-0.02, 0.0, 0.1],    # behind the wall's centre
                        [-0.02, 0.03, 0.12],  # behind, off centre
                        [0.02, 0.0, 0.1],     # in front of it
                        [-0.002, 0.0, 0.1],   # behind, but within the 3 mm margin (the surface itself)
                        [-0.02, 0.2, 0.1],    # behind the wall's plane but outside its shadow
                        [0.0, 0.0, -0.3]])    # far below: no observed point on its ray
    np.testing.assert_array_equal(occluded_points(queries, points, CAMERA),
                                  [True, True, False, False, False, False])


def test_shadow_widens_with_the_ray_radius():
    points = np.array([[0.0, 0.0, 0.1]])  # one observed point
    query = np.array([[-0.05, 0.004, 0.1]])  # behind it, its ray ~4.4 mm from the point
    assert not occluded_points(query, points, CAMERA, ray_radius=0.002)[0]
    assert occluded_points(query, points, CAMERA, ray_radius=0.01)[0]


def test_grid_and_samples_lie_inside_the_boxes():
    grid = box_grid(3)
    assert grid.shape == (27, 3) and grid.min() == -1 and grid.max() == 1
    rng = np.random.default_rng(0)
    from scipy.spatial.transform import Rotation

    grasps = Grasps(rng.uniform(-0.05, 0.05, (5, 3)), Rotation.random(5, random_state=1).as_matrix())
    samples = gripper_sample_points(grasps, SPEC, 4)
    assert samples.shape == (5, 3, 64, 3)
    centres, half = gripper_boxes(SPEC)
    for n in range(5):
        origin = grasps.centres[n] + SPEC.centre_offset * grasps.rotations[n, :, 2]
        local = (samples[n] - origin) @ grasps.rotations[n]                    # (3, 64, 3) gripper frame
        assert np.all(np.abs(local - centres[:, None, :]) <= half[:, None, :] + 1e-12)
    with pytest.raises(ValueError):
        box_grid(1)


def test_far_pad_across_the_object_is_occluded_and_a_side_grasp_is_not():
    # The camera sees the front face (x = +0.03) of a 6 cm block; a grasp closing along
    # world X puts one pad in front of that face and the other behind the block.
    front = wall(0.03, half=0.03)
    across = Grasps(np.array([[0.0, 0.0, 0.1]]), np.eye(3)[None])             # X = world x, approach −Z
    fraction = occluded_fraction(across, SPEC, front, CAMERA)
    assert fraction.shape == (1, 3)
    left, right, palm = fraction[0]          # left pad at −X (behind the block), right pad at +X (camera side)
    assert left > 0.5 and right == 0.0
    # Closing along world y (across the camera's line of sight): both pads beside the face.
    side = Grasps(np.array([[0.0, 0.0, 0.1]]), np.array([[[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]]))
    beside = occluded_fraction(side, SPEC, wall(0.03, half=0.02), CAMERA)[0]
    assert beside[0] == 0.0 and beside[1] == 0.0


def test_bad_inputs_name_the_problem():
    grasps = Grasps(np.zeros((1, 3)), np.eye(3)[None])
    with pytest.raises(ValueError, match="camera_position"):
        occluded_fraction(grasps, SPEC, wall(0.0), [0.0, 1.0])
    with pytest.raises(ValueError, match="finite"):
        occluded_points(np.zeros((1, 3)), np.array([[np.nan, 0, 0]]), CAMERA)
    assert occluded_fraction(Grasps.empty(), SPEC, wall(0.0), CAMERA).shape == (0, 3)
    assert not occluded_points(np.zeros((2, 3)), np.zeros((0, 3)), CAMERA).any()
