"""Synthetic smoke data: analytic boxes and cylinders with analytic antipodal grasps.

This is *not* a grasp dataset: it exists so that the network, its training loop and the
``gpnet train`` command can be exercised (tests, benchmarks, smoke runs) before real data
from the dataset factory exists.  Each view is a dict in the training-batch format of
:mod:`gpnet.model.batch`:

* the object stands on the table (``z = 0``) at the origin, turned by a random yaw;
* ``points`` are sampled (area-uniform) on the faces seen from a random camera position
  in the upper half-space — the shapes are convex, so back-face culling is exact
  visibility — plus 0.5 mm Gaussian noise;
* GT grasps are antipodal pairs on opposite parallel faces (box) or diametrically
  opposite side points (cylinder), each with 9 pitches θ ∈ [0, π] built through
  :meth:`gpnet.grasp.Grasps.from_contacts`;
* ``gt_success`` is an analytic rule, not physics: the width fits the default gripper
  (below its ``max_opening``), both contacts are at least 0.01 m above the table
  and the lowest fingertip (half a finger pad's height below the contact midpoint along
  the approach, half its width across the finger) stays above the table.

All lengths in metres, world frame, float32 (points) / float64 (GT).
"""

from __future__ import annotations

import numpy as np

from gpnet.grasp import Grasps
from gpnet.gripper import default_gripper

_GRIPPER = default_gripper()
MAX_OPENING = _GRIPPER.max_opening
PITCHES = np.linspace(0.0, np.pi, 9)
FINGER_HALF_HEIGHT = _GRIPPER.pad_half_height
FINGER_HALF_WIDTH = _GRIPPER.pad_size[1] / 2.0


