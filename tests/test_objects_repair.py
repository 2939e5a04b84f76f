"""gpnet.objects.repair: meshes the strict clean-up refuses are repaired faithfully or
refused with one line; unreadable files are one-line errors."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
import trimesh

from gpnet.errors import ConfigError, MeshError
from gpnet.objects.loading import load_mesh, repair_mesh
from gpnet.objects.prepare import ObjectConfig, prepare_batch, prepare_object
from gpnet.objects.repair import MAX_HAUSDORFF, MIN_IOU, non_manifold_edges, repair_solid, winding_numbers

SIDE = 0.1


def _cube() -> trimesh.Trimesh:
    return trimesh.creation.box(extents=(SIDE, SIDE, SIDE))


def _write_obj(path, mesh):
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in mesh.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.faces]
    path.write_text("\n".join(lines) + "\n")
    return path


def duplicated_face_cube() -> trimesh.Trimesh:
    """A cube whose +x side is stored twice, the copy split along the other diagonal: the
    side's four edges are each shared by three faces."""
    cube = _cube()
    side = cube.faces[cube.facets[int(np.argmax(cube.facets_normal[:, 0]))]]
    diagonal = np.intersect1d(side[0], side[1])
    corners = np.setdiff1d(np.unique(side), diagonal)
    copy = [[corners[0], corners[1], diagonal[0]], [corners[1], corners[0], diagonal[1]]]
    # wound like the side they copy (outward)
    normal = np.array([1.0, 0.0, 0.0])
    copy = [f if np.dot(np.cross(*(cube.vertices[f[1:]] - cube.vertices[f[0]])), normal) > 0 else f[::-1] for f in copy]
    return trimesh.Trimesh(cube.vertices, np.vstack([cube.faces, copy]), process=False)


def open_cube() -> trimesh.Trimesh:
    """A cube with one side (two triangles) missing."""
    cube = _cube()
    return trimesh.Trimesh(cube.vertices, np.delete(cube.faces, cube.facets[0], axis=0), process=False)


def overlapping_boxes() -> tuple[trimesh.Trimesh, float]:
    """Two boxes overlapping by half their length, as one unwelded triangle soup, and the
    volume of their union."""
    a = trimesh.creation.box(extents=(0.1, 0.06, 0.06))
    b = a.copy()
    b.apply_translation([0.05, 0.03, 0.02])
    both = trimesh.util.concatenate([a, b])
    soup = both.vertices[both.faces].reshape(-1, 3)
    overlap = 0.05 * 0.03 * 0.04
    return trimesh.Trimesh(soup, np.arange(len(soup)).reshape(-1, 3), process=False), 2 * a.volume - overlap


def sphere_soup(seed=0) -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    """A sphere's faces, shuffled, half of them flipped, each with its own vertices, jittered
    by 1e-7 m (so exact merging finds nothing); and the sphere."""
    rng = np.random.default_rng(seed)
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    faces = sphere.faces[rng.permutation(len(sphere.faces))]
    flip = rng.random(len(faces)) < 0.5
    faces[flip] = faces[flip][:, ::-1]
    soup = sphere.vertices[faces].reshape(-1, 3) + rng.normal(0.0, 1e-7, (3 * len(faces), 3))
    return trimesh.Trimesh(soup, np.arange(len(soup)).reshape(-1, 3), process=False), sphere


def finned(extents=(SIDE, SIDE, SIDE)) -> trimesh.Trimesh:
    """A box with one extra triangle (a fin) on an edge: that edge has three faces, and no
    face lies on another, so only the voxel remesh can close it."""
    box = trimesh.creation.box(extents=extents)
    edge = box.faces[0][:2]
    tip = 1.5 * box.vertices[edge].mean(axis=0)
    return trimesh.Trimesh(np.vstack([box.vertices, tip]), np.vstack([box.faces, [edge[0], edge[1], len(box.vertices)]]),
                           process=False)


def _assert_faithful(result, diagonal):
    f = result.fidelity
    assert f is not None and f.diagonal == pytest.approx(diagonal, rel=1e-5)
    assert f.iou >= MIN_IOU and f.hausdorff_from_input <= MAX_HAUSDORFF * diagonal
    assert f.faithful()
    assert result.mesh.is_watertight and result.mesh.is_winding_consistent and result.mesh.volume > 0


# ------------------------------------------------------------------ each kind of defect
def test_duplicated_face_non_manifold_cube_is_repaired_exactly():
    mesh = duplicated_face_cube()
    assert len(non_manifold_edges(mesh.faces)) == 4           # the side's four edges, three faces each
    with pytest.raises(MeshError, match="non-manifold"):
        repair_mesh(mesh)
    result = repair_solid(mesh, "dup")
    assert result.method == "coincident-faces" and "non-manifold" in result.problem
    _assert_faithful(result, SIDE * np.sqrt(3))
    assert len(result.mesh.faces) == 12 and len(non_manifold_edges(result.mesh.faces)) == 0
    assert result.mesh.volume == pytest.approx(SIDE**3, rel=1e-9)
    assert result.fidelity.iou == 1.0 and result.fidelity.hausdorff < 1e-12


