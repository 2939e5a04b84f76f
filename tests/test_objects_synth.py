"""gpnet.objects.synth: every category is closed, upright, within the size rule, seeded."""

from __future__ import annotations

import numpy as np
import pytest

from gpnet.errors import ConfigError
from gpnet.objects.decompose import concavity, decomposition_iou
from gpnet.objects.synth import CATEGORIES, lathe_parts, synthesize, synthesize_objects, write_synthesized
from gpnet.objects.loading import load_mesh


@pytest.mark.parametrize("category", sorted(CATEGORIES))
def test_category_is_watertight_upright_and_in_size_limits(category):
    meshes = synthesize(category, 4, seed=3)
    assert len(meshes) == 4
    for mesh in meshes:
        assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
        assert 0.060 < mesh.extents.min() and mesh.extents.max() < 0.150
        assert mesh.bounds[0, 2] == pytest.approx(0.0, abs=1e-9)
        assert np.abs(mesh.bounds[:, :2].mean(axis=0)).max() < 1e-9
    # Different objects of a category differ.
    assert not np.allclose(meshes[0].extents, meshes[1].extents)


def test_mug_has_a_handle_and_bowl_is_hollow():
    mug = synthesize("mug", 1, 0)[0]
    assert mug.euler_number == 0  # genus 1: the handle makes a through-hole
    assert synthesize("can", 1, 0)[0].euler_number == 2
    bowl = synthesize("bowl", 1, 0)[0]
    assert bowl.volume < 0.5 * bowl.convex_hull.volume


def test_seeded_and_prefix_stable():
    a = synthesize("bottle", 3, seed=5)
    b = synthesize("bottle", 1, seed=5)
    c = synthesize("bottle", 1, seed=6)
    assert np.array_equal(a[0].vertices, b[0].vertices)
    assert not np.allclose(a[0].extents, c[0].extents)


def test_bad_arguments():
    with pytest.raises(ConfigError, match="unknown category"):
        synthesize("teapot", 1, 0)
    with pytest.raises(ConfigError, match="count"):
        synthesize("box", -1, 0)


def test_written_meshes_reload(tmp_path):
    paths = write_synthesized("glass", 2, 0, tmp_path)
    assert [p.name for p in paths] == ["glass-s0-000.obj", "glass-s0-001.obj"]
    original = synthesize("glass", 1, 0)[0]
    assert load_mesh(paths[0]).volume == pytest.approx(original.volume, rel=1e-6)


@pytest.mark.parametrize("category", sorted(CATEGORIES))
def test_constructive_parts_are_convex_and_cover_the_mesh(category):
    (obj,) = synthesize_objects(category, 1, seed=1)
    assert obj.object_id == f"{category}-s1-000"
    assert all(concavity(p) < 1e-9 for p in obj.parts)
    assert decomposition_iou(obj.mesh, obj.parts, 20_000, np.random.default_rng(0)) > 0.93
    lo = np.min([p.bounds[0] for p in obj.parts], axis=0)
    hi = np.max([p.bounds[1] for p in obj.parts], axis=0)
    assert np.allclose(lo, obj.mesh.bounds[0], atol=1e-3) and np.allclose(hi, obj.mesh.bounds[1], atol=1e-3)


def test_lathe_parts_of_a_tube_against_closed_form():
    # A straight tube (outer radius 0.04, inner 0.03, height 0.1): one slab, hollow.
    profile = [(0.03, 0.0), (0.04, 0.0), (0.04, 0.1), (0.03, 0.1)]
    parts = lathe_parts(profile, tolerance=5e-4)
    k = len(parts)
    assert 0.03 * (1 - np.cos(np.pi / k)) <= 5e-4  # chord within tolerance
    volume = np.pi * (0.04**2 - 0.03**2) * 0.1
    assert sum(p.volume for p in parts) == pytest.approx(volume, rel=0.03)


def test_bundled_objects_prepare_with_their_convex_parts(tmp_path):
    from gpnet.objects import prepare_object
    from gpnet.objects.bundled import bundled_objects

    folder = bundled_objects(tmp_path / "src", count=8, seed=0)
    files = sorted(folder.glob("*.obj"))
    assert len(files) == 8 and {f.name.split("-")[0] for f in files} == set(CATEGORIES)
    stamp = {f: f.stat().st_mtime_ns for f in files}
    bundled_objects(folder, count=8, seed=0)  # identical content: untouched
    assert {f: f.stat().st_mtime_ns for f in files} == stamp
    mug = next(f for f in files if f.name.startswith("mug-"))
    obj = prepare_object(mug, tmp_path / "out")
    assert obj.metadata["collision"]["method"] == "convex-groups"
    assert obj.mesh.is_watertight and obj.scale == 1.0
    reference = synthesize("mug", 1, 0)[0]
    assert obj.mesh.volume == pytest.approx(reference.volume, rel=0.1)
