"""The render tests' shared scene pieces: their meshes (the ``render_meshes`` fixture),
body poses and the camera rays of each pixel (for ray-cast silhouettes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from gpnet.render import Camera

#: Extents (m) of ``box.obj``, centred on its origin.
BOX = (0.10, 0.06, 0.04)

_BOX_URDF = (
    '<?xml version="1.0"?><robot name="box"><link name="base">'
    '<inertial><origin xyz="0.01 0.02 -0.005" rpy="0.3 0 0.2"/><mass value="0.1"/>'
    '<inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/></inertial>'
    '<visual><origin xyz="0 0 0"/><geometry><mesh filename="box.obj"/></geometry></visual>'
    "</link></robot>"
)


def write_render_meshes(folder: Path) -> dict:
    """Write the render tests' bodies into ``folder``; returns ``{"folder": folder}`` and
    each body's ``trimesh.Trimesh`` (m, its own frame) by name.

    ``box.obj`` (:data:`BOX`, centred), ``sphere.obj`` (radius 0.04), ``two_parts.obj`` (a
    4 cm cube and a cylinder side by side on z = 0, two ``o`` groups; its trimesh is their
    union), ``capsule.obj`` (radius 0.025) and ``box.urdf``: the box as the visual of a link
    whose inertial frame is *not* the link frame (the visual must be placed by the latter).
    """
    box = trimesh.creation.box(extents=BOX)
    box.export(folder / "box.obj")
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.04)
    sphere.export(folder / "sphere.obj")
    a = trimesh.creation.box(extents=(0.04, 0.04, 0.04))
    a.apply_translation((-0.04, 0.0, 0.02))
    b = trimesh.creation.cylinder(radius=0.02, height=0.08, sections=32)
    b.apply_translation((0.04, 0.0, 0.04))
    trimesh.Scene({"a": a, "b": b}).export(folder / "two_parts.obj")  # two `o` groups
    capsule = trimesh.creation.capsule(height=0.08, radius=0.025, count=(24, 24))
    capsule.export(folder / "capsule.obj")
    (folder / "box.urdf").write_text(_BOX_URDF)
    return {"folder": folder, "box": box, "sphere": sphere, "two_parts": trimesh.util.concatenate([a, b]),
            "capsule": capsule}


def body_pose(yaw_deg: float = 0.0, xyz=(0.0, 0.0, 0.0), rot=None) -> np.ndarray:
    """``(4, 4)`` float64 world ← body: ``rot`` ``(3, 3)`` (default: ``yaw_deg`` degrees
    about world Z), then the translation ``xyz`` (m)."""
    t = np.eye(4)
    t[:3, :3] = rot if rot is not None else Rotation.from_euler("z", yaw_deg, degrees=True).as_matrix()
    t[:3, 3] = xyz
    return t


def camera_rays(camera: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Origins and directions ``(H·W, 3)`` float64 (world, row-major pixels) of the rays
    through the pixel centres (integer pixel coordinates); each direction has camera-frame z = 1 (unnormalised)."""
    intr = camera.intrinsics
    v, u = np.indices(intr.shape, dtype=np.float64)
    dirs_c = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], -1).reshape(-1, 3)
    dirs_w = dirs_c @ camera.extrinsics[:3, :3].T
    return np.broadcast_to(camera.position, dirs_w.shape), dirs_w