def _yaw(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _box_faces(size):
    """Six faces of an axis-aligned box on z = 0 as (centre, normal, u, v, half_u, half_v)."""
    a, b, c = np.asarray(size) / 2
    ex, ey, ez = np.eye(3)
    mid = np.array([0.0, 0.0, c])
    return [
        (mid + a * ex, ex, ey, ez, b, c), (mid - a * ex, -ex, ey, ez, b, c),
        (mid + b * ey, ey, ex, ez, a, c), (mid - b * ey, -ey, ex, ez, a, c),
        (mid + c * ez, ez, ex, ey, a, b), (mid - c * ez, -ez, ex, ey, a, b),
    ]


def _sample_box_surface(size, rng, n):
    faces = _box_faces(size)
    areas = np.array([4 * hu * hv for *_, hu, hv in faces])
    face = rng.choice(6, n, p=areas / areas.sum())
    out = np.empty((n, 3))
    normals = np.empty((n, 3))
    for i, (centre, normal, u, v, hu, hv) in enumerate(faces):
        m = face == i
        k = int(m.sum())
        out[m] = centre + rng.uniform(-hu, hu, (k, 1)) * u + rng.uniform(-hv, hv, (k, 1)) * v
        normals[m] = normal
    return out, normals


def _sample_cylinder_surface(radius, height, rng, n):
    side, disc = 2 * np.pi * radius * height, np.pi * radius ** 2
    kind = rng.choice(3, n, p=np.array([side, disc, disc]) / (side + 2 * disc))
    phi = rng.uniform(0, 2 * np.pi, n)
    r = radius * np.sqrt(rng.uniform(0, 1, n))
    pts = np.where((kind == 0)[:, None],
                   np.stack([radius * np.cos(phi), radius * np.sin(phi), rng.uniform(0, height, n)], -1),
                   np.stack([r * np.cos(phi), r * np.sin(phi), np.where(kind == 1, height, 0.0)], -1))
    normals = np.where((kind == 0)[:, None], np.stack([np.cos(phi), np.sin(phi), np.zeros(n)], -1),
                       np.stack([np.zeros(n), np.zeros(n), np.where(kind == 1, 1.0, -1.0)], -1))
    return pts, normals


def _box_grasp_pairs(size, rng, n):
    """Contact pairs across each pair of opposite faces (object frame, before yaw)."""
    half = np.asarray(size) / 2
    pairs = []
    for axis in range(3):
        if 2 * half[axis] >= MAX_OPENING + 0.02:
            continue
        p = rng.uniform(-half, half, (n, 3)) + np.array([0.0, 0.0, half[2]])
        c1, c2 = p.copy(), p.copy()
        c1[:, axis] = (half[2] if axis == 2 else 0.0) - half[axis]
        c2[:, axis] = (half[2] if axis == 2 else 0.0) + half[axis]
        pairs.append((c1, c2))
    if not pairs:
        return np.zeros((0, 3)), np.zeros((0, 3))
    return np.concatenate([p[0] for p in pairs]), np.concatenate([p[1] for p in pairs])


def _cylinder_grasp_pairs(radius, height, rng, n):
    phi = rng.uniform(0, np.pi, n)
    z = rng.uniform(0, height, n)
    d = np.stack([np.cos(phi), np.sin(phi), np.zeros(n)], -1) * radius
    base = np.stack([np.zeros(n), np.zeros(n), z], -1)
    return base - d, base + d


def analytic_success(grasps: Grasps) -> np.ndarray:
    """The smoke data's success rule (module docstring): ``(N,)`` bool."""
    z = grasps.rotations[:, :, 2]
    y = grasps.rotations[:, :, 1]
    tip = grasps.centres - FINGER_HALF_HEIGHT * z
    lowest = tip[:, 2] - FINGER_HALF_WIDTH * np.abs(y[:, 2])
    contacts_up = grasps.contacts[:, :, 2].min(1) >= 0.01
    return (grasps.widths < MAX_OPENING) & contacts_up & (lowest > 0.0)


def synthetic_view(seed: int, view: int = 0, num_points: int = 2048, pairs_per_face: int = 40,
                   object_id: str | None = None, shape: str | None = None) -> dict:
    """One synthetic view in the training-batch format (see :mod:`gpnet.model.batch`).

    Args:
        seed: the object (shape, size, yaw and GT grasps) derives from it.
        view: the camera and the point sample derive from ``(seed, view)``.
        num_points: observed points (before the workspace crop the model applies).
        pairs_per_face: contact pairs per pair of opposite faces (box) or per cylinder / 2.
        shape: "box" or "cylinder" (default: from the seed).
    """
    rng = np.random.default_rng(seed)
    shape = shape or ("box" if rng.uniform() < 0.6 else "cylinder")
    view_rng = np.random.default_rng([seed, view, 1])
    if shape == "box":
        size = rng.uniform([0.04, 0.03, 0.04], [0.12, 0.08, 0.12])
        dense, normals = _sample_box_surface(size, view_rng, 6 * num_points)
        c1, c2 = _box_grasp_pairs(size, rng, pairs_per_face)
    elif shape == "cylinder":
        radius, height = rng.uniform(0.015, 0.04), rng.uniform(0.05, 0.13)
        dense, normals = _sample_cylinder_surface(radius, height, view_rng, 6 * num_points)
        c1, c2 = _cylinder_grasp_pairs(radius, height, rng, 2 * pairs_per_face)
    else:
        raise ValueError(f"unknown synthetic shape {shape!r}")
    rot = _yaw(rng.uniform(0, 2 * np.pi))
    dense, normals = dense @ rot.T, normals @ rot.T
    c1, c2 = c1 @ rot.T, c2 @ rot.T
    elevation = view_rng.uniform(0.3, 1.3)
    azimuth = view_rng.uniform(0, 2 * np.pi)
    camera = 0.5 * np.array([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                             np.sin(elevation)])
    seen_pts = dense[((camera - dense) * normals).sum(-1) > 0]
    pick = view_rng.choice(seen_pts.shape[0], min(num_points, seen_pts.shape[0]), replace=False)
    points = seen_pts[np.sort(pick)] + view_rng.normal(0, 0.0005, (len(pick), 3))
    grasps = Grasps.from_contacts(np.repeat(c1, len(PITCHES), 0), np.repeat(c2, len(PITCHES), 0),
                                  np.tile(PITCHES, len(c1)))
    return {
        "points": points.astype(np.float32),
        "gt_contacts": grasps.contacts,
        "gt_centres": grasps.centres,
        "gt_cos": np.cos(grasps.pitches()),
        "gt_success": analytic_success(grasps),
        "object_id": object_id or f"synthetic-{shape}-{seed}",
    }


def synthetic_views(num_objects: int, views_per_object: int = 2, seed: int = 0, **kwargs) -> list[dict]:
    """``num_objects × views_per_object`` views; object ``i`` has id ``synthetic-<seed>-<i>``."""
    return [synthetic_view(seed * 100003 + i, view=v, object_id=f"synthetic-{seed}-{i}", **kwargs)
            for i in range(num_objects) for v in range(views_per_object)]
