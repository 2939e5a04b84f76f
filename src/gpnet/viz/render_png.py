"""Offscreen PNG pictures of grasps on a mesh and on an observed point cloud.

matplotlib 3-D on the Agg canvas (no display, no OpenGL: works headless).  Markers are
the skeletons of :mod:`gpnet.viz.markers`, one colour per grasp (by score or outcome);
the mesh is drawn as flat-shaded triangles, the cloud as points.  With both a mesh and a
cloud the picture has two panels sharing the same grasps and view.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from gpnet.errors import InputError
from gpnet.grasp import Grasps
from gpnet.gripper import GripperSpec, as_gripper
from gpnet.io import atomic_write_bytes
from gpnet.viz.markers import SEGMENTS_PER_MARKER, marker_segments, score_colours

#: Faces drawn at most (a random subset beyond; matplotlib's 3-D is slow on big meshes).
MAX_FACES = 6000
#: Points drawn at most.
MAX_POINTS = 8000

_LIGHT = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])


def _mesh_panel(ax, vertices: np.ndarray, faces: np.ndarray, rng: np.random.Generator) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    if len(faces) > MAX_FACES:
        faces = faces[np.sort(rng.choice(len(faces), MAX_FACES, replace=False))]
    triangles = vertices[faces]                                              # (F, 3, 3)
    normal = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)
    shade = 0.35 + 0.6 * np.abs(normal @ _LIGHT)                              # two-sided Lambert
    colours = np.clip(np.outer(shade, [0.75, 0.78, 0.85]), 0.0, 1.0)
    ax.add_collection3d(Poly3DCollection(triangles, facecolors=colours, edgecolors="none", alpha=0.55))


def _markers(ax, segments: np.ndarray, colours: np.ndarray) -> None:
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    if segments.size == 0:
        return
    lines = segments.reshape(-1, 2, 3)
    ax.add_collection3d(Line3DCollection(lines, colors=np.repeat(colours, SEGMENTS_PER_MARKER, axis=0), linewidths=1.2))


def _equal_axes(ax, extents: np.ndarray) -> None:
    lo, hi = extents.min(axis=0), extents.max(axis=0)
    centre = (lo + hi) / 2.0
    half = max(float((hi - lo).max()) / 2.0, 1e-3) * 1.05
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(max(centre[2] - half, min(0.0, lo[2])), centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x (m)", fontsize=7)
    ax.set_ylabel("y (m)", fontsize=7)
    ax.set_zlabel("z (m)", fontsize=7)
    ax.tick_params(labelsize=6)


def render_grasps_png(path: str | os.PathLike, grasps: Grasps, colours: np.ndarray | None = None, *,
                      mesh: tuple[np.ndarray, np.ndarray] | None = None, points: np.ndarray | None = None,
                      gripper: GripperSpec | None = None, title: str = "", max_grasps: int = 50,
                      elevation: float = 30.0, azimuth: float = -60.0, size_px: tuple[int, int] = (1000, 520),
                      seed: int = 0, legend=None) -> Path:
    """Draw the first ``max_grasps`` of ``grasps`` (ranked: best first) to a PNG, atomically.

    Args:
        grasps: grasps in the world frame (MIDPOINT centres).
        colours: ``(N, 3)`` RGB in [0, 1] per grasp; default: by score (viridis, spanning the
            drawn grasps' scores).
        mesh: ``(vertices (V, 3), faces (F, 3))`` in the same frame, or None.
        points: ``(P, 3)`` observed points in the same frame, or None.
        max_grasps: grasps drawn at most (best first).
        seed: seeds the subsampling of big meshes and clouds.
        legend: ``[(label, rgb (3,))]`` drawn under the panels (e.g.
            :func:`gpnet.viz.markers.outcome_legend`), or None.
    Returns:
        the PNG path.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if mesh is None and points is None and len(grasps) == 0:
        raise InputError("render_grasps_png: nothing to draw (no mesh, no points, no grasps)")
    gripper = as_gripper(gripper)
    shown = slice(0, max(0, int(max_grasps)))
    # by default the colour scale spans the drawn grasps' scores, not all of them
    colours = score_colours(grasps.scores[shown]) if colours is None else np.asarray(colours, dtype=np.float64)[shown]
    if colours.shape != (len(grasps[shown]), 3):
        raise InputError(f"render_grasps_png: colours must be (N, 3) for {len(grasps)} grasps, got {colours.shape}")
    segments = marker_segments(grasps[shown], gripper)
    colours = np.clip(colours, 0.0, 1.0)
    rng = np.random.default_rng(seed)
    if points is not None:
        points = np.asarray(points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3 or not np.all(np.isfinite(points)):
            raise InputError(f"render_grasps_png: points must be finite (P, 3), got {points.shape}")
        if len(points) > MAX_POINTS:
            points = points[rng.choice(len(points), MAX_POINTS, replace=False)]
    if mesh is not None:
        vertices, faces = (np.asarray(mesh[0], dtype=np.float64), np.asarray(mesh[1], dtype=np.int64))
        if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
            raise InputError("render_grasps_png: mesh must be (vertices (V, 3), faces (F, 3))")
        mesh = (vertices, faces)

    parts = [np.zeros((0, 3)), segments.reshape(-1, 3)]
    parts += [mesh[0]] if mesh is not None else []
    parts += [points] if points is not None else []
    extents = np.concatenate(parts)
    if extents.size == 0:
        extents = np.zeros((1, 3))

    panels = [("mesh", mesh is not None), ("observed point cloud", points is not None)]
    panels = [name for name, present in panels if present] or ["grasps"]
    fig = Figure(figsize=(size_px[0] / 100, size_px[1] / 100), dpi=100)
    FigureCanvasAgg(fig)
    for i, name in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), i + 1, projection="3d")
        if name == "mesh":
            _mesh_panel(ax, mesh[0], mesh[1], rng)
        elif name == "observed point cloud":
            ax.scatter(points[:, 0], points[:, 1], points[:, 2], s=0.6, c="0.35", depthshade=False)
        _markers(ax, segments, colours)
        _equal_axes(ax, extents)
        ax.view_init(elev=elevation, azim=azimuth)
        ax.set_title(f"{name} ({len(segments)} of {len(grasps)} grasps)", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    if legend:
        from matplotlib.lines import Line2D

        handles = [Line2D([0], [0], color=np.clip(np.asarray(rgb, dtype=float), 0, 1), linewidth=3, label=str(label))
                   for label, rgb in legend]
        fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 6), fontsize=8, frameon=False)
    import io

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    path = Path(path)
    atomic_write_bytes(path, buffer.getvalue())
    return path


def load_mesh_arrays(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices (V, 3) float64, faces (F, 3) int64)`` of a mesh file, as it is (no repair)."""
    from gpnet.objects.loading import read_raw_mesh

    mesh = read_raw_mesh(path)
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)
