"""The pybullet TinyRenderer backend against analytic depth and ray-cast silhouettes."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from gpnet.errors import InputError, MeshError
from gpnet.render import (
    MASK_BACKGROUND,
    MASK_TABLE,
    Camera,
    DepthNoise,
    Intrinsics,
    RenderConfig,
    RenderScene,
    SceneBody,
    ViewConfig,
    look_at,
    object_points,
    render_view,
    sample_cameras,
)
from render_scenes import BOX, body_pose, camera_rays

def _camera(width=200, height=150, eye=(0.25, -0.3, 0.45), target=(0.0, 0.0, 0.02), principal=None):
    intr = Intrinsics.from_fov(width, height, 45.0)
    if principal is not None:
        intr = Intrinsics(intr.fx, intr.fy * 1.05, principal[0], principal[1], width, height)
    return Camera(intr, look_at(np.array([eye]), np.array([target]))[0])


def _silhouette(mesh: trimesh.Trimesh, camera: Camera) -> np.ndarray:
    origins, dirs = camera_rays(camera)
    return mesh.ray.intersects_any(origins, dirs).reshape(camera.intrinsics.shape)


def test_box_depth_matches_analytic(render_meshes):
    pose = body_pose(25.0, (0.01, -0.015, BOX[2] / 2))
    scene = RenderScene((SceneBody(render_meshes["folder"] / "box.obj", pose),))
    cam = _camera(principal=(90.3, 81.7))
    view = render_view(scene, cam)
    origins, dirs = camera_rays(cam)
    box = render_meshes["box"].copy()
    box.apply_transform(pose)
    misses_box = ~box.ray.intersects_any(origins, dirs)
    checked = 0
    for plane_z, label in ((BOX[2], 0), (0.0, MASK_TABLE)):
        t = (plane_z - origins[:, 2]) / dirs[:, 2]  # = analytic camera depth (dir has camera-z 1)
        hit = origins + t[:, None] * dirs
        local = (hit - pose[:3, 3]) @ pose[:3, :3]
        inside_top = np.all(np.abs(local[:, :2]) < np.array(BOX[:2]) / 2 - 0.002, axis=1)
        on_table = misses_box & (np.abs(hit[:, :2]).max(1) < 0.9)
        select = (inside_top if label == 0 else on_table).reshape(cam.intrinsics.shape)
        assert select.sum() > 300
        assert np.all(view.mask[select] == label)
        err = np.abs(view.depth[select] - t.reshape(cam.intrinsics.shape)[select])
        assert err.max() < 1e-3, err.max()
        checked += select.sum()
    assert checked > 1000


def test_rendered_pixel_world_round_trip(render_meshes):
    pose = body_pose(-10.0, (0.0, 0.0, BOX[2] / 2))
    cam = _camera(width=160, height=120)
    view = render_view(RenderScene((SceneBody(render_meshes["folder"] / "box.obj", pose),)), cam)
    v, u = np.nonzero(view.mask == 0)
    uv = np.c_[u, v].astype(np.float64)
    world = cam.unproject(uv, view.depth[v, u])
    uv_back, z_back = cam.project(world)
    np.testing.assert_allclose(uv_back, uv, atol=1e-6)
    np.testing.assert_allclose(z_back, view.depth[v, u], rtol=1e-6)
    # Every back-projected pixel lies on the box surface (within 2 mm).
    box = render_meshes["box"].copy()
    box.apply_transform(pose)
    _, dist, _ = trimesh.proximity.closest_point(box, world)
    assert dist.max() < 2e-3


@pytest.mark.parametrize("size", [(160, 120), (97, 75)])
def test_mask_matches_raycast_silhouette(render_meshes, size):
    rot = Rotation.from_euler("zyx", (30, 10, -5), degrees=True).as_matrix()
    pose = body_pose(rot=rot, xyz=(0.005, 0.01, 0.01))
    cam = _camera(*size, principal=(size[0] / 2 - 3.2, size[1] / 2 + 1.7))
    view = render_view(RenderScene((SceneBody(render_meshes["folder"] / "two_parts.obj", pose),)), cam, RenderConfig(table=False))
    mesh = render_meshes["two_parts"].copy()
    mesh.apply_transform(pose)
    expected = _silhouette(mesh, cam)
    got = view.mask == 0
    iou = (expected & got).sum() / (expected | got).sum()
    assert expected.sum() > 100 and iou > 0.98, iou
    assert np.all(view.depth[view.mask == MASK_BACKGROUND] == 0) and np.all(view.depth[got] > 0)


def test_object_points_lie_on_the_mesh(render_meshes):
    rot = Rotation.from_euler("xz", (90, 40), degrees=True).as_matrix()  # capsule lying down
    pose = body_pose(rot=rot, xyz=(0.0, 0.0, 0.025))
    scene = RenderScene((SceneBody(render_meshes["folder"] / "capsule.obj", pose),))
    mesh = render_meshes["capsule"].copy()
    mesh.apply_transform(pose)
    cams = sample_cameras(3, np.random.default_rng(0), ViewConfig(width=160, height=120))
    for cam in cams:
        view = render_view(scene, cam)
        pts = object_points(view, 0, "mask")
        assert pts.shape[0] > 200
        _, dist, _ = trimesh.proximity.closest_point(mesh, pts)
        assert dist.max() < 2e-3, dist.max()
        table_cut = object_points(view, method="table")
        # GPNet's table removal keeps the object minus its bottom 2 mm, and no table.
        assert table_cut.shape[0] <= pts.shape[0] and table_cut.shape[0] > 0.9 * pts.shape[0]
        assert np.all(table_cut[:, 2] > 0.002)


def test_analytic_table_matches_rasterised_table(render_meshes):
    scene = RenderScene((SceneBody(render_meshes["folder"] / "sphere.obj", body_pose(0.0, (0.0, 0.0, 0.04))),))
    for cam in sample_cameras(2, np.random.default_rng(5), ViewConfig(width=120, height=90, elevation_deg=(10.0, 80.0))):
        fast = render_view(scene, cam, RenderConfig(table_mode="analytic", table_half_extent=0.3))
        slow = render_view(scene, cam, RenderConfig(table_mode="mesh", table_half_extent=0.3))
        agree = fast.mask == slow.mask
        # The rasterised table is a 1 cm slab: from oblique views its sides show past the
        # square's edge, where the analytic plane shows background.  Nothing else differs.
        assert np.all(fast.mask[~agree] == MASK_BACKGROUND) and np.all(slow.mask[~agree] == MASK_TABLE)
        assert agree.mean() > 0.98 and np.array_equal(fast.mask == 0, slow.mask == 0)
        both = agree & (fast.mask != MASK_BACKGROUND)
        assert np.abs(fast.depth[both] - slow.depth[both]).max() < 1e-3
        assert set(np.unique(fast.mask)) == {0, MASK_TABLE, MASK_BACKGROUND}


def test_table_hides_what_is_below_it(render_meshes):
    """A camera below the table sees the table's underside, not an object resting on it."""
    scene = RenderScene((SceneBody(render_meshes["folder"] / "sphere.obj", body_pose(0.0, (0.0, 0.0, 0.04))),))
    cam = Camera(Intrinsics.from_fov(80, 60, 45.0), look_at(np.array([[0.3, 0.0, -0.2]]), np.zeros((1, 3)))[0])
    view = render_view(scene, cam)
    assert not (view.mask == 0).any() and (view.mask == MASK_TABLE).mean() > 0.5


