"""gpnet.objects.physics: mass properties against closed-form solids."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from gpnet.errors import MeshError
from gpnet.objects.physics import mass_properties


@pytest.mark.parametrize("density", [1.0, 2000.0])
def test_box_matches_closed_form(density):
    a, b, c = 0.1, 0.07, 0.04
    box = trimesh.creation.box(extents=(a, b, c))
    box.apply_translation([0.01, -0.02, 0.03])
    props = mass_properties(box, density)
    mass = density * a * b * c
    assert props.mass == pytest.approx(mass)
    assert props.com == pytest.approx([0.01, -0.02, 0.03])
    expected = mass / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    assert np.allclose(props.inertia, expected, rtol=1e-9, atol=1e-15)  # about the COM, not the origin


def test_rotated_cylinder_tensor_rotates():
    r, h, density = 0.03, 0.12, 2000.0
    cylinder = trimesh.creation.cylinder(radius=r, height=h, sections=256)
    rotation = trimesh.transformations.rotation_matrix(0.7, [1, 1, 0])
    props = mass_properties(cylinder, density)
    mass = density * np.pi * r * r * h
    assert props.mass == pytest.approx(mass, rel=1e-3)
    axial, lateral = mass * r * r / 2, mass * (3 * r * r + h * h) / 12
    assert np.diag(props.inertia) == pytest.approx([lateral, lateral, axial], rel=2e-3)
    rotated = cylinder.copy()
    rotated.apply_transform(rotation)
    R = rotation[:3, :3]
    assert np.allclose(mass_properties(rotated, density).inertia, R @ props.inertia @ R.T, rtol=1e-6, atol=1e-12)


def test_open_mesh_is_rejected():
    box = trimesh.creation.box()
    with pytest.raises(MeshError, match="closed"):
        mass_properties(trimesh.Trimesh(box.vertices, box.faces[1:]), 1.0)
