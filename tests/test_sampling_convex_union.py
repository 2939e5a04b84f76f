"""Exact exits from a union of convex parts (gpnet.sampling.ConvexUnion)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from gpnet.errors import MeshError
from gpnet.quality import force_closure
from gpnet.sampling import ConvexUnion, exit_points, sample_contact_pairs


def split_box(gap: float = 0.0) -> list[trimesh.Trimesh]:
    """A 10 × 4 × 4 cm box cut at x = 0 into two halves, ``gap`` apart (coplanar cut faces)."""
    left = trimesh.creation.box([0.05, 0.04, 0.04])
    left.apply_translation([-0.025 - gap / 2, 0, 0])
    right = trimesh.creation.box([0.05, 0.04, 0.04])
    right.apply_translation([0.025 + gap / 2, 0, 0])
    return [left, right]


def crossed_parts() -> list[trimesh.Trimesh]:
    return [trimesh.creation.box([0.1, 0.04, 0.04]), trimesh.creation.box([0.04, 0.1, 0.04])]


def _inside_any(parts, points):
    inside = np.zeros(len(points), dtype=bool)
    for part in parts:
        inside |= part.contains(points)
    return inside


@pytest.mark.parametrize("gap", [0.0, 5e-6])
def test_rays_cross_cut_planes_and_slits(gap):
    union = ConvexUnion.from_parts(split_box(gap))
    assert union.n_parts == 2 and len(union.offsets) == 12  # 6 planes per box, not 12 triangles
    origins = np.array([[-0.05 - gap / 2, 0.0, 0.0], [-0.04, -0.02, 0.01], [0.01, 0.0, 0.02]])
    directions = np.array([[1.0, 0, 0], [0.6, 0.8, 0], [0, 0, -1.0]])
    t, plane = union.exits(origins, directions)
    np.testing.assert_allclose(t, [0.1 + gap, 0.05, 0.04], atol=1e-12)
    np.testing.assert_allclose(union.normals[plane], [[1, 0, 0], [0, 1, 0], [0, 0, -1]], atol=1e-12)
    # a ray that starts outside every part is a miss
    t, plane = union.exits(np.array([[0.0, 0.0, 0.5]]), np.array([[0.0, 0, 1.0]]))
    assert np.isinf(t[0]) and plane[0] == -1
    # a point on the cut is inside the union but on the surface of both halves
    assert not union.contains(np.array([[0.0, 0.0, 0.0]]), margin=1e-9)[0] or gap == 0.0
    assert union.contains(np.array([[0.01, 0.0, 0.0]]))[0]


def test_contacts_are_never_on_cut_faces():
    parts = split_box(2e-6)
    pairs = sample_contact_pairs(None, 400, 0.5, 0.2, np.random.default_rng(0), parts=parts)
    assert len(pairs) == 400
    for points, normals in ((pairs.c1, pairs.n1), (pairs.c2, pairs.n2)):
        on_cut = (np.abs(points[:, 0]) < 1e-5) & (np.abs(normals[:, 0]) > 0.5)
        assert not np.any(on_cut)
        np.testing.assert_allclose(np.abs(points).max(axis=1) >= 0.02 - 1e-9, True)
    assert np.all(force_closure(pairs.contacts, pairs.normals, 0.5, strict=False))


def test_union_agrees_with_crossing_counts_on_overlapping_boxes():
    parts = crossed_parts()
    union = ConvexUnion.from_parts(parts)
    pairs = sample_contact_pairs(None, 500, 0.5, 0.2, np.random.default_rng(1), parts=union)
    step = 1e-4
    assert not np.any(_inside_any(parts, pairs.c2 + step * pairs.v))
    assert not np.any(_inside_any(parts, pairs.c1 + step * pairs.n1))
    assert np.all(_inside_any(parts, pairs.c2 - step * pairs.v))
    # the mesh of overlapping shells, ray-cast with crossing counts, gives the same exits,
    # except (its documented limit) for rays that start or end on the coplanar twin faces of
    # the crossing
    mesh = trimesh.util.concatenate(parts)
    faces, points, _ = exit_points(mesh, pairs.c1, pairs.v, engine="numpy")

    def on_twin(p):
        return (np.abs(np.abs(p[:, 2]) - 0.02) < 1e-12) & np.all(np.abs(p[:, :2]) < 0.02, axis=1)

    twin = on_twin(pairs.c1) | on_twin(pairs.c2)
    assert 0 < twin.mean() < 0.5
    agree = (faces >= 0) & (np.abs(points - pairs.c2).max(axis=1) < 1e-9)
    assert agree[~twin].mean() > 0.97  # (and rays grazing the crossing's inner edges)


def test_surface_draws_are_area_uniform_on_the_union():
    from gpnet.sampling import propose_contact_pairs

    pairs, _ = propose_contact_pairs(None, 20000, 0.5, 0.2, np.random.default_rng(4), parts=crossed_parts())
    c1 = pairs.c1
    # the crossing's top and bottom (2 × 4 × 4 cm², each covered by both boxes) are 1/9 of the
    # union's outer surface (288 cm²): internal walls are never drawn, twin faces not twice
    twin = (np.abs(np.abs(c1[:, 2]) - 0.02) < 1e-12) & np.all(np.abs(c1[:, :2]) < 0.02, axis=1)
    expected = 32.0 / 288.0
    assert abs(twin.mean() - expected) < 4 * np.sqrt(expected * (1 - expected) / len(c1))
    assert len(c1) > 0.75 * 20000 * 288 / 352  # only internal walls (64 of 352 cm²) and misses are lost


def test_empty_parts_are_rejected():
    with pytest.raises(MeshError):
        ConvexUnion.from_parts([])


def test_gpnet_convex_decomposition(shared_dir):
    from gpnet.objects.loading import load_obj_groups

    path = shared_dir / "objects" / "gpnet-train" / "162201dfe14b73f0281365259d1cf342.obj"
    if not path.is_file():
        pytest.skip("GPNet mesh absent")
    parts = [trimesh.Trimesh(g.vertices, g.faces) for g in load_obj_groups(path)]
    assert len(parts) == 22
    union = ConvexUnion.from_parts(parts)
    pairs = sample_contact_pairs(None, 300, 0.5, 0.085, np.random.default_rng(2), parts=union)
    assert len(pairs) == 300
    _, distance, _ = trimesh.proximity.closest_point(union.surface, np.concatenate([pairs.c1, pairs.c2]))
    assert distance.max() < 1e-5
    # contacts lie on the union's outer surface (a few near creases may graze another part)
    step = 3e-4
    assert np.mean(_inside_any(parts, pairs.c2 + step * pairs.v)) < 0.02
    assert np.mean(_inside_any(parts, pairs.c1 + step * pairs.n1)) < 0.02
    # whereas ray casting the concatenated pieces' first exit face lands inside the object often
    mesh = trimesh.util.concatenate(parts)
    _, naive_exit, _ = exit_points(mesh, pairs.c1, pairs.v, winding=False)
    ok = np.all(np.isfinite(naive_exit), axis=1)
    assert np.mean(_inside_any(parts, naive_exit[ok] + step * pairs.v[ok])) > 0.1
