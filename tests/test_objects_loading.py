"""gpnet.objects.loading: formats, repair, and rejection of bad files with a reason."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from gpnet.errors import MeshError
from gpnet.objects.loading import boundary_edges, fill_small_holes, load_mesh, load_obj_groups, repair_mesh


def _box(extents=(0.1, 0.08, 0.07)) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=extents)


@pytest.mark.parametrize("suffix", [".obj", ".stl", ".ply", ".off", ".glb"])
def test_formats_load_closed_with_same_volume(tmp_path, suffix):
    box = _box()
    path = tmp_path / f"box{suffix}"
    box.export(path)
    mesh = load_mesh(path)
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(box.volume, rel=1e-6)


def test_glb_scene_is_flattened_with_transforms(tmp_path):
    scene = trimesh.Scene()
    a, b = _box((0.05, 0.05, 0.05)), _box((0.05, 0.05, 0.05))
    scene.add_geometry(a, node_name="a", geom_name="a")
    scene.add_geometry(b, node_name="b", geom_name="b", transform=trimesh.transformations.translation_matrix([0.2, 0, 0]))
    path = tmp_path / "scene.glb"
    scene.export(path)
    mesh = load_mesh(path)
    assert mesh.volume == pytest.approx(2 * 0.05**3, rel=1e-6)
    assert mesh.bounds[1, 0] == pytest.approx(0.225, abs=1e-6)  # the second box moved


def _write_obj(path, vertices, faces):
    lines = [f"v {float(x):.17g} {float(y):.17g} {float(z):.17g}" for x, y, z in vertices] + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_repair_merges_drops_degenerate_and_duplicates_and_fixes_winding(tmp_path):
    box = _box()
    # Unmerged vertices (a "triangle soup"), a flipped face, a duplicate and a degenerate face.
    soup_v = box.vertices[box.faces].reshape(-1, 3)
    soup_f = np.arange(len(soup_v)).reshape(-1, 3)
    soup_f[0] = soup_f[0][::-1]
    soup_f = np.vstack([soup_f, soup_f[1], [0, 0, 1]])
    mesh = load_mesh(_write_obj(tmp_path / "soup.obj", soup_v, soup_f))
    assert len(mesh.vertices) == 8 and len(mesh.faces) == 12
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(box.volume, rel=1e-9)


def test_inside_out_mesh_is_turned_outward():
    box = _box()
    box.invert()
    assert box.volume < 0
    assert repair_mesh(box).volume == pytest.approx(-box.volume)


def test_small_hole_is_filled_large_hole_rejected(tmp_path):
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    one_face_missing = trimesh.Trimesh(sphere.vertices, sphere.faces[1:], process=False)
    mesh = repair_mesh(one_face_missing, "holed")
    assert mesh.is_watertight
    assert mesh.volume == pytest.approx(sphere.volume, rel=1e-3)
    # An open hemisphere: the rim is far larger than half the bounding-box diagonal.
    keep = sphere.triangles_center[:, 2] > 0
    hemisphere = trimesh.Trimesh(sphere.vertices, sphere.faces[keep], process=False)
    with pytest.raises(MeshError, match=r"open\.obj: open surface: a hole with perimeter"):
        load_mesh(_write_obj(tmp_path / "open.obj", hemisphere.vertices, hemisphere.faces))


def test_fill_small_holes_winding_matches():
    box = _box()
    side = box.facets[int(np.argmax(box.facets_normal[:, 0]))]  # the two triangles of the +x side
    holed = trimesh.Trimesh(box.vertices, np.delete(box.faces, side, axis=0), process=False)
    assert len(boundary_edges(holed.faces)) == 4
    filled, count, largest = fill_small_holes(holed, max_perimeter=10.0)
    assert count == 1 and largest == 0.0
    assert filled.is_watertight and filled.is_winding_consistent
    assert filled.volume == pytest.approx(box.volume)
    _, count, largest = fill_small_holes(holed, max_perimeter=1e-3)
    assert count == 0 and largest == pytest.approx(2 * (0.08 + 0.07))


@pytest.mark.parametrize(
    "name,content,reason",
    [
        ("empty.obj", b"", "empty mesh"),
        ("blank.stl", b"   \n\n", "empty mesh"),
        ("comments.obj", b"# nothing here\n", "empty mesh"),
        ("nan.obj", b"v nan 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n", "non-finite vertex"),
        ("inf.obj", b"v inf 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\nf 1 4 2\nf 2 4 3\n", "non-finite vertex"),
        ("flat.obj", b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n", "zero volume"),
        ("point.obj", b"v 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\n", "zero volume"),
        ("mesh.xyz", b"1 2 3\n", "unsupported mesh format"),
    ],
)
def test_bad_files_are_rejected_with_reason(tmp_path, name, content, reason):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(MeshError) as info:
        load_mesh(path)
    message = str(info.value)
    assert str(path) in message and reason in message
    assert "\n" not in message


@pytest.mark.parametrize("suffix", [".obj", ".stl", ".ply", ".off", ".glb"])
def test_binary_garbage_is_rejected(tmp_path, suffix):
    path = tmp_path / f"garbage{suffix}"
    path.write_bytes(np.random.default_rng(7).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    with pytest.raises(MeshError) as info:
        load_mesh(path)
    assert str(path) in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(MeshError, match="file not found"):
        load_mesh(tmp_path / "nope.obj")


def test_obj_groups_are_split_with_polygons_and_negative_indices(tmp_path):
    text = "o a\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\no b\nv 0 0 1\nv 1 0 1\nv 0 1 1\nf -3 -2 -1\n"
    path = tmp_path / "groups.obj"
    path.write_text(text)
    groups = load_obj_groups(path)
    assert [len(g.faces) for g in groups] == [2, 1]
    assert np.allclose(groups[1].vertices[:, 2], 1.0)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), flips=st.integers(0, 40))
def test_repair_is_invariant_to_face_order_flips_and_duplicated_vertices(seed, flips):
    """Shuffled faces, randomly flipped windings and split vertices all repair to the
    same closed solid."""
    rng = np.random.default_rng(seed)
    reference = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    faces = reference.faces[rng.permutation(len(reference.faces))].copy()
    flip = rng.choice(len(faces), size=min(flips, len(faces) - 1), replace=False)
    faces[flip] = faces[flip][:, ::-1]
    soup = reference.vertices[faces].reshape(-1, 3)  # every face with its own vertices
    mesh = repair_mesh(trimesh.Trimesh(soup, np.arange(len(soup)).reshape(-1, 3), process=False))
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert len(mesh.vertices) == len(reference.vertices)
    assert mesh.volume == pytest.approx(reference.volume, rel=1e-9)
