"""Dataset schema round trip, splits, info and interop on a hand-built record."""

from __future__ import annotations

import numpy as np
import pytest

from gpnet.data.info import analytic_agreement, dataset_info, rank_auc
from gpnet.data.interop import (
    ACRONYM_SUCCESS,
    export_acronym,
    export_gpnet_annotations,
    import_acronym,
    import_gpnet_annotations,
    record_grasps,
)
from gpnet.data.records import DatasetError, ObjectRecord, read_header, read_record, read_view, write_record
from gpnet.data.splits import make_splits, read_splits, write_splits
from gpnet.grasp import Grasps, rotation_distance


def hand_record(object_id="box_0", n=12, views=2, h=6, w=8, seed=0) -> ObjectRecord:
    rng = np.random.default_rng(seed)
    c1 = rng.uniform(-0.03, 0.03, (n, 3)) + [0, 0, 0.05]
    c2 = c1 + rng.normal(size=(n, 3)) * 0.02
    g = Grasps.from_contacts(c1, c2, rng.uniform(0, np.pi, n), normals=np.stack([-np.ones((n, 3)), np.ones((n, 3))], 1) / np.sqrt(3),
                             groups=np.arange(n) // 2)
    pose = np.eye(4)
    pose1 = np.eye(4)
    pose1[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    pose1[2, 3] = 0.01
    success = rng.random(n) > 0.5
    return ObjectRecord(
        object_id=object_id, seed=seed, config={"a": 1}, config_sha256="abc", protocol="seed",
        outcome_names={0: "success", 5: "dropped"},
        object_attrs={"mass": 0.2, "com": np.zeros(3), "inertia": np.eye(3) * 1e-4, "friction": 0.5,
                      "spinning_friction": 0.1, "rolling_friction": 0.1, "density": 2000.0, "scale": 1.0,
                      "source": "box.obj", "source_sha256": "f" * 64},
        vertices=rng.random((8, 3)), faces=rng.integers(0, 8, (12, 3)),
        scene_poses=np.stack([pose, pose1]),
        candidates={"scene": (np.arange(n) % 2).astype(np.int32), "centres": g.centres, "quaternions": g.quaternions,
                    "widths": g.widths, "pitches": g.pitches(), "contacts": g.contacts, "normals": g.normals,
                    "pair": g.groups, "epsilon": rng.uniform(-1, 0.3, n), "outcome": np.where(success, 0, 5).astype(np.int8),
                    "success": success},
        views={"scene": np.array([0, 1], np.int32)[:views], "intrinsics": np.tile([100.0, 100, 4, 3], (views, 1)),
               "extrinsics": np.tile(np.eye(4), (views, 1, 1)), "depth": rng.random((views, h, w)).astype(np.float32),
               "rgb": rng.integers(0, 255, (views, h, w, 3), dtype=np.uint8),
               "mask": rng.integers(-2, 1, (views, h, w)).astype(np.int16)},
        image_size=(w, h), versions={"gpnet": "test"},
    )


def test_record_round_trip_is_exact(tmp_path):
    rec = hand_record()
    write_record(tmp_path / "box_0.h5", rec)
    back = read_record(tmp_path / "box_0.h5")
    assert back.object_id == rec.object_id and back.outcome_names == rec.outcome_names
    for key, value in rec.candidates.items():
        assert np.array_equal(back.candidates[key], value), key
    for key, value in rec.views.items():
        assert np.array_equal(back.views[key], value), key
    assert np.array_equal(back.scene_poses, rec.scene_poses)
    assert back.object_attrs["mass"] == 0.2 and back.image_size == (8, 6)
    assert read_header(tmp_path / "box_0.h5")["config_sha256"] == "abc"
    assert read_view(tmp_path / "box_0.h5", 1)["depth"].shape == (6, 8)
    assert back.statistics()["candidates"] == 12


def test_equal_records_give_identical_bytes(tmp_path):
    write_record(tmp_path / "a.h5", hand_record())
    write_record(tmp_path / "b.h5", hand_record())
    assert (tmp_path / "a.h5").read_bytes() == (tmp_path / "b.h5").read_bytes()


def test_corrupt_missing_and_foreign_files_name_the_file(tmp_path):
    with pytest.raises(DatasetError, match="no such dataset file"):
        read_record(tmp_path / "none.h5")
    (tmp_path / "bad.h5").write_bytes(b"garbage" * 10)
    with pytest.raises(DatasetError, match="bad.h5: corrupt"):
        read_record(tmp_path / "bad.h5")
    import h5py

    with h5py.File(tmp_path / "old.h5", "w") as f:
        f.attrs["schema_version"] = 99
    with pytest.raises(DatasetError, match="schema version 99"):
        read_header(tmp_path / "old.h5")
    write_record(tmp_path / "ok.h5", hand_record())
    with pytest.raises(DatasetError, match="view 7 out of range"):
        read_view(tmp_path / "ok.h5", 7)


def test_splits_are_disjoint_stable_and_deterministic(tmp_path):
    ids = [f"obj{i}" for i in range(50)]
    s = make_splits(ids, 0.2, seed=1)
    assert set(s["train"]) | set(s["test"]) == set(ids) and not set(s["train"]) & set(s["test"])
    assert 3 <= len(s["test"]) <= 20
    more = make_splits(ids + ["new1", "new2"], 0.2, seed=1)
    assert set(s["test"]) <= set(more["test"])  # adding objects never moves old ones
    write_splits(tmp_path, s)
    assert read_splits(tmp_path) == s
    two = make_splits(["a", "b"], 0.2)
    assert len(two["train"]) == 1 and len(two["test"]) == 1


def _dataset(tmp_path, n_objects=3):
    tmp_path.mkdir(parents=True, exist_ok=True)
    (tmp_path / "config.json").write_text("{}")
    for i in range(n_objects):
        write_record(tmp_path / "objects" / f"obj{i}.h5", hand_record(f"obj{i}", seed=i))
    return tmp_path


def test_info_counts_and_agreement(tmp_path):
    root = _dataset(tmp_path)
    report = dataset_info(root)
    assert report["totals"]["objects"] == 3 and report["totals"]["candidates"] == 36
    assert sum(report["outcomes"].values()) == 36
    assert rank_auc(np.array([0.1, 0.2, 0.3, 0.4]), np.array([0, 0, 1, 1])) == 1.0
    assert rank_auc(np.array([0.4, 0.3]), np.array([0, 1])) == 0.0
    a = analytic_agreement(np.array([0.1, -1, 0.2, -1]), np.array([1, 0, 0, 1]))
    assert a["agreement"] == 0.5 and a["success_rate_if_force_closure"] == 0.5


def test_acronym_export_import_round_trip(tmp_path):
    root = _dataset(tmp_path / "ds", 2)
    files = export_acronym(root, tmp_path / "acronym")
    loaded = import_acronym(files)
    rec = read_record(root / "objects" / "obj1.h5")
    grasps, success = loaded["obj1"]
    assert np.array_equal(success, np.concatenate([rec.candidates["success"][rec.candidates["scene"] == s] for s in (0, 1)]))
    # exported in the object frame: scene 1's pose is undone
    world, _ = record_grasps(rec, 1)
    n0 = int((rec.candidates["scene"] == 0).sum())
    back = grasps[n0:].transformed(rec.scene_poses[1])
    assert np.allclose(back.centres, world.centres) and np.allclose(rotation_distance(back.rotations, world.rotations), 0, atol=1e-6)
    import h5py

    with h5py.File(files[0], "r") as f:
        assert f[f"grasps/qualities/{ACRONYM_SUCCESS}"].shape == (12,) and "object/scale" in f


def test_gpnet_annotations_export_import_round_trip(tmp_path):
    root = _dataset(tmp_path / "ds", 1)
    ids = export_gpnet_annotations(root, tmp_path / "annotations")
    assert ids == ["obj0_scene0", "obj0_scene1"]
    loaded = import_gpnet_annotations(tmp_path / "annotations")
    rec = read_record(root / "objects" / "obj0.h5")
    world, success = record_grasps(rec, 1)
    g, s = loaded["obj0_scene1"]
    assert np.array_equal(s, success)
    assert np.allclose(g.centres, world.centres)  # simulator centres in the files, converted back
    c = np.load(tmp_path / "annotations" / "candidate" / "obj0_scene1_cos.npy")
    assert np.allclose(c, np.cos(world.pitches()))
