"""gpnet.objects.decompose: convex inputs stay whole, V-HACD / CoACD parts, the cache."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from gpnet.objects.decompose import (
    cache_key,
    coacd_available,
    concavity,
    decompose,
    decomposition_iou,
    hull_depths,
    inside_parts,
    resolve_method,
    vhacd_decompose,
)


pytestmark = pytest.mark.usefixtures("private_cache")


def l_shape() -> trimesh.Trimesh:
    """A concave L-shaped prism (metres): the L lies in the x-z plane, 0.04 thick in y."""
    outline = np.array([[-0.06, -0.02], [0.06, -0.02], [0.06, 0.02], [-0.02, 0.02], [-0.02, 0.12], [-0.06, 0.12]])
    fan = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5]])
    prism = trimesh.creation.extrude_triangulation(outline, fan, height=0.04)  # extruded along z
    prism.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))  # z -> -y
    assert prism.is_watertight and prism.volume > 0
    return prism


def test_hull_depths_match_naive_loop(rng):
    hull = trimesh.creation.icosphere(subdivisions=1, radius=0.05)
    points = rng.uniform(-0.06, 0.06, size=(200, 3))
    naive = np.array([min(np.dot(n, v - p) for n, v in zip(hull.face_normals, hull.triangles[:, 0])) for p in points])
    assert np.allclose(hull_depths(points, hull, chunk=17), naive)
    assert np.array_equal(inside_parts(points, [hull]), naive >= 0)


def test_convexity_measure():
    box = trimesh.creation.box(extents=(0.1, 0.05, 0.03))
    assert concavity(box) == pytest.approx(0.0, abs=1e-12)
    assert concavity(l_shape()) > 0.01


def test_convex_input_stays_one_part(tmp_path):
    box = trimesh.creation.box(extents=(0.1, 0.05, 0.03))
    result = decompose(box, "vhacd", cache_dir=tmp_path)
    assert result.method == "convex" and len(result.parts) == 1 and not result.cached
    assert np.array_equal(result.parts[0].vertices, box.vertices)
    assert not any(tmp_path.iterdir())  # nothing computed, nothing cached


def test_none_keeps_the_concave_mesh_whole(tmp_path):
    result = decompose(l_shape(), "none", cache_dir=tmp_path)
    assert result.method == "none" and len(result.parts) == 1


def test_vhacd_parts_convex_and_cached(tmp_path):
    mesh = l_shape()
    first = decompose(mesh, "vhacd", cache_dir=tmp_path, vhacd_resolution=50_000)
    assert first.method == "vhacd" and not first.cached and len(first.parts) >= 2
    assert all(p.is_watertight and concavity(p) < 1e-9 for p in first.parts)
    assert decomposition_iou(mesh, first.parts, 20_000, np.random.default_rng(0)) > 0.8
    second = decompose(mesh, "vhacd", cache_dir=tmp_path, vhacd_resolution=50_000)
    assert second.cached and second.seconds == pytest.approx(first.seconds)
    assert all(np.allclose(a.vertices, b.vertices) for a, b in zip(first.parts, second.parts))
    # A corrupt entry is recomputed, not trusted.
    (entry,) = (tmp_path / "vhacd").glob("*.npz")
    entry.write_bytes(b"not an npz")
    assert not decompose(mesh, "vhacd", cache_dir=tmp_path, vhacd_resolution=50_000).cached


def test_cache_key_depends_on_mesh_method_and_params():
    mesh = l_shape()
    moved = mesh.copy()
    moved.apply_translation([1e-6, 0, 0])
    keys = {
        cache_key(mesh, "vhacd", {"resolution": 100_000}),
        cache_key(mesh, "vhacd", {"resolution": 50_000}),
        cache_key(moved, "vhacd", {"resolution": 100_000}),
        cache_key(mesh, "coacd", {"resolution": 100_000}),
    }
    assert len(keys) == 4


def test_default_cache_dir_follows_env(tmp_path, monkeypatch):
    monkeypatch.setenv("GPNET_CACHE_DIR", str(tmp_path / "root"))
    decompose(l_shape(), "vhacd", vhacd_resolution=20_000)
    assert list((tmp_path / "root" / "decomposition" / "vhacd").glob("*.npz"))


@pytest.mark.skipif(not coacd_available(), reason="coacd not installed")
def test_coacd_parts_and_vhacd_after_coacd_import(tmp_path):
    mesh = l_shape()
    result = decompose(mesh, "coacd", cache_dir=tmp_path)
    assert result.method == "coacd" and 2 <= len(result.parts) <= 32
    assert decomposition_iou(mesh, result.parts, 20_000, np.random.default_rng(0)) > 0.9
    assert resolve_method("auto") == "coacd"
    # pybullet.vhacd returns nothing once coacd is loaded in-process; the fallback must work.
    import coacd  # noqa: F401

    assert len(vhacd_decompose(mesh, 20_000)) >= 2
