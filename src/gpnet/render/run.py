"""The render stage's façade: a prepared object → its scene pose → V rendered views.

The scene pose (world ← object) is a stable pose from :func:`gpnet.sim.find_stable_poses`
(``pose="sim"``), or :func:`resting_on_bbox_face` when asked for (``pose="bbox-face"``).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import numpy as np

from gpnet.errors import InputError
from gpnet.render.config import RenderConfig
from gpnet.render.backends import render_view, render_views
from gpnet.render.pybullet_renderer import View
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
    """A scene pose ``(4, 4)`` world ← object without physics: the object rests on one face
    of its object-frame bounding box — the face giving the lowest vertex-centroid height
    (the most stable of the six) — lifted to touch ``z = 0``, bbox centred on ``x = y = 0``
    (``pose="bbox-face"`` of :func:`render_folder`).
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
    batch = 1 if render_config.backend == "tiny" else 8  # a Blender worker call renders a batch
    for start in range(0, len(cameras), batch):
        views.extend(render_views(scene, cameras[start:start + batch], render_config, noise_rng))
        if progress is not None:
            progress(len(views))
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


#: Scene poses of :func:`render_folder`: ``sim`` (the first stable pose, :func:`scene_pose`) or
#: ``bbox-face`` (:func:`resting_on_bbox_face`).
RENDER_POSES = ("sim", "bbox-face")


def check_render_output(out, overwrite: bool = False, hint: str | None = None) -> None:
    """A ``gpnet render`` folder (holding ``render.json``) is replaced; any other non-empty
    folder only with ``overwrite`` (checked up front, nothing written)."""
    from gpnet.io.outputs import OVERWRITE_HINT, check_output_folder, holds

    check_output_folder(out, overwrite=overwrite, own=holds("render.json"), what="a `gpnet render` folder",
                        hint=hint or OVERWRITE_HINT)


def render_folder(object_dir, out, views: int = 8, *, view_config: ViewConfig | None = None,
                  render_config: RenderConfig | None = None, seed: int = 0, depth_format: str = "npy",
                  previews: bool = True, pose: str = "sim", overwrite: bool = False,
                  progress: Callable[[int], None] | None = None) -> RenderedObject:
    """Render ``views`` random views of a prepared object resting on the table into ``out``.

    Args:
        object_dir: a prepared object folder (``gpnet.objects.prepare``).
        out: the output folder (a ``gpnet render`` folder there is replaced atomically;
            another non-empty folder only with ``overwrite``).
        views: number of random views (cameras seeded by ``seed``, :func:`gpnet.render.sample_cameras`).
        view_config: :class:`gpnet.render.ViewConfig` (image size, field of view, view
            distribution; default its defaults).
        render_config: :class:`gpnet.render.RenderConfig` (renderer backend, depth noise, ...).
        seed: seeds the scene pose, the cameras and the noise.
        depth_format: ``npy`` (float32 m) or ``png`` (uint16 mm).
        previews: also write depth/mask preview PNGs.
        pose: :data:`RENDER_POSES`.
        progress: called with the number of views rendered so far.
    Returns:
        The :class:`RenderedObject` (``pose`` ``(4, 4)`` world ← object, ``pose_source``
        ``sim``/``bbox_face``, and the views: depth ``(H, W)`` m, RGB, mask, camera).
    Writes:
        ``out/render.json`` (configs, seed, scene pose and its source) and ``out/views/NNN/``
        with ``camera.json``, ``depth.npy`` or ``depth.png``, ``mask.npy``, ``rgb.png`` and previews.
    """
    from pathlib import Path

    from gpnet.io import atomic_directory, write_json
    from gpnet.render.backends import check_renderer
    from gpnet.render.files import DEPTH_FORMATS, write_view
    from gpnet.render.views import check_view_count

    object_dir = Path(object_dir)
    if depth_format not in DEPTH_FORMATS:
        raise InputError(f"render: depth_format must be 'npy' or 'png', got {depth_format!r}")
    if pose not in RENDER_POSES:
        raise InputError(f"render: pose must be 'sim' or 'bbox-face', got {pose!r}")
    if not object_dir.is_dir():
        raise InputError(f"{object_dir} is not a folder")
    view_config = view_config if view_config is not None else ViewConfig()
    render_config = render_config if render_config is not None else RenderConfig()
    check_renderer(render_config.backend)
    check_view_count(views, view_config, "views")
    check_render_output(out, overwrite)
    from gpnet.objects import load_prepared

    prepared = load_prepared(object_dir)
    given = resting_on_bbox_face(prepared.mesh.vertices) if pose == "bbox-face" else None
    result = render_object(prepared, views, seed, view_config, render_config, pose=given, progress=progress)
    if pose == "bbox-face":
        result = dataclasses.replace(result, pose_source="bbox_face")
    with atomic_directory(out) as tmp:
        for i, view in enumerate(result.views):
            write_view(tmp / "views" / f"{i:03d}", view, depth_format, previews)
        write_json(tmp / "render.json", {
            "object_dir": str(object_dir.resolve()),
            "object_id": str(getattr(prepared, "object_id", object_dir.name)),
            "seed": seed,
            "views": views,
            "depth_format": depth_format,
            "scene_pose_world_from_object": result.pose.tolist(),
            "scene_pose_source": result.pose_source,
            "view_config": view_config.to_dict(),
            "render_config": render_config.to_dict(),
        })
    return result
