"""Near-duplicate clean-up (gpnet.data.cleanup) against a brute-force twin."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from gpnet.data.cleanup import annotation_priority, greedy_keep, near_duplicate_pairs, remove_near_duplicates
from gpnet.grasp import quaternion_to_matrix, rotation_distance


def _naive_keep(centres, rotations, priority, distance, angle):
    order = sorted(range(len(centres)), key=lambda i: (-priority[i], i))
    kept = []
    for i in order:
        dup = any(np.linalg.norm(centres[i] - centres[k]) < distance
                  and rotation_distance(rotations[i:i + 1], rotations[k:k + 1])[0] < angle for k in kept)
        if not dup:
            kept.append(i)
    mask = np.zeros(len(centres), bool)
    mask[kept] = True
    return mask


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_fast_equals_naive(seed):
    rng = np.random.default_rng(seed)
    n = 60
    centres = rng.uniform(0, 0.02, (n, 3))
    rotations = quaternion_to_matrix(rng.normal(size=(n, 4)) * [1, 0.2, 0.2, 0.2] + [2, 0, 0, 0])
    priority = rng.random(n)
    fast = remove_near_duplicates(centres, rotations, priority, 0.006, np.deg2rad(20))
    assert np.array_equal(fast, _naive_keep(centres, rotations, priority, 0.006, np.deg2rad(20)))


def test_kept_set_has_no_near_duplicates_and_covers_every_removed_one(rng):
    n = 400
    centres = rng.uniform(-0.05, 0.05, (n, 3))
    rotations = quaternion_to_matrix(np.tile([1.0, 0, 0, 0], (n, 1)) + rng.normal(size=(n, 4)) * 0.05)
    keep = remove_near_duplicates(centres, rotations, rng.random(n), 0.01, np.deg2rad(15))
    kept = np.flatnonzero(keep)
    assert len(near_duplicate_pairs(centres[kept], rotations[kept], 0.01, np.deg2rad(15))) == 0
    # every removed grasp has a kept near-duplicate (nothing is removed without cause)
    pairs = near_duplicate_pairs(centres, rotations, 0.01, np.deg2rad(15))
    for i in np.flatnonzero(~keep):
        partners = np.concatenate([pairs[pairs[:, 0] == i, 1], pairs[pairs[:, 1] == i, 0]])
        assert keep[partners].any()


def test_twin_orientation_counts_as_duplicate_and_priority_wins():
    r = np.eye(3)[None].repeat(2, 0)
    r[1, :, :2] *= -1  # the 180-degree twin about Z
    keep = remove_near_duplicates(np.zeros((2, 3)), r, annotation_priority(np.array([False, True]), np.array([0.5, 0.0])),
                                  0.005, np.deg2rad(10))
    assert keep.tolist() == [False, True]


def test_far_apart_or_differently_oriented_grasps_are_all_kept():
    r = np.stack([np.eye(3), quaternion_to_matrix(np.array([[np.cos(0.5), np.sin(0.5), 0, 0]]))[0]])
    assert remove_near_duplicates(np.zeros((2, 3)), r, np.zeros(2), 0.005, np.deg2rad(10)).all()
    assert greedy_keep(0, np.zeros((0, 2), int), np.zeros(0)).shape == (0,)
