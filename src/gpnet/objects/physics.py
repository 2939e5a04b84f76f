"""Mass properties of a solid mesh of uniform density.

Mass = volume x density, centre of mass = volume centroid, inertia tensor about the
centre of mass with the object-frame axes (trimesh's exact polyhedral integrals).
Units: kg, m, kg m^2.  (The original GPNet URDFs used mass = 2 x volume in m^3, i.e. a
density of 2000 kg/m^3 scaled by 1e-3, the area-weighted surface centroid as COM and a
dummy inertia of 0.001; gpnet uses the physically consistent solid values.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from gpnet.errors import MeshError


@dataclass(frozen=True)
class MassProperties:
    """volume (m^3), mass (kg), com (3,) m, inertia (3, 3) kg m^2 about com."""

    volume: float
    mass: float
    com: np.ndarray
    inertia: np.ndarray


def mass_properties(mesh: trimesh.Trimesh, density: float) -> MassProperties:
    """Mass properties of the closed ``mesh`` (metres, object frame) at ``density`` kg/m^3."""
    if not mesh.is_watertight:
        raise MeshError("mass properties need a closed (watertight) mesh")
    props = trimesh.triangles.mass_properties(mesh.triangles, density=density)
    volume = float(props.volume)
    if volume <= 0:
        raise MeshError(f"mass properties: non-positive volume {volume:.3g}")
    inertia = np.asarray(props.inertia, dtype=np.float64)
    inertia = 0.5 * (inertia + inertia.T)
    return MassProperties(
        volume=volume,
        mass=float(props.mass),
        com=np.asarray(props.center_mass, dtype=np.float64),
        inertia=inertia,
    )
