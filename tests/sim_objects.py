"""Small prepared objects for the simulator tests: boxes through the real objects stage.

:func:`make_box_object` runs :func:`gpnet.objects.prepare_object` on a box mesh (sizes kept
as given: ``scale_policy="none"``, one convex part), so the simulator is tested on exactly
the folders it meets in the pipeline (``object.urdf`` + ``collision.obj`` with ``o``
groups + inertial).  Object frame = box centre.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import trimesh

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
