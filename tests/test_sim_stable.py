"""Stable poses: dropped objects come to rest on the plane, repeatably."""

from __future__ import annotations

import numpy as np
import pytest

from gpnet.errors import ConfigError, FileFormatError, InputError
from gpnet.sim import StablePoseConfig, StablePoseError, World, find_stable_poses, read_stable_poses, write_stable_poses
from gpnet.sim.stable_poses import random_drop_poses
from sim_objects import make_box_object

EXTENTS = (0.04, 0.06, 0.10)  # the stable poses of a box: one of its faces down


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    return make_box_object(tmp_path_factory.mktemp("stable"), extents=EXTENTS)


@pytest.fixture(scope="module")
def poses(box):
    return find_stable_poses(box, 4, seed=11)


def test_poses_rest_on_the_plane(box, poses):
    assert poses.shape == (4, 4, 4) and poses.dtype == np.float64
    lowest = np.einsum("nij,vj->nvi", poses[:, :3, :3], box.mesh.vertices)[:, :, 2].min(axis=1) + poses[:, 2, 3]
    np.testing.assert_allclose(lowest, 0.0, atol=2e-3)
    # a box rests on a face: one of its axes is vertical, and its centre is half that side up
    vertical = np.abs(poses[:, 2, :3])
    assert np.all(vertical.max(axis=1) > np.cos(np.radians(1.0)))
    heights = np.asarray(EXTENTS)[vertical.argmax(axis=1)] / 2
    np.testing.assert_allclose(poses[:, 2, 3], heights, atol=2e-3)


def test_poses_stay_put_when_simulated_again(box, poses):
    with World() as world:
        body = world.add_object(box)
        for pose in poses:
            world.set_pose(body, pose)
            world.step(120)
            assert np.abs(world.pose(body)[:3, 3] - pose[:3, 3]).max() < 1e-3
            rotation = world.pose(body)[:3, :3] @ pose[:3, :3].T
            assert np.degrees(np.arccos(np.clip((np.trace(rotation) - 1) / 2, -1, 1))) < 0.5


def test_same_seed_same_poses_other_seed_other_poses(box, poses):
    np.testing.assert_array_equal(find_stable_poses(box, 4, seed=11), poses)
    np.testing.assert_array_equal(find_stable_poses(box, 4, seed=np.random.default_rng(11)), poses)
    other = find_stable_poses(box, 4, seed=12)
    assert not np.allclose(other, poses)


def test_recentred_and_not_recentred(box, poses):
    centres = np.einsum("nij,vj->nvi", poses[:, :3, :3], box.mesh.vertices)[:, :, :2] + poses[:, None, :2, 3]
    np.testing.assert_allclose(0.5 * (centres.min(axis=1) + centres.max(axis=1)), 0.0, atol=1e-12)
    raw = find_stable_poses(box, 4, seed=11, config=StablePoseConfig(recentre_xy=False))
    np.testing.assert_array_equal(raw[:, :3, :3], poses[:, :3, :3])  # a horizontal shift only
    assert np.abs(raw[:, :2, 3]).max() > 1e-3


@pytest.mark.filterwarnings("ignore::gpnet.objects.normalise.NormalisationWarning")
def test_a_cylinder_comes_to_rest_on_its_side_or_its_base(tmp_path):
    import trimesh
    from gpnet.objects import ObjectConfig, prepare_object

    cylinder = prepare_object(trimesh.creation.cylinder(radius=0.03, height=0.10, sections=32), tmp_path,
                              ObjectConfig(density=400.0, scale_policy="none", decomposition="none"),
                              object_id="cylinder")
    poses = find_stable_poses(cylinder, 3, seed=1)
    axis_up = np.abs(poses[:, 2, 2])  # world z of the cylinder's axis
    on_side, on_base = axis_up < 0.02, axis_up > 0.999
    assert np.all(on_side | on_base)
    np.testing.assert_allclose(poses[on_side, 2, 3], 0.03, atol=2e-3)
    np.testing.assert_allclose(poses[on_base, 2, 3], 0.05, atol=2e-3)


def test_drop_poses_start_above_the_plane(box):
    config = StablePoseConfig(drop_height_min=0.03, drop_height_max=0.05, xy_range=0.02)
    starts = random_drop_poses(box.mesh.vertices, 50, np.random.default_rng(0), config)
    lowest = np.einsum("nij,vj->nvi", starts[:, :3, :3], box.mesh.vertices)[:, :, 2].min(axis=1) + starts[:, 2, 3]
    assert lowest.min() >= 0.03 - 1e-12 and lowest.max() <= 0.05 + 1e-12
    assert np.abs(starts[:, :2, 3]).max() <= 0.02
    np.testing.assert_allclose(np.linalg.det(starts[:, :3, :3]), 1.0)


def test_time_cap_names_the_object(box):
    config = StablePoseConfig(drop_height_min=0.2, drop_height_max=0.2, max_time=0.1, rest_window=0.05)
    with pytest.raises(StablePoseError, match=f"object {box.object_id}: scene 0 not at rest"):
        find_stable_poses(box, 1, seed=0, config=config)


def test_bad_config_and_count():
    with pytest.raises(ConfigError, match="drop_height_max"):
        StablePoseConfig(drop_height_min=0.1, drop_height_max=0.05)
    with pytest.raises(ConfigError, match="linear_threshold"):
        StablePoseConfig(linear_threshold=0.0)
    with pytest.raises(InputError, match="non-negative"):
        find_stable_poses(None, -1)


def test_scene_file_round_trip_and_bad_files(tmp_path, box, poses):
    path = tmp_path / "scenes" / "box.json"
    write_stable_poses(path, box.object_id, poses, StablePoseConfig(), seed=11)
    object_id, again = read_stable_poses(path)
    assert object_id == box.object_id
    np.testing.assert_array_equal(again, poses)  # bit-identical
    assert not list(path.parent.glob(".*tmp*"))  # atomic write left no temporary
    with pytest.raises(InputError):
        write_stable_poses(path, "x", np.full((1, 4, 4), np.nan), StablePoseConfig(), seed=0)
    np.testing.assert_array_equal(read_stable_poses(path)[1], poses)  # the failed write changed nothing
    (tmp_path / "bad.json").write_text('{"format": "something else"}')
    with pytest.raises(FileFormatError, match="scene file"):
        read_stable_poses(tmp_path / "bad.json")
    with pytest.raises(FileFormatError, match="no such"):
        read_stable_poses(tmp_path / "missing.json")


@pytest.mark.filterwarnings("ignore::gpnet.objects.normalise.NormalisationWarning")
def test_gpnet_meshes_made_of_many_convex_parts_come_to_rest(shared_dir, tmp_path):
    from gpnet.objects import ObjectConfig, prepare_object

    for name in ("109d55a137c042f5760315ac3bf2c13e", "71ecab71f04e7cd235c52f8f88910645"):  # a thin bar, 107 parts
        prepared = prepare_object(shared_dir / "objects" / "gpnet-train" / f"{name}.obj", tmp_path, ObjectConfig())
        poses = find_stable_poses(prepared, 2, seed=0)
        lowest = np.einsum("nij,vj->nvi", poses[:, :3, :3], prepared.mesh.vertices)[:, :, 2].min(axis=1)
        np.testing.assert_allclose(lowest + poses[:, 2, 3], 0.0, atol=2e-3)
