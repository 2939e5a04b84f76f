"""Kinematic gripper checks (gpnet.grasp.collision): exact against the naive twin, the
approach sweep, the table, and the inference filter that uses them."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from gpnet.grasp import Grasps
from gpnet.grasp.collision import (
    collision_free,
    gripper_boxes,
    gripper_hits_points,
    gripper_hits_points_naive,
    gripper_lowest_z,
)
from gpnet.gripper import load_gripper

SPEC = load_gripper()
TOP_DOWN = np.eye(3)  # X world x, Z up: the palm above the pads, approach along world −Z


def random_grasps(rng, n):
    return Grasps(rng.uniform(-0.05, 0.05, (n, 3)) + [0, 0, 0.08], Rotation.random(n, random_state=rng).as_matrix())


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), approach=st.sampled_from([0.0, 0.02, 0.05]))
def test_hits_match_the_naive_twin(seed, approach):
    rng = np.random.default_rng(seed)
    grasps = random_grasps(rng, 40)
    points = rng.uniform(-0.12, 0.12, (600, 3)) + [0, 0, 0.08]
    fast = gripper_hits_points(grasps, SPEC, points, approach=approach)
    naive = gripper_hits_points_naive(grasps, SPEC, points, approach=approach)
    np.testing.assert_array_equal(fast, naive)


def test_sweep_grows_the_boxes_along_plus_z_only():
    c0, h0 = gripper_boxes(SPEC)
    c1, h1 = gripper_boxes(SPEC, approach=0.05)
    np.testing.assert_allclose(c1[:, :2], c0[:, :2])
    np.testing.assert_allclose(h1[:, :2], h0[:, :2])
    np.testing.assert_allclose((c1 - h1)[:, 2], (c0 - h0)[:, 2])          # the pads' tips stay put
    np.testing.assert_allclose((c1 + h1)[:, 2], (c0 + h0)[:, 2] + 0.05)   # the tops move back by the approach
    with pytest.raises(ValueError):
        gripper_boxes(SPEC, approach=-0.01)


def test_a_point_on_the_approach_path_is_hit_only_with_the_sweep():
    g = Grasps(np.array([[0.0, 0.0, 0.05]]), TOP_DOWN[None])
    centres, half = gripper_boxes(SPEC)
    origin = g.centres[0] + SPEC.centre_offset * np.array([0.0, 0.0, 1.0])
    finger_top = origin + centres[1] + [0.0, 0.0, half[1, 2]]
    above_finger = finger_top + [0.0, 0.0, 0.01]     # 1 cm above the right pad: where it passes on the way in
    above_palm = origin + centres[2] + [0.0, 0.0, half[2, 2] + 0.03]
    for point in (above_finger, above_palm):
        assert not gripper_hits_points(g, SPEC, point[None])[0]
        assert gripper_hits_points(g, SPEC, point[None], approach=0.05)[0]
        assert not gripper_hits_points(g, SPEC, point[None], approach=0.005)[0]


def test_table_and_lowest_z():
    h = 0.03
    g = Grasps(np.array([[0.0, 0.0, h]]), TOP_DOWN[None])
    tip = h + SPEC.centre_offset - SPEC.pad_size[2] / 2
    assert gripper_lowest_z(g, SPEC)[0] == pytest.approx(tip)
    assert gripper_lowest_z(g, SPEC, approach=0.05)[0] == pytest.approx(tip)  # sweeping up never goes lower
    upside_down = Grasps(np.array([[0.0, 0.0, 0.2]]), Rotation.from_euler("x", 180, degrees=True).as_matrix()[None])
    assert gripper_lowest_z(upside_down, SPEC, approach=0.05)[0] < gripper_lowest_z(upside_down, SPEC)[0] - 0.049
    far = np.array([[1.0, 1.0, 1.0]])
    assert collision_free(g, SPEC, far, table_clearance=0.0).tolist() == [tip >= 0.0]
    assert collision_free(g, SPEC, far, table_clearance=tip + 1e-6).tolist() == [False]
    assert collision_free(Grasps.empty(), SPEC, far).shape == (0,)


def test_between_the_fingers_is_free():
    g = Grasps(np.array([[0.0, 0.0, 0.1]]), TOP_DOWN[None])
    # an object 6 cm wide between the open pads (85 mm), below the palm
    rng = np.random.default_rng(1)
    obj = rng.uniform([-0.03, -0.01, 0.09], [0.03, 0.01, 0.11], (500, 3))
    assert collision_free(g, SPEC, obj, approach=0.05).tolist() == [True]
    wide = rng.uniform([-0.05, -0.01, 0.09], [0.05, 0.01, 0.11], (500, 3))  # wider than the opening
    assert collision_free(g, SPEC, wide).tolist() == [False]


@pytest.mark.usefixtures("one_torch_thread")
def test_inference_drops_colliding_grasps(tiny_checkpoint, synthetic_points):
    from gpnet.model.inference import PredictConfig, predict

    points = synthetic_points
    loose = PredictConfig(antipodal_threshold=0.0, score_threshold=0.0, nms=False, collision_check=False)
    everything = predict(points, checkpoint=tiny_checkpoint, config=loose)
    timings = {}
    checked = predict(points, checkpoint=tiny_checkpoint, config=loose.replace(collision_check=True), timings=timings)
    assert "collision" in timings
    free = collision_free(everything, SPEC, points.astype(np.float64), approach=0.05)
    assert 0 < free.sum() < len(everything)          # the check matters on this view, both ways
    np.testing.assert_array_equal(checked.centres, everything.centres[free])
    assert collision_free(checked, SPEC, points.astype(np.float64), approach=0.05).all()
