"""Import of ACRONYM's own grasp files, built by hand to its published layout (NVlabs/acronym):
``grasps/transforms`` (N, 4, 4) in the Franka gripper frame, ``grasps/qualities/flex/
object_in_gripper`` (N,), ``object/{file,scale,mass,friction}``; no gpnet attributes."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from gpnet.cli.main import main
from gpnet.data.interop import ACRONYM_GRIPPER_DEPTH, gpnet_to_acronym_poses, import_acronym
from gpnet.grasp import Grasps, read_grasp_sets

# ACRONYM's gripper marker (acronym_tools.create_gripper_marker): the fingers are the
# segments x = ±0.041, z from 0.066 to 0.11217 in the gripper frame; the hand base at z = 0.
FINGER_X, FINGER_Z0, FINGER_Z1 = 0.041, 0.066, 0.11217


def _unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def acronym_grasps(rng, n=12):
    """ACRONYM poses built from first principles: each grasp approaches the object along a
    unit ``approach`` (base -> fingertips), closes along ``closing`` (perpendicular), with the
    point between the pads at ``centre``. ACRONYM's frame: Z = approach, X = closing, Y = Z x X,
    origin the hand base, ``ACRONYM_GRIPPER_DEPTH`` behind the centre."""
    centres = rng.uniform(-0.04, 0.04, (n, 3))
    approach = _unit(rng.normal(size=(n, 3)))
    closing = _unit(np.cross(approach, rng.normal(size=(n, 3))))
    transforms = np.tile(np.eye(4), (n, 1, 1))
    transforms[:, :3, 0] = closing
    transforms[:, :3, 1] = np.cross(approach, closing)
    transforms[:, :3, 2] = approach
    transforms[:, :3, 3] = centres - ACRONYM_GRIPPER_DEPTH * approach
    return transforms, centres, approach, closing


def write_acronym_file(path, transforms, success):
    """An HDF5 file with exactly ACRONYM's datasets (and none of gpnet's)."""
    with h5py.File(path, "w") as f:
        f.create_dataset("grasps/transforms", data=transforms.astype(np.float64))
        f.create_dataset("grasps/qualities/flex/object_in_gripper", data=success.astype(np.float64))
        f.create_dataset("object/file", data="meshes/Mug/10f6e09036350e92b3f21f1137c3c347.obj")
        f.create_dataset("object/scale", data=0.0002682457830986903)
        f.create_dataset("object/mass", data=0.25)
        f.create_dataset("object/friction", data=1.0)
    return path


def test_acronym_file_is_read_with_gpnet_poses_and_labels(tmp_path):
    rng = np.random.default_rng(3)
    transforms, centres, approach, closing = acronym_grasps(rng)
    success = rng.random(len(transforms)) < 0.5
    assert 0 < success.sum() < len(success)
    path = write_acronym_file(tmp_path / "Mug_10f6e09036350e92b3f21f1137c3c347_0.0002682457830986903.h5",
                              transforms, success)
    loaded = import_acronym([path])
    assert list(loaded) == [path.stem]
    grasps, labels = loaded[path.stem]
    assert len(grasps) == len(transforms)
    np.testing.assert_array_equal(labels, success)
    # gpnet's frame: X the closing axis, approach along -Z, centre between the pads
    np.testing.assert_allclose(grasps.centres, centres, atol=1e-12)
    np.testing.assert_allclose(grasps.rotations[:, :, 0], closing, atol=1e-12)
    np.testing.assert_allclose(grasps.rotations[:, :, 2], -approach, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(grasps.rotations), 1.0, atol=1e-12)
    np.testing.assert_allclose(grasps.rotations[:, :, 1], np.cross(grasps.rotations[:, :, 2], grasps.rotations[:, :, 0]),
                               atol=1e-12)
    assert np.isnan(grasps.widths).all()              # ACRONYM stores no widths
    # the centre lies on the axis between ACRONYM's two finger segments, within their length
    fingers = np.array([[FINGER_X, 0, FINGER_Z0], [-FINGER_X, 0, FINGER_Z0], [FINGER_X, 0, FINGER_Z1], [-FINGER_X, 0, FINGER_Z1]])
    pads = np.einsum("nij,kj->nki", transforms[:, :3, :3], fingers) + transforms[:, None, :3, 3]
    lo, hi = pads[:, :2].mean(1), pads[:, 2:].mean(1)                       # the pads' mid-line ends
    along = np.einsum("ni,ni->n", grasps.centres - lo, _unit(hi - lo))
    assert np.all((along > 0) & (along < FINGER_Z1 - FINGER_Z0))
    off_axis = np.linalg.norm(grasps.centres - lo - along[:, None] * _unit(hi - lo), axis=1)
    assert off_axis.max() < 1e-12
    # and the closing axis joins the two fingers
    np.testing.assert_allclose(_unit(pads[:, 0] - pads[:, 1]), grasps.rotations[:, :, 0], atol=1e-12)
    np.testing.assert_allclose(gpnet_to_acronym_poses(grasps), transforms, atol=1e-12)


def test_dataset_import_cli_writes_the_converted_grasps(tmp_path):
    rng = np.random.default_rng(4)
    transforms, centres, approach, _ = acronym_grasps(rng, 8)
    success = np.array([1, 0, 1, 1, 0, 0, 1, 0], bool)
    path = write_acronym_file(tmp_path / "mug.h5", transforms, success)
    out = tmp_path / "imported.h5"
    assert main(["dataset", "import", str(path), "--out", str(out)]) == 0
    sets = read_grasp_sets(out)
    assert list(sets) == ["mug"]
    np.testing.assert_allclose(sets["mug"].centres, centres, atol=1e-12)
    np.testing.assert_allclose(sets["mug"].rotations[:, :, 2], -approach, atol=1e-12)
    with h5py.File(out, "r") as f:
        np.testing.assert_array_equal(f["mug/grasps/qualities/success"][()], success.astype(np.int64))


def test_gpnet_export_files_keep_gpnet_frame(tmp_path):
    """gpnet's own ACRONYM-style files (centre_convention attribute) are not converted."""
    from gpnet.grasp import write_acronym_h5

    rng = np.random.default_rng(5)
    _, centres, approach, closing = acronym_grasps(rng, 5)
    rotations = np.stack([closing, np.cross(-approach, closing), -approach], axis=2)
    grasps = Grasps(centres, rotations)
    write_acronym_h5(tmp_path / "own.h5", grasps, "own", {"flex/object_in_gripper": np.ones(5, np.int64)})
    back, success = import_acronym([tmp_path / "own.h5"])["own"]
    np.testing.assert_allclose(back.centres, centres, atol=1e-12)
    np.testing.assert_allclose(back.rotations, rotations, atol=1e-12)
    assert success.all()


def test_acronym_file_without_labels_is_one_clear_error(tmp_path):
    path = tmp_path / "nolabels.h5"
    with h5py.File(path, "w") as f:
        f.create_dataset("grasps/transforms", data=np.tile(np.eye(4), (2, 1, 1)))
    from gpnet.errors import FileFormatError

    with pytest.raises(FileFormatError, match="nolabels.h5: no grasps/qualities/flex/object_in_gripper"):
        import_acronym([path])
