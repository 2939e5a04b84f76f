"""Data clean-up (seed, appendix B): drop near-duplicate annotated grasps.

Two grasps are near-duplicates when their centres are closer than ``distance`` (m) AND their
orientations differ by less than ``angle`` (rad, symmetric under the gripper's 180° turn).
A greedy pass in priority order keeps the best grasp of each cluster and suppresses its
near-duplicates; because every kept grasp suppresses only its own neighbourhood, the kept
set stays spread over the whole surface instead of collapsing onto the densest region.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.spatial import cKDTree

from gpnet.errors import InputError
from gpnet.grasp import rotation_distance


def near_duplicate_pairs(centres: np.ndarray, rotations: np.ndarray, distance: float, angle: float) -> np.ndarray:
    """Index pairs ``(K, 2)`` int64 (i < j) of near-duplicate grasps.

    Args:
        centres: ``(M, 3)`` grasp centres (m).
        rotations: ``(M, 3, 3)`` world ← gripper rotations.
        distance: centre threshold (m); angle: orientation threshold (rad).
    """
    centres = np.asarray(centres, dtype=np.float64)
    if centres.ndim != 2 or centres.shape[1] != 3 or rotations.shape != (len(centres), 3, 3):
        raise InputError(f"near_duplicate_pairs: centres (M,3) and rotations (M,3,3) expected, "
                         f"got {centres.shape} and {rotations.shape}")
    if len(centres) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    pairs = cKDTree(centres).query_pairs(r=distance, output_type="ndarray").astype(np.int64)
    if not len(pairs):
        return pairs
    close = rotation_distance(rotations[pairs[:, 0]], rotations[pairs[:, 1]]) < angle
    return pairs[close]


def greedy_keep(num: int, pairs: np.ndarray, priority: np.ndarray) -> np.ndarray:
    """Greedy suppression: visit grasps by descending ``priority`` (ties: lower index first);
    keep a grasp unless a kept one is its neighbour in ``pairs``.  Returns a ``(num,)`` mask."""
    keep = np.zeros(num, dtype=bool)
    if num == 0:
        return keep
    order = np.lexsort((np.arange(num), -np.asarray(priority, dtype=np.float64)))
    if not len(pairs):
        keep[:] = True
        return keep
    both = np.concatenate([pairs, pairs[:, ::-1]])
    adjacency = coo_matrix((np.ones(len(both), dtype=bool), (both[:, 0], both[:, 1])), shape=(num, num)).tocsr()
    suppressed = np.zeros(num, dtype=bool)
    indptr, indices = adjacency.indptr, adjacency.indices
    for i in order:  # inherently sequential; each step is O(degree)
        if suppressed[i]:
            continue
        keep[i] = True
        suppressed[indices[indptr[i]:indptr[i + 1]]] = True
    return keep


def remove_near_duplicates(centres, rotations, priority, distance: float, angle: float) -> np.ndarray:
    """Mask ``(M,)`` of grasps to keep (see the module docstring)."""
    rotations = np.asarray(rotations, dtype=np.float64)
    pairs = near_duplicate_pairs(centres, rotations, distance, angle)
    return greedy_keep(len(rotations), pairs, priority)


def annotation_priority(success: np.ndarray, epsilon: np.ndarray) -> np.ndarray:
    """Clean-up priority ``(M,)``: successful grasps first, then by Ferrari–Canny score."""
    eps = np.where(np.isfinite(epsilon), epsilon, -1.0)
    return success.astype(np.float64) * 10.0 + np.clip(eps, -1.0, 1.0)
