"""``gpnet predict`` on a prepared object (rendered now) and on a dataset object, the shared
view-cloud function of the render stage, and the default-checkpoint resolution."""

import numpy as np
import pytest

import gpnet
from gpnet.cli.main import main
from gpnet.errors import GpnetError
from gpnet.grasp import read_gpnet_text, read_grasp_sets
from gpnet.model.inference import predict
from gpnet.render import CloudConfig, ViewConfig, sample_cameras

SMALL = ViewConfig(width=160, height=120)
SIZE = ["--width", "160", "--height", "120"]


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def prepared(prepared_bundled):
    return prepared_bundled("cylinder-s0-000")  # graspable by the 85 mm gripper (the s0 box is 17 cm wide)


@pytest.fixture(scope="module")
def observed(prepared):
    from gpnet.render.run import render_view_cloud

    return render_view_cloud(prepared, 1, 0, SMALL)


def test_view_cloud_is_the_recentred_scene_seen_by_camera_n(prepared, observed):
    from gpnet.render.run import render_view_cloud

    world = np.asarray(prepared.mesh.vertices) @ observed.pose[:3, :3].T + observed.pose[:3, 3]
    np.testing.assert_allclose(0.5 * (world.min(0) + world.max(0))[:2], 0.0, atol=1e-9)  # recentred
    assert abs(world[:, 2].min()) < 0.005                                                 # resting on z = 0
    camera = sample_cameras(2, np.random.default_rng(0), SMALL)[1]
    np.testing.assert_allclose(observed.view.camera.extrinsics, camera.extrinsics)
    pts = observed.points
    cloud = CloudConfig()
    assert len(pts) > 50 and pts.shape[1] == 3
    assert np.all(pts[:, 2] > cloud.table_z)
    assert np.all((pts >= np.asarray(cloud.workspace_min)) & (pts <= np.asarray(cloud.workspace_max)))
    # the cloud lies on the posed object: every point is within 3 mm of its bounding box
    lo, hi = world.min(0) - 0.003, world.max(0) + 0.003
    assert np.all((pts >= lo) & (pts <= hi))
    again = render_view_cloud(prepared, 1, 0, SMALL)
    assert np.array_equal(again.points, pts)
    other = render_view_cloud(prepared, 0, 0, SMALL)
    assert not np.array_equal(other.view.camera.extrinsics, observed.view.camera.extrinsics)


def test_cli_predict_prepared_object_writes_gpnet_text(tmp_path, tiny_checkpoint, prepared, observed):
    out = tmp_path / "grasps.txt"
    assert main(["predict", "--object", str(prepared.root), "--view", "1", *SIZE, "--checkpoint", str(tiny_checkpoint),
                 "--out", str(out)]) == 0
    sets = read_gpnet_text(out)
    assert list(sets) == [prepared.root.name]
    direct = predict(observed.points, checkpoint=tiny_checkpoint, camera_position=observed.view.camera.position)
    assert len(direct) > 0
    got = sets[prepared.root.name]
    assert len(got) == len(direct)
    np.testing.assert_allclose(got.centres, direct.centres, atol=1e-9)
    np.testing.assert_allclose(np.abs(np.einsum("nij,nij->n", got.rotations, direct.rotations)), 3.0, atol=1e-6)
    assert main(["predict", "--object", str(prepared.root), "--view", "1", *SIZE, "--checkpoint", str(tiny_checkpoint),
                 "--object-id", "renamed", "--max-grasps", "3", "--out", str(tmp_path / "g.h5")]) == 0
    h5 = read_grasp_sets(tmp_path / "g.h5")
    assert list(h5) == ["renamed"] and len(h5["renamed"]) == min(3, len(direct))
    np.testing.assert_allclose(h5["renamed"].centres, direct.centres[:3], atol=1e-9)


def _record_of_view(object_id, observed, prepared):
    """A dataset record holding one rendered view (no grasps needed for predict)."""
    from gpnet.data.records import ObjectRecord

    view = observed.view
    cam = view.camera
    h, w = cam.intrinsics.shape
    empty = np.zeros((0, 3))
    return ObjectRecord(
        object_id=object_id, seed=0, config={}, config_sha256="x", protocol="gpnet", outcome_names={0: "success"},
        object_attrs={"mass": 0.1, "com": np.zeros(3), "inertia": np.eye(3) * 1e-4, "friction": 0.5,
                      "spinning_friction": 0.0, "rolling_friction": 0.0, "density": 2000.0, "scale": 1.0,
                      "source": "box.obj", "source_sha256": "f" * 64},
        vertices=np.asarray(prepared.mesh.vertices), faces=np.asarray(prepared.mesh.faces),
        scene_poses=observed.pose[None],
        candidates={"scene": np.zeros(0, np.int32), "centres": empty, "quaternions": np.zeros((0, 4)),
                    "widths": np.zeros(0), "pitches": np.zeros(0), "contacts": np.zeros((0, 2, 3)),
                    "normals": np.zeros((0, 2, 3)), "pair": np.zeros(0, np.int64), "epsilon": np.zeros(0),
                    "outcome": np.zeros(0, np.int8), "success": np.zeros(0, bool)},
        views={"scene": np.zeros(1, np.int32),
               "intrinsics": np.array([[cam.intrinsics.fx, cam.intrinsics.fy, cam.intrinsics.cx, cam.intrinsics.cy]]),
               "extrinsics": np.asarray(cam.extrinsics)[None], "depth": np.asarray(view.depth)[None],
               "rgb": np.asarray(view.rgb)[None], "mask": np.asarray(view.mask, np.int16)[None]},
        image_size=(w, h), versions={"gpnet": "test"})


