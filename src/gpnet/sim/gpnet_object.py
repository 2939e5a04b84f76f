"""An object "as GPNet's public simulator loads it": the URDF it builds around a mesh.

GPNet's simulator never normalises, re-centres or re-scales a mesh: the mesh is loaded at
the world origin as it is (GPNet's meshes are in metres and stand on ``z = 0``).  Around
it, the original writes a one-link URDF (method §4):

* collision: the mesh file itself at the origin.  pybullet turns each ``o`` group of the
  OBJ into one convex hull (GPNet's meshes are already convex decompositions);
* mass (kg) = 2 × the mesh's volume (m³), the volume being trimesh's signed volume of the
  whole file (overlapping pieces counted twice, as the original does);
* centre of mass: the area-weighted surface centroid (trimesh's ``centroid``, not its
  ``center_mass``);
* inertia: a 0.001 diagonal that pybullet's default URDF flags ignore: pybullet uses the
  solid-box inertia of the collision shape's bounding box (grown by its margins) instead.

The numbers are written with Python's shortest round-trip ``repr``, which is how the
original's URDFs read (checked against GPNet's released URDFs).
"""

from __future__ import annotations

import dataclasses
import os
import warnings
from pathlib import Path

import numpy as np

from gpnet.errors import MeshError

#: Mass per unit mesh volume (kg/m³) in GPNet's object URDFs.
GPNET_MASS_PER_VOLUME = 2.0
#: The inertia diagonal written into the URDF (kg·m²); ignored by pybullet's default flags.
GPNET_URDF_INERTIA = 0.001


@dataclasses.dataclass(frozen=True)
class GpnetObject:
    """The physical attributes GPNet's simulator gives a mesh.

    Attributes:
        mesh_path: absolute path of the mesh file (loaded as is).
        object_id: the file's stem.
        mass: kg, ``GPNET_MASS_PER_VOLUME × volume``.
        centre_of_mass: ``(3,)`` float64, m, object/world frame (area-weighted surface centroid).
    """

    mesh_path: Path
    object_id: str
    mass: float
    centre_of_mass: tuple[float, float, float]


def load_gpnet_object(mesh_path: str | os.PathLike, mass_per_volume: float = GPNET_MASS_PER_VOLUME) -> GpnetObject:
    """Read a mesh and compute its GPNet mass and centre of mass.

    Raises:
        MeshError: the file is missing, unreadable, empty, or has no positive volume.
    """
    import trimesh

    path = Path(mesh_path).resolve()
    if not path.is_file():
        raise MeshError(f"{path}: no such mesh file")
    try:
        mesh = trimesh.load(str(path), force="mesh")
    except Exception as exc:  # trimesh raises many kinds; all mean "unreadable"
        raise MeshError(f"{path}: cannot read the mesh ({exc})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise MeshError(f"{path}: the mesh has no faces")
    with warnings.catch_warnings():  # trimesh divides by a zero volume before we can reject it
        warnings.simplefilter("ignore", RuntimeWarning)
        volume = float(mesh.volume)
        centroid = np.asarray(mesh.centroid, dtype=np.float64)
    if not (np.isfinite(volume) and volume > 0):
        raise MeshError(f"{path}: the mesh has no positive volume ({volume!r} m³); is it closed and outward-facing?")
    if not np.all(np.isfinite(centroid)):
        raise MeshError(f"{path}: the mesh's centroid is not finite")
    return GpnetObject(path, path.stem, float(volume * mass_per_volume), tuple(float(c) for c in centroid))


def gpnet_object_urdf(obj: GpnetObject) -> str:
    """The URDF text the original writes for ``obj`` (mesh referenced by absolute path)."""
    if any(ch in str(obj.mesh_path) for ch in '"<>&'):
        raise MeshError(f"{obj.mesh_path}: the path cannot be written into a URDF (quote or markup character)")
    cx, cy, cz = obj.centre_of_mass
    i = GPNET_URDF_INERTIA
    return (
        '<?xml version="1.0"?>\n'
        f'<robot name="{obj.object_id}">\n'
        '  <link name="base">\n'
        '    <collision>\n'
        f'      <geometry><mesh filename="{obj.mesh_path}"/></geometry>\n'
        '      <origin xyz="0 0 0"/>\n'
        '    </collision>\n'
        '    <inertial>\n'
        f'      <mass value="{obj.mass!r}"/>\n'
        f'      <inertia ixx="{i}" ixy="0" ixz="0" iyy="{i}" iyz="0" izz="{i}"/>\n'
        f'      <origin xyz="{cx!r} {cy!r} {cz!r}"/>\n'
        '    </inertial>\n'
        '  </link>\n'
        '</robot>\n'
    )


def write_gpnet_object_urdf(obj: GpnetObject, folder: str | os.PathLike) -> Path:
    """Write ``<folder>/<object_id>.urdf`` (a scratch file next to nothing the user owns)."""
    from gpnet.io import atomic_write_text

    path = Path(folder) / f"{obj.object_id}.urdf"
    atomic_write_text(path, gpnet_object_urdf(obj))
    return path
