"""The renderer registry and the Blender backend (Cycles on the CPU, in a Blender Python).

The Blender tests need the Blender Python (``gpnet.render.blender_renderer``: a venv with
``bpy==5.0.1`` and ``numpy<2`` at ``~/.cache/gpnet/blender`` or ``$GPNET_BLENDER_PYTHON``)
and are skipped, with the reason, where it is not set up.  Images are kept small and
Cycles' samples low: depth and mask do not depend on the sample count.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from gpnet.errors import InputError, SetupError
from gpnet.render import (
    MASK_BACKGROUND,
    MASK_TABLE,
    BlenderConfig,
    Camera,
    Intrinsics,
    RenderConfig,
    RenderScene,
    SceneBody,
    look_at,
    render_view,
    render_views,
    renderer_spec,
)
from gpnet.parallel import PerProcess
from gpnet.render import blender_renderer
from render_scenes import BOX, body_pose, camera_rays

FAST = RenderConfig(backend="blender", blender=BlenderConfig(samples=2))


def _camera(width=160, height=120, eye=(0.25, -0.3, 0.45), target=(0.0, 0.0, 0.02), principal=None):
    intr = Intrinsics.from_fov(width, height, 45.0)
    if principal is not None:
        intr = Intrinsics(intr.fx, intr.fy, principal[0], principal[1], width, height)
    return Camera(intr, look_at(np.array([eye]), np.array([target]))[0])


def _agreement(a, b, label=0):
    """``(silhouette IoU, median |depth difference| (m) on both silhouettes)`` of two views."""
    sa, sb = a.mask == label, b.mask == label
    both = sa & sb
    return (both.sum() / max((sa | sb).sum(), 1),
            float(np.median(np.abs(a.depth[both].astype(np.float64) - b.depth[both]))))


@pytest.fixture(scope="module")
def blender():
    problem = blender_renderer.blender_problem()
    if problem is not None:
        pytest.skip(f"the Blender backend is not set up here: {problem}")


# -- the registry and config (no Blender needed) -------------------------------------------
def test_registry_names_and_config_spelling():
    assert renderer_spec("pybullet") is renderer_spec("tiny") and renderer_spec("blender").config_name == "blender"
    with pytest.raises(InputError, match="unknown renderer 'povray'"):
        renderer_spec("povray")
    # "pybullet" is stored as the "tiny" configs always held: same dict, same hash.
    assert RenderConfig(backend="pybullet") == RenderConfig() and RenderConfig().renderer == "pybullet"
    assert RenderConfig(backend="pybullet").sha256() == RenderConfig().sha256()


def test_blender_settings_stay_out_of_pybullet_configs():
    from gpnet.data.config import GenerateConfig

    assert "blender" not in RenderConfig().to_dict()
    assert '"blender"' not in GenerateConfig().to_json()  # existing datasets' config hashes are unchanged
    blender = RenderConfig(backend="blender", blender=BlenderConfig(samples=3))
    assert blender.to_dict()["blender"]["samples"] == 3 and RenderConfig.from_dict(blender.to_dict()) == blender
    assert RenderConfig.from_dict(RenderConfig(backend="blender").to_dict()).backend == "blender"
    config = GenerateConfig().replace(render=blender)
    assert GenerateConfig.from_json(config.to_json()) == config and config.sha256() != GenerateConfig().sha256()


def fresh_workers():
    """No Blender worker started yet in this process (whatever an earlier test started)."""
    return PerProcess(blender_renderer.BlenderWorker, healthy=blender_renderer.BlenderWorker.alive)


def test_missing_blender_python_is_one_clear_error(monkeypatch, render_meshes, tmp_path):
    monkeypatch.setattr(blender_renderer, "_WORKERS", fresh_workers())
    monkeypatch.setenv(blender_renderer.ENV_PYTHON, str(tmp_path / "no-python"))
    scene = RenderScene((SceneBody(render_meshes["folder"] / "box.obj", body_pose(0.0, (0, 0, BOX[2] / 2))),))
    with pytest.raises(SetupError, match="GPNET_BLENDER_PYTHON=.*is not a file.*pip install \"bpy==5.0.1\""):
        render_view(scene, _camera(), FAST)
    monkeypatch.delenv(blender_renderer.ENV_PYTHON)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    with pytest.raises(SetupError, match="not set up: no Blender Python at .*gpnet/blender/bin/python"):
        render_view(scene, _camera(), FAST)


def test_python_without_bpy_is_one_clear_error(monkeypatch, render_meshes):
    try:
        import bpy  # noqa: F401
        pytest.skip("this Python has bpy")
    except ImportError:
        pass
    monkeypatch.setattr(blender_renderer, "_WORKERS", fresh_workers())
    monkeypatch.setenv(blender_renderer.ENV_PYTHON, sys.executable)
    with pytest.raises(SetupError, match="cannot run Blender .*bpy.*set it up with"):
        render_view(RenderScene((SceneBody(render_meshes["folder"] / "box.obj", np.eye(4)),)), _camera(), FAST)


def test_blender_needs_square_pixels(render_meshes):
    intr = Intrinsics(200.0, 210.0, 79.5, 59.5, 160, 120)
    cam = Camera(intr, look_at(np.array([[0.25, -0.3, 0.45]]), np.zeros((1, 3)))[0])
    with pytest.raises(InputError, match="square pixels"):
        render_view(RenderScene((SceneBody(render_meshes["folder"] / "box.obj", np.eye(4)),)), cam, FAST)


def test_urdf_visuals_are_read_in_the_link_frame(render_meshes, tmp_path):
    (tmp_path / "two.urdf").write_text(
        '<robot name="r"><link name="l">'
        '<visual><origin xyz="0.1 0 0" rpy="0 0 1.5707963267948966"/><geometry><box size="0.2 0.1 0.05"/></geometry>'
        '<material name="m"><color rgba="0.1 0.2 0.3 1"/></material></visual>'
        '<visual><geometry><mesh filename="box.obj" scale="2 2 2"/></geometry></visual></link></robot>')
    (tmp_path / "box.obj").write_bytes((render_meshes["folder"] / "box.obj").read_bytes())
    vertices, faces, rgba = blender_renderer.urdf_visual_mesh(tmp_path / "two.urdf")
    assert rgba == (0.1, 0.2, 0.3, 1.0) and len(faces) == 24
    np.testing.assert_allclose(vertices[:8].min(0), [0.05, -0.1, -0.025], atol=1e-12)  # the box turned 90° about z
    np.testing.assert_allclose(vertices[8:].max(0), BOX, atol=1e-12)


# -- Blender -------------------------------------------------------------------------------
def test_box_depth_and_mask_at_a_known_pose(blender, render_meshes):
    """Depth against the analytic planes of the box top and the table, the mask against the
    ray-cast silhouette, and both against the pybullet backend."""
    pose = body_pose(25.0, (0.01, -0.015, BOX[2] / 2))
    scene = RenderScene((SceneBody(render_meshes["folder"] / "box.obj", pose),))
    cam = _camera(principal=(75.3, 63.7))  # off-centre principal point: the shift conversion
    view = render_view(scene, cam, FAST)
    assert view.depth.dtype == np.float32 and view.rgb.dtype == np.uint8 and view.mask.dtype == np.int32
    origins, dirs = camera_rays(cam)
    box = render_meshes["box"].copy()
    box.apply_transform(pose)
    silhouette = box.ray.intersects_any(origins, dirs).reshape(cam.intrinsics.shape)
    got = view.mask == 0
    assert silhouette.sum() > 300 and (silhouette & got).sum() / (silhouette | got).sum() > 0.98
    for plane_z, label in ((BOX[2], 0), (0.0, MASK_TABLE)):
        t = (plane_z - origins[:, 2]) / dirs[:, 2]  # the analytic camera depth
        local = ((origins + t[:, None] * dirs) - pose[:3, 3]) @ pose[:3, :3]
        inside_top = np.all(np.abs(local[:, :2]) < np.array(BOX[:2]) / 2 - 0.002, axis=1).reshape(cam.intrinsics.shape)
        select = inside_top if label == 0 else ~silhouette & (view.mask != MASK_BACKGROUND)
        assert select.sum() > 200
        assert np.all(view.mask[select] == label)
        err = np.abs(view.depth[select] - t.reshape(cam.intrinsics.shape)[select])
        assert np.median(err) < 1e-4 and err.max() < 1e-3, (np.median(err), err.max())
    assert set(np.unique(view.mask)) <= {0, MASK_TABLE, MASK_BACKGROUND}
    assert np.all(view.depth[view.mask == MASK_BACKGROUND] == 0)
    iou, median = _agreement(view, render_view(scene, cam))  # the pybullet backend
    assert iou >= 0.98 and median <= 0.5e-3, (iou, median)


def test_views_are_seeded_and_batched(blender, render_meshes):
    pose = body_pose(-10.0, (0.0, 0.0, BOX[2] / 2))
    scene = RenderScene((SceneBody(render_meshes["folder"] / "box.obj", pose),))
    cams = [_camera(96, 72), _camera(96, 72, eye=(-0.3, 0.2, 0.4))]
    batch = render_views(scene, cams, FAST)
    single = render_view(scene, cams[1], FAST)
    assert np.array_equal(batch[1].rgb, single.rgb) and np.array_equal(batch[1].depth, single.depth)
    assert np.array_equal(batch[1].mask, single.mask) and not np.array_equal(batch[0].mask, batch[1].mask)
    other = render_view(scene, cams[1], FAST.replace(blender=BlenderConfig(samples=2, seed=7)))
    assert np.array_equal(other.mask, single.mask) and not np.array_equal(other.rgb, single.rgb)
    # An object on a table: orange box, grey table, lit (not black), some shading.
    box_rgb = single.rgb[single.mask == 0].astype(float).mean(0)
    table_rgb = single.rgb[single.mask == MASK_TABLE].astype(float).mean(0)
    assert box_rgb[0] > box_rgb[2] + 40 and np.ptp(table_rgb) < 12 and table_rgb.mean() > 60


def test_two_bodies_urdf_and_colours(blender, render_meshes):
    cam = _camera(120, 90)
    box_pose = body_pose(15.0, (-0.06, 0.0, BOX[2] / 2))
    sphere = SceneBody(render_meshes["folder"] / "sphere.obj", body_pose(0.0, (0.06, 0.0, 0.04)), rgba=(0.1, 0.2, 0.9, 1.0))
    both = render_view(RenderScene((SceneBody(render_meshes["folder"] / "box.obj", box_pose), sphere)), cam, FAST)
    assert {0, 1, MASK_TABLE} <= set(np.unique(both.mask))
    assert both.rgb[both.mask == 1][:, 2].mean() > both.rgb[both.mask == 1][:, 0].mean()
    assert both.rgb[both.mask == 0][:, 0].mean() > both.rgb[both.mask == 0][:, 2].mean()
    by_urdf = render_view(RenderScene((SceneBody(render_meshes["folder"] / "box.urdf", box_pose), sphere)), cam, FAST)
    assert np.array_equal(by_urdf.mask, both.mask) and np.array_equal(by_urdf.depth, both.depth)
    no_table = render_view(RenderScene((sphere,)), cam, FAST.replace(table=False))
    assert set(np.unique(no_table.mask)) == {0, MASK_BACKGROUND}


@pytest.mark.slow
@pytest.mark.parametrize("category", ["cylinder", "mug"])
def test_synth_objects_agree_with_pybullet(blender, category, tmp_path):
    """A synthetic cylinder and mug at a tilted pose, 640 x 480 views: the Blender and
    pybullet backends' depth differs by <= 0.5 mm (median) and the silhouettes' IoU >= 0.98."""
    from gpnet.objects.synth import write_synthesized
    from gpnet.render import ViewConfig, sample_cameras

    (mesh_path,) = write_synthesized(category, 1, 0, tmp_path)
    mesh = trimesh.load(mesh_path, force="mesh")
    pose = body_pose(rot=Rotation.from_euler("zx", (35, 8), degrees=True).as_matrix())
    pose[2, 3] = 0.01 - (mesh.vertices @ pose[:3, :3].T)[:, 2].min()
    scene = RenderScene((SceneBody(mesh_path, pose),))
    cams = sample_cameras(3, np.random.default_rng(2), ViewConfig())
    for blender_view, pybullet_view in zip(render_views(scene, cams, RenderConfig(backend="blender")), render_views(scene, cams)):
        iou, median = _agreement(blender_view, pybullet_view)
        assert iou >= 0.98 and median <= 0.5e-3, (category, iou, median)
