"""How much of an open gripper would sit in space a single view could not see.

One depth view sees the front of an object; the space behind the observed surface (its
*shadow*, as seen from the camera) may be object or free, and a gripper box placed there
cannot be checked against the cloud (:mod:`gpnet.grasp.collision` tests observed points
only).  On predicted grasps this is the main failure: on unseen bundled objects most
GPNet-protocol ``collided_object`` outcomes are the far finger pad, hidden behind the
object, hitting its unseen back.

:func:`occluded_fraction` measures, per grasp and per gripper box (left pad, right pad,
palm, at full opening), the share of a regular grid of points inside the box that lie in
the cloud's shadow.  A point ``q`` is *occluded* when some observed point ``o`` lies in
front of it on nearly the same camera ray::

    | dir(o) − dir(q) | <= ray_radius / |q − camera|      (dir(v) = (v − camera) / |v − camera|)
    |o − camera| < |q − camera| − margin

i.e. ``o`` is within about ``ray_radius`` (m) of the ray through ``q`` (the chord between
unit directions, times ``q``'s range) and nearer than ``q`` by more than ``margin`` (m).

All lengths in metres; grasps in the world frame (MIDPOINT centres, :class:`Grasps`), the
cloud ``(P, 3)`` and the camera position ``(3,)`` in the same frame; ``spec`` is a
:class:`gpnet.gripper.GripperSpec`.
"""

from __future__ import annotations

import itertools

import numpy as np

from gpnet.grasp.collision import box_centres_world, gripper_boxes
from gpnet.grasp.container import Grasps


def box_grid(samples_per_axis: int) -> np.ndarray:
    """``(S³, 3)`` points of a regular grid over the unit cube ``[−1, 1]³`` (corners included)."""
    if not isinstance(samples_per_axis, (int, np.integer)) or samples_per_axis < 2:
        raise ValueError(f"samples_per_axis must be an integer >= 2, got {samples_per_axis!r}")
    axis = np.linspace(-1.0, 1.0, int(samples_per_axis))
    return np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)


def gripper_sample_points(grasps: Grasps, spec, samples_per_axis: int = 5, opening: float | None = None) -> np.ndarray:
    """``(N, B, S³, 3)`` world points of a grid inside each of the open gripper's ``B = 3`` boxes."""
    centres, half = gripper_boxes(spec, opening)
    world = box_centres_world(grasps, spec, centres)                               # (N, B, 3)
    local = box_grid(samples_per_axis)[None, :, :] * half[:, None, :]               # (B, S³, 3)
    return world[:, :, None, :] + np.einsum("nij,bkj->nbki", grasps.rotations, local)


def _check_inputs(points, camera_position) -> tuple[np.ndarray, np.ndarray]:
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    camera = np.asarray(camera_position, dtype=np.float64).reshape(-1)
    if camera.shape != (3,) or not np.isfinite(camera).all():
        raise ValueError(f"camera_position must be a finite (3,) point, got shape {camera.shape}")
    if not np.isfinite(points).all():
        raise ValueError("points must be finite")
    return points, camera


