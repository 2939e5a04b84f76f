"""View files, the render façade (scene pose fallback) and ``gpnet render``."""

from __future__ import annotations

import json
import types

import numpy as np
import pytest
import trimesh

from gpnet.cli.main import main
from gpnet.errors import FileFormatError
from gpnet.render import ViewConfig, object_points, preprocess_cloud
from gpnet.render.files import depth_to_png_mm, read_view, write_view
from gpnet.render.run import render_object, resting_on_bbox_face


@pytest.fixture(scope="module")
def prepared_box(tmp_path_factory):
    """A duck-typed prepared object (mesh in the object frame + mesh_path)."""
    folder = tmp_path_factory.mktemp("prepared_box")
    mesh = trimesh.creation.box(extents=(0.05, 0.12, 0.07))
    mesh.apply_transform(trimesh.transformations.rotation_matrix(0.4, (1, 1, 0)))
    mesh.apply_translation((0.3, -0.1, 0.2))  # the object frame need not be centred
    mesh.export(folder / "mesh.obj")
    return types.SimpleNamespace(mesh=mesh, mesh_path=folder / "mesh.obj", urdf_path=None, object_id="box")


def test_resting_on_bbox_face_rests_on_the_table():
    rng = np.random.default_rng(0)
    # A flat box (0.12 × 0.08 × 0.02) given standing on its small face: the fallback lays it flat.
    box = trimesh.creation.box(extents=(0.02, 0.08, 0.12))
    box.apply_translation(rng.uniform(-1, 1, 3))
    pose = resting_on_bbox_face(box.vertices)
    placed = box.vertices @ pose[:3, :3].T + pose[:3, 3]
    assert np.isclose(placed[:, 2].min(), 0.0, atol=1e-12)
    assert np.isclose(placed[:, 2].max(), 0.02, atol=1e-9)  # the largest face is down
    np.testing.assert_allclose((placed.min(0) + placed.max(0))[:2] / 2, 0.0, atol=1e-12)
    assert np.allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3)) and np.isclose(np.linalg.det(pose[:3, :3]), 1)


def test_render_object_views_see_the_object(prepared_box):
    pose = resting_on_bbox_face(prepared_box.mesh.vertices)
    result = render_object(prepared_box, 2, seed=3, view_config=ViewConfig(width=160, height=120), pose=pose)
    assert result.pose_source == "given" and len(result.views) == 2
    again = render_object(prepared_box, 2, seed=3, view_config=ViewConfig(width=160, height=120), pose=pose)
    for a, b in zip(result.views, again.views):
        assert a.camera == b.camera and np.array_equal(a.depth, b.depth)
    for view in result.views:
        pts = object_points(view, 0)
        assert pts.shape[0] > 300
        cloud = preprocess_cloud(pts)
        assert cloud.shape[0] > 0.9 * pts.shape[0] and np.abs(cloud).max() <= 1.0


def test_view_files_round_trip(prepared_box, tmp_path):
    pose = resting_on_bbox_face(prepared_box.mesh.vertices)
    view = render_object(prepared_box, 1, seed=1, view_config=ViewConfig(width=96, height=72), pose=pose).views[0]
    write_view(tmp_path / "npy", view, "npy")
    write_view(tmp_path / "png", view, "png", previews=False)
    a, b = read_view(tmp_path / "npy"), read_view(tmp_path / "png")
    assert a.camera == view.camera and np.array_equal(a.depth, view.depth) and np.array_equal(a.mask, view.mask)
    assert np.array_equal(a.rgb, view.rgb)
    assert np.abs(b.depth - view.depth).max() <= 0.0005 + 1e-7 and np.array_equal(b.depth > 0, view.depth > 0)
    assert (tmp_path / "npy" / "depth_preview.png").is_file() and not (tmp_path / "png" / "depth_preview.png").exists()
    assert depth_to_png_mm(np.array([[0.0, np.nan, 1.2344, 1.2346]], dtype=np.float32)).tolist() == [[0, 0, 1234, 1235]]
    (tmp_path / "npy" / "mask.npy").unlink()
    with pytest.raises(FileFormatError, match="mask.npy"):
        read_view(tmp_path / "npy")


def test_cli_bad_input(tmp_path, capsys):
    assert main(["render", str(tmp_path / "nope"), "--out", str(tmp_path / "out")]) == 1
    assert "error:" in capsys.readouterr().err
    assert main(["render", str(tmp_path), "--out", str(tmp_path / "out"), "--depth-format", "exr"]) == 1
    assert "depth-format" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def _objects_api():
    from gpnet.objects.prepare import load_prepared, prepare

    return prepare, load_prepared


def test_cli_renders_a_prepared_object(tmp_path, capsys):
    prepare, load_prepared = _objects_api()
    mesh = trimesh.creation.box(extents=(0.07, 0.1, 0.065))
    mesh.apply_transform(trimesh.transformations.rotation_matrix(0.3, (1, 0, 0)))
    mesh.export(tmp_path / "box.obj")
    folder = prepare(tmp_path / "box.obj", tmp_path / "prepared").object.root
    out = tmp_path / "views"
    code = main(["render", str(folder), "--views", "2", "--width", "96", "--height", "72", "--seed", "4",
                 "--depth-format", "png", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    meta = json.loads((out / "render.json").read_text())
    assert meta["views"] == 2 and meta["scene_pose_source"] in ("sim", "bbox_face")
    pose = np.asarray(meta["scene_pose_world_from_object"])
    placed = load_prepared(folder).mesh.vertices @ pose[:3, :3].T + pose[:3, 3]
    assert abs(placed[:, 2].min()) < 3e-3  # resting on the table
    for i in range(2):
        view = read_view(out / "views" / f"{i:03d}")
        assert (view.mask == 0).sum() > 50
        assert (out / "views" / f"{i:03d}" / "rgb.png").is_file()
        assert (out / "views" / f"{i:03d}" / "depth_preview.png").is_file()
