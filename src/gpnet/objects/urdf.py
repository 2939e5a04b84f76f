"""Writers for a prepared object's files: OBJ meshes (one ``o`` group per convex part)
and the URDF.

pybullet loads an OBJ collision mesh with several ``o`` groups as a compound of one
convex hull per group, which is how ``collision.obj`` encodes the convex parts.  The URDF
carries the inertial (mass, COM, full inertia tensor about the COM in object-frame axes)
and the friction coefficients in ``<contact>`` (lateral, spinning, rolling), so
``loadURDF`` needs no run-time ``changeDynamics``.  Note: pybullet uses the URDF inertia
only with ``flags=p.URDF_USE_INERTIA_FROM_FILE``; without it it substitutes the inertia of
the collision shape's bounding box (mass and COM are always taken from the file).
pybullet's ``getBasePositionAndOrientation`` reports the pose of the *inertial* frame
(at the COM, rotated to the principal axes of the inertia tensor), not the object frame:
compose it with the inverse of ``getDynamicsInfo(body, -1)[3:5]`` to get the object pose.
"""

from __future__ import annotations

import io
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import trimesh

from gpnet.io.atomic import atomic_write_text

_FLOAT = "%.10g"


def obj_text(parts: list[trimesh.Trimesh], group_prefix: str = "part") -> str:
    """OBJ text: one ``o <prefix>_<k>`` group per mesh, 1-based global indices, no normals."""
    out = io.StringIO()
    out.write("# gpnet prepared object\n")
    offset = 1
    for k, part in enumerate(parts):
        out.write(f"o {group_prefix}_{k}\n")
        vertices = np.asarray(part.vertices, dtype=np.float64)
        out.write("".join(f"v {x:.10g} {y:.10g} {z:.10g}\n" for x, y, z in vertices))
        faces = np.asarray(part.faces, dtype=np.int64) + offset
        out.write("".join(f"f {a} {b} {c}\n" for a, b, c in faces))
        offset += len(vertices)
    return out.getvalue()


def write_obj(path: str | Path, parts: list[trimesh.Trimesh], group_prefix: str = "part") -> None:
    atomic_write_text(path, obj_text(parts, group_prefix))


def posed_parts_obj_text(parts: list[trimesh.Trimesh], pose) -> str:
    """OBJ text of convex ``parts`` (object frame) moved by ``pose`` ``(4, 4)`` world ← object:
    one ``o part_<k>`` group per part, so pybullet (and GPNet's simulator, which loads a
    mesh "as is" standing on ``z = 0``) sees the compound of the parts' hulls."""
    pose = np.asarray(pose, dtype=np.float64)
    lines, offset = [], 1
    for k, part in enumerate(parts):
        vertices = np.asarray(part.vertices, dtype=np.float64) @ pose[:3, :3].T + pose[:3, 3]
        lines.append(f"o part_{k}")
        lines.extend(f"v {x:.9f} {y:.9f} {z:.9f}" for x, y, z in vertices)
        lines.extend(f"f {a + offset} {b + offset} {c + offset}" for a, b, c in np.asarray(part.faces))
        offset += len(vertices)
    return "\n".join(lines) + "\n"


def write_posed_parts(parts: list[trimesh.Trimesh], pose, path: str | Path) -> Path:
    """Write :func:`posed_parts_obj_text` to ``path`` atomically; returns ``path``."""
    atomic_write_text(path, posed_parts_obj_text(parts, pose))
    return Path(path)


def _vec(values) -> str:
    return " ".join(f"{float(v):.10g}" for v in values)


def urdf_text(
    name: str,
    mass: float,
    com: np.ndarray,
    inertia: np.ndarray,
    friction: float,
    spinning_friction: float,
    rolling_friction: float,
    visual: str = "mesh.obj",
    collision: str = "collision.obj",
) -> str:
    """URDF of a single rigid link ``base``: visual mesh, collision mesh (paths relative
    to the URDF), inertial at ``com`` (3,) m with ``inertia`` (3, 3) kg m^2 about it."""
    i = np.asarray(inertia, dtype=np.float64)
    return f"""<?xml version="1.0"?>
<robot name={quoteattr(name)}>
  <link name="base">
    <contact>
      <lateral_friction value="{friction:.10g}"/>
      <spinning_friction value="{spinning_friction:.10g}"/>
      <rolling_friction value="{rolling_friction:.10g}"/>
    </contact>
    <inertial>
      <origin xyz="{_vec(com)}" rpy="0 0 0"/>
      <mass value="{mass:.10g}"/>
      <inertia ixx="{i[0, 0]:.10g}" ixy="{i[0, 1]:.10g}" ixz="{i[0, 2]:.10g}" iyy="{i[1, 1]:.10g}" iyz="{i[1, 2]:.10g}" izz="{i[2, 2]:.10g}"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename={quoteattr(visual)} scale="1 1 1"/>
      </geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <mesh filename={quoteattr(collision)} scale="1 1 1"/>
      </geometry>
    </collision>
  </link>
</robot>
"""