def test_urdf_body_is_placed_by_its_link_frame(render_meshes):
    pose = body_pose(15.0, (0.02, 0.0, BOX[2] / 2))
    cam = _camera(width=120, height=90)
    by_mesh = render_view(RenderScene((SceneBody(render_meshes["folder"] / "box.obj", pose),)), cam)
    by_urdf = render_view(RenderScene((SceneBody(render_meshes["folder"] / "box.urdf", pose),)), cam)
    assert np.array_equal(by_mesh.mask, by_urdf.mask)
    np.testing.assert_allclose(by_mesh.depth, by_urdf.depth, atol=1e-5)


def test_two_bodies_labels_and_cache(render_meshes):
    cam = _camera(width=120, height=90)
    box = SceneBody(render_meshes["folder"] / "box.obj", body_pose(0.0, (-0.06, 0.0, BOX[2] / 2)))
    sphere = SceneBody(render_meshes["folder"] / "sphere.obj", body_pose(0.0, (0.06, 0.0, 0.04)), rgba=(0.1, 0.2, 0.9, 1.0))
    sphere_only = RenderScene((SceneBody(sphere.path, sphere.pose, sphere.rgba),))
    first = render_view(sphere_only, cam)
    both = render_view(RenderScene((box, sphere)), cam)
    labels = set(np.unique(both.mask))
    assert {0, 1, MASK_TABLE} <= labels <= {0, 1, MASK_TABLE, MASK_BACKGROUND}
    # The sphere is mostly blue in RGB; the box uses the default orange.
    assert both.rgb[both.mask == 1][:, 2].mean() > both.rgb[both.mask == 1][:, 0].mean()
    assert both.rgb[both.mask == 0][:, 0].mean() > both.rgb[both.mask == 0][:, 2].mean()
    # After drawing the box, a sphere-only scene must not show it (parked bodies are hidden).
    again = render_view(sphere_only, cam)
    assert np.array_equal(first.mask, again.mask) and np.array_equal(first.depth, again.depth)
    assert set(np.unique(again.mask)) <= {0, MASK_TABLE, MASK_BACKGROUND}
    # Where the box is not in front of it, the sphere looks the same in both scenes.
    unoccluded = (first.mask == 0) & (both.mask != 0)
    assert np.all(both.mask[unoccluded] == 1) and np.array_equal(first.depth[unoccluded], both.depth[unoccluded])


def test_view_record_noise_and_bad_input(render_meshes, tmp_path):
    cam = _camera(width=80, height=60)
    scene = RenderScene((SceneBody(render_meshes["folder"] / "box.obj", body_pose(0.0, (0.0, 0.0, BOX[2] / 2))),))
    view = render_view(scene, cam)
    assert view.depth.dtype == np.float32 and view.rgb.dtype == np.uint8 and view.mask.dtype == np.int32
    assert view.rgb.shape == (60, 80, 3) and not view.depth.flags.writeable
    noisy_cfg = RenderConfig(noise=DepthNoise(enabled=True))
    with pytest.raises(InputError, match="rng"):
        render_view(scene, cam, noisy_cfg)
    a = render_view(scene, cam, noisy_cfg, np.random.default_rng(1))
    b = render_view(scene, cam, noisy_cfg, np.random.default_rng(1))
    assert np.array_equal(a.depth, b.depth) and not np.array_equal(a.depth, view.depth)
    with pytest.raises(InputError, match="does not exist"):
        SceneBody(tmp_path / "missing.obj", np.eye(4))
    with pytest.raises(InputError, match=r"\.obj, \.stl or \.urdf"):
        SceneBody(tmp_path / "x.ply", np.eye(4))
    with pytest.raises(InputError, match="Camera"):
        render_view(scene, "camera")
    bad = tmp_path / "bad.obj"
    bad.write_text("this is not an obj\n")
    with pytest.raises(MeshError, match="bad.obj"):
        render_view(RenderScene((SceneBody(bad, np.eye(4)),)), cam)