def occluded_points(queries: np.ndarray, points: np.ndarray, camera_position, ray_radius: float = 0.004,
                    margin: float = 0.003) -> np.ndarray:
    """``(Q,)`` bool: query points ``(Q, 3)`` in the shadow of the cloud ``points (P, 3)``
    seen from ``camera_position (3,)`` (the rule in the module docstring).

    One k-d tree over the cloud's unit directions from the camera.  A query can only be
    occluded if it is farther than the nearest cloud point plus ``margin`` and if the cloud
    direction nearest to its own lies within its radius (``ray_radius / range``, one
    vectorised nearest-neighbour query); when that nearest point is also in front of it,
    it is occluded.  Only the rest (a neighbour on the ray, but behind) needs a ball query
    and the nearest range among its hits.  :func:`occluded_points_naive` is the
    brute-force twin.
    """
    from scipy.spatial import cKDTree

    points, camera = _check_inputs(points, camera_position)
    queries = np.asarray(queries, dtype=np.float64).reshape(-1, 3)
    occluded = np.zeros(len(queries), dtype=bool)
    if len(points) == 0 or len(queries) == 0:
        return occluded
    offsets = points - camera
    ranges = np.linalg.norm(offsets, axis=1)
    query_offsets = queries - camera
    query_ranges = np.linalg.norm(query_offsets, axis=1)
    # only queries behind the nearest cloud point can be occluded (this also skips a
    # query at the camera itself)
    todo = np.nonzero(ranges.min() < query_ranges - margin)[0]
    if not len(todo):
        return occluded
    tree = cKDTree(offsets / np.maximum(ranges, 1e-12)[:, None])
    directions = query_offsets[todo] / query_ranges[todo, None]
    radius = ray_radius / query_ranges[todo]
    distance, nearest = tree.query(directions, k=1)
    on_ray = distance <= radius
    in_front = on_ray & (ranges[nearest] < query_ranges[todo] - margin)
    occluded[todo[in_front]] = True
    unsure = np.nonzero(on_ray & ~in_front)[0]          # a cloud point on the ray, but behind
    if not len(unsure):
        return occluded
    near = tree.query_ball_point(directions[unsure], r=radius[unsure], return_sorted=False)
    counts = np.fromiter(map(len, near), dtype=np.int64, count=len(near))
    has = counts > 0  # the nearest point is in its ball, up to the rounding of two distance codes
    if not has.any():
        return occluded
    hits = np.fromiter(itertools.chain.from_iterable(near), dtype=np.int64, count=int(counts.sum()))
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])[has]
    nearest_range = np.minimum.reduceat(ranges[hits], starts)
    rows = todo[unsure[has]]
    occluded[rows] = nearest_range < query_ranges[rows] - margin
    return occluded


def occluded_points_naive(queries: np.ndarray, points: np.ndarray, camera_position, ray_radius: float = 0.004,
                          margin: float = 0.003) -> np.ndarray:
    """Reference twin of :func:`occluded_points`: every query against every cloud point."""
    points, camera = _check_inputs(points, camera_position)
    queries = np.asarray(queries, dtype=np.float64).reshape(-1, 3)
    out = np.zeros(len(queries), dtype=bool)
    if len(points) == 0:
        return out
    ranges = np.linalg.norm(points - camera, axis=1)
    directions = (points - camera) / np.maximum(ranges, 1e-12)[:, None]
    for k, q in enumerate(queries):
        r = np.linalg.norm(q - camera)
        d = (q - camera) / max(r, 1e-12)
        on_ray = np.linalg.norm(directions - d, axis=1) <= ray_radius / max(r, 1e-12)
        out[k] = bool(np.any(on_ray & (ranges < r - margin)))
    return out


def occluded_fraction(grasps: Grasps, spec, points: np.ndarray, camera_position, samples_per_axis: int = 5,
                      ray_radius: float = 0.004, margin: float = 0.003, opening: float | None = None) -> np.ndarray:
    """``(N, 3)`` float64 in [0, 1]: per grasp, the share of each open-gripper box (left pad,
    right pad, palm) that lies in the shadow of the observed cloud ``points (P, 3)`` seen
    from ``camera_position (3,)`` (``samples_per_axis³`` grid points per box)."""
    if len(grasps) == 0:
        return np.zeros((0, 3))
    samples = gripper_sample_points(grasps, spec, samples_per_axis, opening)         # (N, B, S³, 3)
    hidden = occluded_points(samples.reshape(-1, 3), points, camera_position, ray_radius, margin)
    return hidden.reshape(samples.shape[:3]).mean(axis=2)


__all__ = ["box_grid", "gripper_sample_points", "occluded_points", "occluded_points_naive", "occluded_fraction"]