def test_open_cube_is_closed_over_its_missing_side():
    mesh = open_cube()
    with pytest.raises(MeshError, match="open surface: a hole with perimeter"):
        repair_mesh(mesh)
    result = repair_solid(mesh, "open")
    assert result.method == "fill-holes" and result.rejected[0].startswith("weld: open surface")
    _assert_faithful(result, SIDE * np.sqrt(3))
    assert result.mesh.volume == pytest.approx(SIDE**3, rel=1e-9)
    assert result.fidelity.iou == 1.0 and result.fidelity.hausdorff_from_input < 1e-12
    # the other direction is recorded, not gated: the new cap's centre is half a side from
    # every input face (and some sample lands near it)
    assert 0.8 * SIDE / 2 < result.fidelity.hausdorff <= SIDE / 2 + 1e-12


def test_overlapping_boxes_soup_is_united():
    mesh, union_volume = overlapping_boxes()
    double_counted = repair_mesh(mesh)                        # the clean-up alone closes it ...
    assert double_counted.volume == pytest.approx(2 * 0.1 * 0.06 * 0.06, rel=1e-9)   # ... counting the overlap twice
    result = repair_solid(mesh, "boxes")
    assert result.method == "union" and result.problem == ""
    _assert_faithful(result, result.fidelity.diagonal)
    assert result.fidelity.diagonal == pytest.approx(np.linalg.norm([0.15, 0.09, 0.08]))
    assert len(result.mesh.split(only_watertight=False)) == 1
    assert result.mesh.volume == pytest.approx(union_volume, rel=1e-9)
    assert result.fidelity.iou == 1.0


def test_unwelded_sphere_soup_is_welded():
    mesh, sphere = sphere_soup()
    with pytest.raises(MeshError):
        repair_mesh(mesh)
    result = repair_solid(mesh, "soup")
    assert result.method == "weld"
    _assert_faithful(result, float(np.linalg.norm(sphere.extents)))
    assert len(result.mesh.vertices) == len(sphere.vertices) and len(result.mesh.faces) == len(sphere.faces)
    assert result.mesh.volume == pytest.approx(sphere.volume, rel=1e-5)
    assert result.fidelity.hausdorff < 1e-6


def test_what_no_exact_repair_closes_is_voxel_remeshed():
    mesh = finned()
    result = repair_solid(mesh, "fin")
    assert result.method == "voxel"
    assert [r.split(":")[0] for r in result.rejected] == ["bodies", "weld", "fill-holes", "coincident-faces"]
    _assert_faithful(result, float(np.linalg.norm(mesh.extents)))
    assert result.mesh.volume == pytest.approx(SIDE**3, rel=0.1)
    # the thresholds decide: asking for more than the voxel remesh gives refuses the mesh
    with pytest.raises(MeshError, match=r"fin: .*no faithful repair .*voxel: IoU 0\.9\d\d"):
        repair_solid(mesh, "fin", min_iou=0.99, voxels=32)


