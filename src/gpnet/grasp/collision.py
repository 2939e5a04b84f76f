"""Kinematic checks of an open parallel-jaw gripper against the table and an observed cloud.

The gripper is three boxes in its own frame (:mod:`gpnet.grasp` convention, SIMULATOR
origin at the pads' mid-height, ``spec.centre_offset`` along +Z from the MIDPOINT centre):
the two finger pads with their inner faces at ``±opening / 2`` and the palm.  An
``approach`` distance (m) grows every box along +Z by that much, so a check covers the
whole straight approach along −Z from the pre-grasp ``approach`` back (the seed protocol's
5 cm approach) down to the grasp.

These are the checks GPD and the GPNet reference recipe make before any physics: cheap
(one batched transform of the points per grasp), conservative only in that a box is tested against the points
actually observed (occluded surface cannot be checked).

All lengths in metres; grasps in the world frame (MIDPOINT centres, :class:`Grasps`);
``spec`` is a :class:`gpnet.gripper.GripperSpec` (``max_opening``, ``pad_size``,
``palm_size``, ``palm_centre_z``, ``centre_offset``).
"""

from __future__ import annotations

import numpy as np

from gpnet.grasp.container import Grasps


def gripper_boxes(spec, opening: float | None = None, approach: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The open gripper's boxes in its own (SIMULATOR) frame.

    Args:
        spec: the gripper description.
        opening: finger inner-face distance (m); default ``spec.max_opening``.
        approach: sweep length along +Z (m) the boxes are grown by (0: the pose alone).
    Returns:
        centres ``(3, 3)`` and half extents ``(3, 3)`` (m) of the left finger, the right
        finger and the palm.
    """
    if approach < 0:
        raise ValueError(f"approach must be >= 0, got {approach}")
    w = spec.max_opening if opening is None else float(opening)
    pad, palm = np.asarray(spec.pad_size, float), np.asarray(spec.palm_size, float)
    x = w / 2.0 + pad[0] / 2.0
    centres = np.array([[-x, 0.0, 0.0], [x, 0.0, 0.0], [0.0, 0.0, spec.palm_centre_z]])
    half = np.stack([pad / 2.0, pad / 2.0, palm / 2.0])
    centres[:, 2] += approach / 2.0
    half[:, 2] += approach / 2.0
    return centres, half


def box_centres_world(grasps: Grasps, spec, centres: np.ndarray) -> np.ndarray:
    """World positions ``(N, B, 3)`` of box centres ``(B, 3)`` (gripper frame) at each grasp."""
    origins = grasps.centres + spec.centre_offset * grasps.rotations[:, :, 2]
    return origins[:, None, :] + np.einsum("nij,bj->nbi", grasps.rotations, centres)


def gripper_lowest_z(grasps: Grasps, spec, opening: float | None = None, approach: float = 0.0) -> np.ndarray:
    """``(N,)`` lowest world z (m) of the open gripper's (swept) boxes at each grasp."""
    centres, half = gripper_boxes(spec, opening, approach)
    world = box_centres_world(grasps, spec, centres)                              # (N, B, 3)
    # a box's lowest point: centre z minus the sum of |R_z,i| · half extent i
    reach = np.einsum("ni,bi->nb", np.abs(grasps.rotations[:, 2, :]), half)
    return (world[..., 2] - reach).min(axis=1)


def gripper_hits_points(grasps: Grasps, spec, points: np.ndarray, opening: float | None = None,
                        approach: float = 0.0, chunk_elements: int = 1_000_000) -> np.ndarray:
    """``(N,)`` bool: an observed point ``(P, 3)`` lies inside one of the open gripper's boxes.

    Exact: every point is moved into each grasp's gripper frame (``Rᵀp − Rᵀo``: one matrix
    product per chunk of grasps, float64, about ``chunk_elements`` coordinates at a time) and
    tested against the boxes there, where they are axis-aligned, one coordinate at a time
    (both fingers at once on ``|x|``, as :func:`gripper_boxes` mirrors them).
    (A k-d tree ball query does not prune here: the swept palm's bounding ball holds the
    whole object.) :func:`gripper_hits_points_naive` is the brute-force twin the tests
    compare with.
    """
    import torch

    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(grasps) == 0 or len(points) == 0:
        return np.zeros(len(grasps), dtype=bool)
    centres, half = gripper_boxes(spec, opening, approach)
    low, high = centres - half, centres + half                                       # (B, 3) gripper frame
    # gripper_boxes' fingers mirror each other in x and every box is centred on y = 0 (the
    # palm also on x = 0): so |x| and |y| test both fingers at once, with the same bounds
    finger_x, finger_y, finger_z = (float(low[1, 0]), float(high[1, 0])), float(high[1, 1]), (low[1, 2], high[1, 2])
    palm_x, palm_y, palm_z = float(high[2, 0]), float(high[2, 1]), (low[2, 2], high[2, 2])
    origins = grasps.centres + spec.centre_offset * grasps.rotations[:, :, 2]
    transposed = torch.tensor(np.swapaxes(grasps.rotations, 1, 2))                    # (N, 3, 3) Rᵀ (a copy)
    shift = torch.einsum("nij,ni->nj", torch.tensor(grasps.rotations), torch.tensor(origins))   # (N, 3) Rᵀo
    cloud = torch.tensor(points.T)                                                    # (3, P)
    hit = np.zeros(len(grasps), dtype=bool)
    step = max(1, chunk_elements // (3 * len(points)))
    for s in range(0, len(grasps), step):
        n = min(step, len(grasps) - s)
        # coordinate-major (3, n, P): each coordinate's block contiguous; the box tests in numpy,
        # several times faster than torch's on small boolean arrays
        rows = transposed[s:s + n].permute(1, 0, 2).reshape(3 * n, 3)
        local = torch.addmm(-shift[s:s + n].T.reshape(3 * n, 1), rows, cloud).numpy().reshape(3, n, -1)
        ax, ay, z = np.abs(local[0]), np.abs(local[1]), local[2]
        fingers = (ax >= finger_x[0]) & (ax <= finger_x[1]) & (ay <= finger_y) & (z >= finger_z[0]) & (z <= finger_z[1])
        palm = (ax <= palm_x) & (ay <= palm_y) & (z >= palm_z[0]) & (z <= palm_z[1])
        hit[s:s + n] = (fingers | palm).any(axis=-1)
    return hit


def gripper_hits_points_naive(grasps: Grasps, spec, points: np.ndarray, opening: float | None = None,
                              approach: float = 0.0) -> np.ndarray:
    """Reference twin of :func:`gripper_hits_points`: every point against every box."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    centres, half = gripper_boxes(spec, opening, approach)
    out = np.zeros(len(grasps), dtype=bool)
    for n in range(len(grasps)):
        origin = grasps.centres[n] + spec.centre_offset * grasps.rotations[n, :, 2]
        local = (points - origin) @ grasps.rotations[n]                          # gripper-frame points
        for b in range(len(centres)):
            if np.any(np.all(np.abs(local - centres[b]) <= half[b], axis=1)):
                out[n] = True
    return out


def collision_free(grasps: Grasps, spec, points: np.ndarray, approach: float = 0.0, table_clearance: float = 0.0,
                   opening: float | None = None) -> np.ndarray:
    """``(N,)`` bool: the open gripper, swept over ``approach``, stays above
    ``z = table_clearance`` and holds none of ``points``."""
    if len(grasps) == 0:
        return np.zeros(0, dtype=bool)
    above = gripper_lowest_z(grasps, spec, opening, approach) >= table_clearance
    free = above.copy()
    if above.any():
        free[above] = ~gripper_hits_points(grasps[np.nonzero(above)[0]], spec, points, opening=opening,
                                           approach=approach)
    return free


__all__ = ["gripper_boxes", "box_centres_world", "gripper_lowest_z", "gripper_hits_points",
           "gripper_hits_points_naive", "collision_free"]
