"""The render stage's façade: a prepared object → its scene pose → V rendered views.

The scene pose (world ← object) comes from :func:`gpnet.sim.find_stable_poses` when that
module imports; otherwise :func:`resting_on_bbox_face` (documented fallback).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import numpy as np

from gpnet.errors import InputError
from gpnet.render.config import RenderConfig
from gpnet.render.pybullet_renderer import View, render_view
from gpnet.render.scene import scene_from_prepared
from gpnet.render.views import ViewConfig, sample_cameras

#: Faces of the axis-aligned bounding box, as the object-frame axis that points down.
_DOWN_AXES = np.array([[0, 0, -1], [0, 0, 1], [0, -1, 0], [0, 1, 0], [-1, 0, 0], [1, 0, 0]], dtype=np.float64)


def _rotation_taking(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The rotation taking unit vector ``a`` to ``b`` (both axis-aligned here)."""
    v, c = np.cross(a, b), float(np.dot(a, b))
    if np.linalg.norm(v) < 1e-12:
        if c > 0:
            return np.eye(3)
        axis = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        axis -= a * np.dot(axis, a)
        axis /= np.linalg.norm(axis)
        return 2.0 * np.outer(axis, axis) - np.eye(3)  # a half turn about axis ⟂ a
    k = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + k + k @ k / (1.0 + c)


def resting_on_bbox_face(vertices) -> np.ndarray:
    """Fallback scene pose ``(4, 4)`` world ← object: the object rests on one face of its
    object-frame bounding box — the face giving the lowest vertex-centroid height (the
    most stable of the six) — lifted to touch ``z = 0``, bbox centred on ``x = y = 0``.

    No physics: this is used only when :mod:`gpnet.sim` is unavailable.
    """
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or v.shape[0] == 0 or not np.all(np.isfinite(v)):
        raise InputError(f"resting_on_bbox_face: expected finite vertices (N, 3), got shape {v.shape}")
    best = None
    for down in _DOWN_AXES:
        rot = _rotation_taking(down, np.array([0.0, 0.0, -1.0]))
        rv = v @ rot.T
        height = rv[:, 2].mean() - rv[:, 2].min()
        if best is None or height < best[0] - 1e-12:
            best = (height, rot, rv)
    _, rot, rv = best
    pose = np.eye(4)
    pose[:3, :3] = rot
    lo, hi = rv.min(axis=0), rv.max(axis=0)
    pose[:3, 3] = [-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]]
    return pose


def scene_pose(prepared: Any, seed: int) -> tuple[np.ndarray, str]:
    """``(pose (4, 4), "sim")``: the first stable pose from :func:`gpnet.sim.find_stable_poses`
    (the bounding-box pose :func:`resting_on_bbox_face` is the CLI's ``--pose bbox-face``)."""
    from gpnet.sim import find_stable_poses

    return np.asarray(find_stable_poses(prepared, 1, seed)[0], dtype=np.float64), "sim"


@dataclasses.dataclass(frozen=True, eq=False)
class RenderedObject:
    """Views of one prepared object at one scene pose (world ← object, ``(4, 4)``)."""

    pose: np.ndarray
    pose_source: str
    views: tuple[View, ...]


def render_object(prepared: Any, n_views: int, seed: int = 0, view_config: ViewConfig | None = None,
                  render_config: RenderConfig | None = None, pose=None,
                  progress: Callable[[int], None] | None = None) -> RenderedObject:
    """Render ``n_views`` seeded views of ``prepared`` at ``pose`` (default: :func:`scene_pose`).

    The seed fixes the scene pose (if not given), the cameras and the depth noise, via
    independent child generators.
    """
    view_config = view_config or ViewConfig()
    render_config = render_config or RenderConfig()
    camera_rng, noise_rng = (np.random.default_rng(child) for child in np.random.SeedSequence(seed).spawn(2))
    if pose is None:
        pose, source = scene_pose(prepared, seed)
    else:
        pose, source = np.asarray(pose, dtype=np.float64), "given"
    scene = scene_from_prepared(prepared, pose)
    cameras = sample_cameras(n_views, camera_rng, view_config)
    views = []
    for i, camera in enumerate(cameras):
        views.append(render_view(scene, camera, render_config, noise_rng))
        if progress is not None:
            progress(i + 1)
    return RenderedObject(pose=pose, pose_source=source, views=tuple(views))


def table_scene_pose(prepared: Any, seed: int = 0) -> np.ndarray:
    """``(4, 4)`` world ← object: the first stable pose of :func:`gpnet.sim.find_stable_poses`
    (seeded by ``seed``; its default ``recentre_xy`` puts the posed mesh's bounding-box
    centre at ``x = y = 0``) — the scene frame of the dataset factory, where GPNet's
    workspace crop is centred."""
    from gpnet.sim import find_stable_poses

    return np.asarray(find_stable_poses(prepared, 1, seed), dtype=np.float64)[0]


def observed_cloud(view: View, cloud_config=None) -> np.ndarray:
    """``(P, 3)`` float64 object cloud (m, world frame) of a view, as GPNet takes it: every
    valid pixel above the table (world ``z > table_z``) inside the workspace box — the same
    selection as :meth:`gpnet.data.GraspViewDataset.observed_points` (no instance mask)."""
    from gpnet.render.pointcloud import CloudConfig, object_points, workspace_mask

    cloud_config = cloud_config or CloudConfig()
    points = object_points(view, method="table", table_z=cloud_config.table_z)
    return points[workspace_mask(points, cloud_config)]


@dataclasses.dataclass(frozen=True, eq=False)
class ObservedView:
    """One rendered view of a prepared object at its scene pose, and its object cloud.

    Attributes:
        pose: ``(4, 4)`` world ← object scene pose.
        index: the view's index ``N``.
        view: the rendered :class:`View` (its ``camera`` included).
        points: ``(P, 3)`` float64 object cloud (m, world frame), see :func:`observed_cloud`.
    """

    pose: np.ndarray
    index: int
    view: View
    points: np.ndarray


def render_view_cloud(prepared: Any, view_index: int, seed: int = 0, view_config: ViewConfig | None = None,
                      render_config: RenderConfig | None = None, cloud_config=None, pose=None) -> ObservedView:
    """Render view ``view_index`` of ``prepared`` and take its object cloud.

    The scene pose is :func:`table_scene_pose` (unless ``pose`` is given); camera ``N`` is
    ``sample_cameras(N + 1, default_rng(seed), view_config)[N]``, so a (seed, N) pair always
    names the same camera.  Depth noise follows ``render_config.noise`` (seeded by ``seed``).
    """
    if isinstance(view_index, bool) or not isinstance(view_index, (int, np.integer)) or view_index < 0:
        raise InputError(f"view index must be a non-negative integer, got {view_index!r}")
    from gpnet.render.views import MAX_VIEWS

    if view_index >= MAX_VIEWS:  # camera N is drawn after the N before it
        raise InputError(f"view index must be < {MAX_VIEWS:,} (the most views of one scene), got {view_index:,}")
    view_config = view_config or ViewConfig()
    pose = table_scene_pose(prepared, seed) if pose is None else np.asarray(pose, dtype=np.float64)
    camera = sample_cameras(int(view_index) + 1, np.random.default_rng(seed), view_config)[int(view_index)]
    view = render_view(scene_from_prepared(prepared, pose), camera, render_config or RenderConfig(),
                       np.random.default_rng([seed, int(view_index)]))
    return ObservedView(pose=pose, index=int(view_index), view=view, points=observed_cloud(view, cloud_config))