def test_a_mesh_no_repair_reproduces_is_refused_with_one_line(tmp_path):
    # A 0.4 mm plate with a fin: non-manifold, and thinner than a voxel of its 128 mm extent.
    path = _write_obj(tmp_path / "plate.obj", finned((0.1, 0.1, 0.0004)))
    with pytest.raises(MeshError) as info:
        prepare_object(path, tmp_path / "out")
    message = str(info.value)
    assert message.startswith(f"{path}: open surface") and "no faithful repair" in message and "\n" not in message
    for method in ("weld", "fill-holes", "coincident-faces", "voxel"):
        assert f"{method}: " in message
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_flat_and_empty_input_is_refused_before_any_repair():
    square = trimesh.Trimesh([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]], process=False)
    with pytest.raises(MeshError, match="flat: zero volume .*plane"):
        repair_solid(square, "flat")
    with pytest.raises(MeshError, match="nan: non-finite"):
        repair_solid(trimesh.Trimesh([[np.nan, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], process=False), "nan")


# ------------------------------------------------------------------ the prepared object records it
def test_prepared_object_records_the_repair_and_its_fidelity(tmp_path):
    obj = prepare_object(_write_obj(tmp_path / "open.obj", open_cube()), tmp_path / "out")
    repair = obj.metadata["repair"]
    assert repair["method"] == "fill-holes" and repair["problem"].startswith("open surface")
    assert repair["iou"] == 1.0 and repair["hausdorff_from_input"] < 1e-12
    assert repair["hausdorff"] == pytest.approx(repair["hausdorff"]) and repair["hausdorff"] > 0.04 * obj.scale
    assert repair["min_iou"] == MIN_IOU
    assert repair["max_hausdorff"] == pytest.approx(MAX_HAUSDORFF * SIDE * np.sqrt(3) * obj.scale)
    assert repair["rejected"] == [r for r in repair["rejected"] if r.startswith("weld: ")]
    assert obj.mesh.is_watertight and obj.metadata["volume"] == pytest.approx(SIDE**3 * obj.scale**3, rel=1e-9)
    clean = prepare_object(_write_obj(tmp_path / "cube.obj", _cube()), tmp_path / "out")
    assert clean.metadata["repair"] == {"method": "none"}
    united = prepare_object(_write_obj(tmp_path / "boxes.obj", overlapping_boxes()[0]), tmp_path / "out")
    assert united.metadata["repair"]["method"] == "union"
    assert united.metadata["volume"] == pytest.approx(overlapping_boxes()[1] * united.scale**3, rel=1e-9)


def test_repair_can_be_switched_off_and_is_validated(tmp_path):
    path = _write_obj(tmp_path / "open.obj", open_cube())
    with pytest.raises(MeshError, match=r"open\.obj: open surface: a hole with perimeter"):
        prepare_object(path, tmp_path / "out", ObjectConfig(repair=False))
    with pytest.raises(ConfigError, match="repair_min_iou"):
        ObjectConfig(repair_min_iou=1.5)
    with pytest.raises(ConfigError, match="repair_voxels"):
        ObjectConfig(repair_voxels=4)
    with pytest.raises(ConfigError, match="repair_max_hausdorff"):
        ObjectConfig(repair_max_hausdorff=0.0)


def test_winding_numbers_of_closed_and_open_surfaces():
    cube = _cube()
    points = np.array([[0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.04, -0.03, 0.02]])
    np.testing.assert_allclose(winding_numbers(cube.vertices, cube.faces, points), [1.0, 0.0, 1.0], atol=1e-12)
    # five of six sides seen from the centre: 5/6 by symmetry
    holed = open_cube()
    assert winding_numbers(holed.vertices, holed.faces, np.zeros((1, 3)))[0] == pytest.approx(5 / 6, abs=1e-12)


# ------------------------------------------------------------------ unreadable files
@pytest.mark.parametrize("suffix", [".stl", ".obj", ".off", ".ply", ".glb"])
def test_garbage_bytes_are_one_line_naming_the_file(tmp_path, monkeypatch, suffix):
    # trimesh's fallback text decoder imports charset_normalizer, absent from a bare install:
    # the error must not depend on it
    monkeypatch.setitem(sys.modules, "charset_normalizer", None)
    path = tmp_path / f"garbage{suffix}"
    path.write_bytes(np.random.default_rng(7).integers(0, 256, 4096, dtype=np.uint8).tobytes())
    with pytest.raises(MeshError) as info:
        load_mesh(path)
    message = str(info.value)
    assert message.startswith(f"{path}: cannot be read as {suffix[1:].upper()}") and "\n" not in message
    assert "module" not in message.lower() and "charset" not in message.lower()
    with pytest.raises(MeshError, match="cannot be read as"):
        prepare_object(path, tmp_path / "out")


def test_text_stl_and_latin1_obj_still_load(tmp_path):
    cube = _cube()
    ascii_stl = tmp_path / "cube.stl"
    ascii_stl.write_bytes(trimesh.exchange.stl.export_stl_ascii(cube).encode())
    assert load_mesh(ascii_stl).volume == pytest.approx(cube.volume, rel=1e-6)
    obj = tmp_path / "cube.obj"
    obj.write_bytes(b"# caf\xe9 (Latin-1)\n" + _write_obj(tmp_path / "plain.obj", cube).read_bytes())
    assert load_mesh(obj).volume == pytest.approx(cube.volume, rel=1e-9)


# ------------------------------------------------------------------ GPNet's 196 training meshes
@pytest.mark.slow
def test_all_training_meshes_prepare_no_worse_with_repair(tmp_path, shared_dir):
    """Without repair (the behaviour before it) and with it: every mesh that prepared still
    prepares with the same parts count and volume within 1 %; none is refused after."""
    sources = sorted((shared_dir / "objects" / "gpnet-train").glob("*.obj"))
    assert len(sources) == 196
    table = {}
    for label, config in (("before", ObjectConfig(repair=False)), ("after", ObjectConfig())):
        for item in prepare_batch(sources, tmp_path / label, config, jobs=2):
            row = table.setdefault(item.object_id, {})
            row[label] = {"status": item.status, "parts": item.parts, "message": item.message}
            if item.status == "prepared":
                meta = json.loads((tmp_path / label / item.object_id / "object.json").read_text())
                row[label].update(volume=meta["volume"], repair=meta["repair"]["method"])
    (tmp_path / "before_after.json").write_text(json.dumps(table, indent=1, sort_keys=True))
    assert len(table) == 196
    before = [k for k, r in table.items() if r["before"]["status"] == "prepared"]
    after = [k for k, r in table.items() if r["after"]["status"] == "prepared"]
    refused = {k: r["after"]["message"] for k, r in table.items() if r["after"]["status"] != "prepared"}
    assert not refused, refused
    for k in before:
        b, a = table[k]["before"], table[k]["after"]
        assert a["parts"] == b["parts"], k
        assert a["volume"] == pytest.approx(b["volume"], rel=0.01), k
    print(f"prepared before: {len(before)}, after: {len(after)}, newly prepared: {len(set(after) - set(before))}")
