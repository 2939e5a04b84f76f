"""Small prepared objects for the simulator tests: boxes through the real objects stage.

:func:`make_box_object` runs :func:`gpnet.objects.prepare_object` on a box mesh (sizes kept
as given: ``scale_policy="none"``, one convex part), so the simulator is tested on exactly
the folders it meets in the pipeline (``object.urdf`` + ``collision.obj`` with ``o``
groups + inertial).  Object frame = box centre.

:func:`write_part_obj` writes a mesh as a GPNet-style OBJ (one ``o part_0`` group), used as
it is by the GPNet protocol; :func:`side_grasps` are that protocol's simplest grasps.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import trimesh

from gpnet.grasp import CentreConvention, Grasps
from gpnet.objects import ObjectConfig, PreparedObject, prepare_object
from gpnet.objects.normalise import NormalisationWarning


def make_box_object(folder: Path, extents=(0.05, 0.05, 0.08), density: float = 400.0,
                    friction: float = 0.5, spinning_friction: float = 0.1, rolling_friction: float = 0.1,
                    name: str = "box") -> PreparedObject:
    """A prepared box of ``extents`` (m) and ``density`` (kg/m³) in ``folder/name``."""
    config = ObjectConfig(density=density, friction=friction, spinning_friction=spinning_friction,
                          rolling_friction=rolling_friction, scale_policy="none", decomposition="none")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NormalisationWarning)  # test boxes may break the size rule
        return prepare_object(trimesh.creation.box(extents=extents), folder, config, object_id=name, force=True)


def standing_pose(box: PreparedObject, x: float = 0.0, y: float = 0.0) -> np.ndarray:
    """World ← object pose of the box, axes unchanged, resting on ``z = 0`` at ``(x, y)``."""
    pose = np.eye(4)
    pose[:3, 3] = (x, y, -float(box.mesh.bounds[0, 2]))
    return pose


def write_part_obj(mesh: trimesh.Trimesh, path: Path) -> Path:
    """Write ``mesh`` to ``path`` as an OBJ of one ``o part_0`` group; returns ``path``."""
    text = trimesh.exchange.obj.export_obj(mesh, include_normals=False, include_texture=False)
    path.write_text("o part_0\n" + text)
    return path


def side_grasps(centres) -> Grasps:
    """Grasps at ``centres`` ``(N, 3)`` (m, SIMULATOR convention) closing along world X,
    palm up (approach from above): the identity orientation."""
    centres = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
    quaternions = np.tile([1.0, 0.0, 0.0, 0.0], (len(centres), 1))
    return Grasps.from_centre_quaternion(centres, quaternions, convention=CentreConvention.SIMULATOR)