def test_cli_predict_dataset_view_matches_the_rendered_cloud(tmp_path, tiny_checkpoint, prepared, observed, capsys):
    from gpnet.data.records import write_record

    data = tmp_path / "ds"
    write_record(data / "objects" / "box.h5", _record_of_view("box", observed, prepared))
    out = tmp_path / "d.txt"
    assert main(["predict", "--data", str(data), "--object-id", "box", "--view", "0", "--checkpoint", str(tiny_checkpoint),
                 "--out", str(out)]) == 0
    direct = predict(observed.points, checkpoint=tiny_checkpoint, camera_position=observed.view.camera.position)
    got = read_gpnet_text(out)["box"]
    assert len(got) == len(direct) > 0
    np.testing.assert_allclose(got.centres, direct.centres, atol=1e-6)
    capsys.readouterr()
    assert main(["predict", "--data", str(data), "--object-id", "box", "--view", "1", "--checkpoint", str(tiny_checkpoint),
                 "--out", str(tmp_path / "e.txt")]) == 1
    assert "has 1 views" in capsys.readouterr().err
    assert main(["predict", "--data", str(data), "--object-id", "nope", "--checkpoint", str(tiny_checkpoint),
                 "--out", str(tmp_path / "e.txt")]) == 1
    assert "no object 'nope'" in capsys.readouterr().err
    assert main(["predict", "--data", str(data), "--checkpoint", str(tiny_checkpoint), "--out", str(tmp_path / "e.txt")]) == 1
    assert "--object-id" in capsys.readouterr().err
    assert not (tmp_path / "e.txt").exists()


def test_bad_view_and_bad_folder_give_one_line_errors(tmp_path, tiny_checkpoint, prepared, capsys):
    assert main(["predict", "--object", str(prepared.root), "--view", "-1", "--checkpoint", str(tiny_checkpoint),
                 "--out", str(tmp_path / "x.txt")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error:") and "--view" in err and len(err.strip().splitlines()) == 1
    (tmp_path / "empty").mkdir()
    assert main(["predict", "--object", str(tmp_path / "empty"), "--checkpoint", str(tiny_checkpoint),
                 "--out", str(tmp_path / "x.txt")]) == 1
    assert "neither a prepared object" in capsys.readouterr().err
    assert not (tmp_path / "x.txt").exists()


def test_default_checkpoint_is_used_and_its_absence_is_one_clear_error(tmp_path, tiny_checkpoint, prepared, observed,
                                                                       monkeypatch, capsys):
    import gpnet.model.checkpoint as checkpoint

    monkeypatch.setattr(checkpoint, "DEFAULT_CHECKPOINT", tmp_path / "missing" / "gpnet_compact.pt")
    with pytest.raises(GpnetError, match="no shipped checkpoint"):
        gpnet.predict(observed.points)
    assert main(["predict", "--object", str(prepared.root), "--out", str(tmp_path / "x.txt")]) == 1
    err = capsys.readouterr().err
    assert "no shipped checkpoint" in err and "--checkpoint" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.txt").exists()
    with pytest.raises(GpnetError, match="no such checkpoint"):
        gpnet.predict(observed.points, checkpoint=tmp_path / "other.pt")
    monkeypatch.setattr(checkpoint, "DEFAULT_CHECKPOINT", tiny_checkpoint)
    default, named = gpnet.predict(observed.points), gpnet.predict(observed.points, checkpoint=tiny_checkpoint)
    assert len(default) == len(named) > 0          # the default filters leave grasps to compare
    np.testing.assert_array_equal(default.centres, named.centres)


def test_shipped_checkpoint_path_is_package_data():
    import gpnet.model.checkpoint as checkpoint

    assert checkpoint.DEFAULT_CHECKPOINT.name == "gpnet_compact.pt"
    assert checkpoint.DEFAULT_CHECKPOINT.parent == __import__("pathlib").Path(gpnet.__file__).parent / "checkpoints"


def test_shipped_checkpoint_loads_and_predicts_by_default(observed):
    import gpnet.model.checkpoint as checkpoint

    assert checkpoint.DEFAULT_CHECKPOINT.is_file(), "the shipped checkpoint is missing from the package"
    assert checkpoint.DEFAULT_CHECKPOINT.stat().st_size < 30 * 2**20
    from gpnet.model.inference import PredictConfig

    grasps = gpnet.predict(observed.points)
    assert len(grasps) >= 1
    assert np.all(np.diff(grasps.scores) <= 0) and np.all(grasps.scores >= PredictConfig().score_threshold)
    assert np.all(grasps.widths < 0.085)

def test_cli_predicts_every_object_of_a_split_into_one_file(tmp_path, tiny_checkpoint, prepared, observed, capsys):
    from gpnet.data.records import write_record
    from gpnet.data.splits import write_splits

    data = tmp_path / "ds"
    for name in ("a", "b", "c"):
        write_record(data / "objects" / f"{name}.h5", _record_of_view(name, observed, prepared))
    write_splits(data, {"train": ["a"], "test": ["b", "c"]})
    out = tmp_path / "split.h5"
    assert main(["predict", "--data", str(data), "--split", "test", "--checkpoint", str(tiny_checkpoint), "--out", str(out)]) == 0
    sets = read_grasp_sets(out)
    assert list(sets) == ["b", "c"]
    direct = predict(observed.points, checkpoint=tiny_checkpoint, camera_position=observed.view.camera.position)
    assert len(direct) > 0                          # the default filters leave grasps to compare
    for name in ("b", "c"):
        assert len(sets[name]) == len(direct)
        np.testing.assert_allclose(sets[name].centres, direct.centres, atol=1e-9)
    capsys.readouterr()
    assert main(["predict", "--data", str(data), "--split", "val", "--checkpoint", str(tiny_checkpoint), "--out", str(out)]) == 1
    assert "--split must be" in capsys.readouterr().err
