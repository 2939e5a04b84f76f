"""``gpnet evaluate``, ``gpnet benchmark-planners`` and ``gpnet view`` end to end on small files."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from gpnet.cli.main import main
from gpnet.evaluate.inputs import load_observations, save_observations
from gpnet.evaluate.planners import Observation
from gpnet.grasp import Grasps, read_grasp_sets, write_grasp_sets, write_gpnet_text


@pytest.fixture
def workspace(tmp_path):
    """Two box objects (meshes), ground truth for both, predictions for one."""
    objects = tmp_path / "objects"
    objects.mkdir()
    box = trimesh.creation.box((0.04, 0.06, 0.05))
    box.apply_translation((0, 0, 0.025))
    for name in ("a", "b"):
        box.export(objects / f"{name}.obj")
    c1 = np.array([[-0.02, y, 0.04] for y in np.linspace(-0.1, 0.1, 5)])  # 5 cm apart: distinct
    gt = Grasps.from_contacts(c1, c1 * [-1, 1, 1], np.full(5, np.pi / 2))
    write_grasp_sets(tmp_path / "gt.h5", {"a": gt, "b": gt}, {"a": {"success": np.array([1, 1, 0, 0, 0.0])}})
    # predictions for "a": the two positives (one as its 180° twin), then a miss
    twin = gt.rotations[1] @ np.diag([-1.0, -1.0, 1.0])
    pred = Grasps(np.array([gt.centres[0], gt.centres[1], [0.3, 0.3, 0.3]]),
                  np.stack([gt.rotations[0], twin, gt.rotations[0]]))
    write_gpnet_text(tmp_path / "pred.txt", {"a": pred})
    return tmp_path, objects


def test_evaluate_rule_report(workspace, capsys):
    root, objects = workspace
    out = root / "report"
    code = main(["evaluate", "--predictions", str(root / "pred.txt"), "--objects", str(objects),
                 "--ground-truth", str(root / "gt.h5"), "--rule", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "without predictions (counted as 0): b" in captured.out
    summary = json.loads((out / "summary.json").read_text())
    # "a": top-k counts (GPNet's rule) 1, 1, 1, 3 of [hit, hit(twin), miss] -> 100/100/100/66.7; "b": 0
    np.testing.assert_allclose(summary["rule"]["success"], [50.0, 50.0, 50.0, 100.0 / 3.0])
    # "a" has 2 positives: coverage 50/50/50/100; "b" 0 -> halves
    np.testing.assert_allclose(summary["rule"]["coverage"], [25.0, 25.0, 25.0, 50.0])
    assert summary["rule"]["config"]["top_k_rule"] == "gpnet-rule"
    # --top-k-rule ceil: 1, 1, 2, 3
    assert main(["evaluate", "--predictions", str(root / "pred.txt"), "--objects", str(objects),
                 "--ground-truth", str(root / "gt.h5"), "--top-k-rule", "ceil", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    np.testing.assert_allclose(summary["rule"]["coverage"], [25.0, 25.0, 50.0, 50.0])
    capsys.readouterr()
    assert main(["evaluate", "--predictions", str(root / "pred.txt"), "--objects", str(objects),
                 "--ground-truth", str(root / "gt.h5"), "--top-k-rule", "floor"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error:") and "top_k_rule must be one of ceil, gpnet-sim, gpnet-rule" in err
    assert err.count("\n") == 1
    assert summary["rule"]["missing_predictions"] == ["b"]
    assert (out / "success_coverage.png").is_file() and "`b`" in (out / "report.md").read_text()


@pytest.mark.parametrize("content, message", [
    ("", "empty predictions file"),
    ("a\n0,0,0,1,0,0,0\n0,0,0,1,0,0\n", ":3: expected 7 comma-separated numbers"),
    ("a\n0,0,x,1,0,0,0\n", ":2: not a number"),
    ("0,0,0,1,0,0,0\n", ":1: a grasp line before any object id line"),
    ("zzz\n0,0,0,1,0,0,0\n", "unknown to .*objects: zzz"),
])
def test_evaluate_bad_predictions(workspace, capsys, content, message):
    import re

    root, objects = workspace
    bad = root / "bad.txt"
    bad.write_text(content)
    code = main(["evaluate", "--predictions", str(bad), "--objects", str(objects), "--ground-truth", str(root / "gt.h5")])
    err = capsys.readouterr().err
    assert code == 1 and err.startswith("error: ") and len(err.strip().splitlines()) == 1
    assert re.search(message, err), err


def test_evaluate_bad_arguments(workspace, capsys):
    root, objects = workspace
    pred = str(root / "pred.txt")
    assert main(["evaluate", "--predictions", pred, "--objects", str(objects)]) == 1
    assert "needs --ground-truth" in capsys.readouterr().err
    assert main(["evaluate", "--predictions", pred, "--objects", str(objects), "--data", str(root)]) == 1
    assert "exactly one of" in capsys.readouterr().err
    assert main(["evaluate", "--predictions", str(root / "missing.txt"), "--objects", str(objects),
                 "--ground-truth", str(root / "gt.h5")]) == 1
    assert "no such file" in capsys.readouterr().err
    partial = root / "partial.txt"
    write_gpnet_text(partial, {"a": read_grasp_sets(root / "pred.txt")["a"]})
    (objects / "c.obj").write_text((objects / "a.obj").read_text())
    assert main(["evaluate", "--predictions", str(partial), "--objects", str(objects),
                 "--ground-truth", str(root / "gt.h5")]) == 1
    assert "no grasps for 1 evaluated object(s): c" in capsys.readouterr().err


def test_evaluate_sim_then_view_by_outcome(workspace, capsys, monkeypatch):
    from gpnet.sim import TrialResults, engines

    calls = []

    def fake_simulate_gpnet(mesh_path, grasps, config=None, progress=None, gpnet_object=None):
        calls.append((mesh_path.name, len(grasps)))
        n = len(grasps)
        codes = np.where(grasps.centres[:, 2] < 0.1, 0, 1)   # the far-away miss "collides"
        return TrialResults.unmeasured(codes, np.ones(n), np.full(n, np.nan), protocol="gpnet")

    monkeypatch.setitem(engines.ENGINE_FUNCTIONS, ("pybullet", "gpnet"), fake_simulate_gpnet)
    root, objects = workspace
    out = root / "simreport"
    code = main(["evaluate", "--predictions", str(root / "pred.txt"), "--objects", str(objects), "--sim",
                 "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    assert calls == [("a.obj", 3)]
    summary = json.loads((out / "summary.json").read_text())
    np.testing.assert_allclose(summary["sim"]["success"], [50.0, 50.0, 50.0, 100.0 / 3.0])
    assert summary["sim"]["outcomes"] == {"success": 2, "collide_ground": 1, "collide_object": 0, "untouched": 0,
                                          "incorrect_contact": 0, "fallen": 0, "timeout": 0}
    for png in ("outcomes.png", "calibration.png"):
        assert (out / png).stat().st_size > 1000
    png = root / "view.png"
    code = main(["view", "--grasps", str(out / "simulated.h5"), "--colour-by", "outcome",
                 "--objects", str(objects), "--png", str(png)])
    assert code == 0, capsys.readouterr().err
    assert png.stat().st_size > 5000
    from gpnet.evaluate.inputs import read_outcome_names

    assert read_outcome_names(out / "simulated.h5")[1] == "collide_ground"   # the legend's names travel with the file
    assert read_outcome_names(root / "pred.txt") == {}
    # score colouring of a file without outcomes works; outcome colouring says what is missing
    assert main(["view", "--grasps", str(root / "pred.txt"), "--mesh", str(objects / "a.obj"), "--png", str(png)]) == 0
    assert main(["view", "--grasps", str(root / "pred.txt"), "--colour-by", "outcome", "--png", str(png)]) == 1
    assert "no 'outcome' quality" in capsys.readouterr().err
    assert main(["view", "--grasps", str(root / "pred.txt")]) == 1
    assert "--png FILE and/or --serve" in capsys.readouterr().err


@pytest.mark.parametrize("args, message", [
    (["--engine", "odes"], "unknown engine 'odes' (use pybullet, mujoco)"),
    (["--engine", "mujoco"], "the mujoco engine does not run the gpnet protocol"),
    (["--protocol", "magic"], "unknown protocol 'magic' (use seed, gpnet)"),
    (["--protocol", "seed"], "--sim --protocol seed needs --data DATASET"),
])
def test_evaluate_sim_engine_and_protocol_errors(workspace, capsys, args, message):
    root, objects = workspace
    code = main(["evaluate", "--predictions", str(root / "pred.txt"), "--objects", str(objects), "--sim", *args])
    err = capsys.readouterr().err
    assert code == 1 and err.startswith("error:") and err.count("\n") == 1
    assert message in err, err


def test_benchmark_planners_sim_goes_through_the_engine_registry(workspace, capsys, monkeypatch):
    from gpnet.sim import TrialResults, engines

    calls = []

    def fake(mesh_path, grasps, config=None, progress=None, gpnet_object=None):
        calls.append(mesh_path.name)
        n = len(grasps)
        return TrialResults.unmeasured(np.zeros(n), np.ones(n), np.full(n, np.nan), protocol="gpnet")

    monkeypatch.setitem(engines.ENGINE_FUNCTIONS, ("pybullet", "gpnet"), fake)
    root, objects = workspace
    box = trimesh.load(objects / "a.obj")
    obs_file = root / "obs.npz"
    save_observations(obs_file, [Observation("a", np.asarray(box.sample(500)), None, 0)])
    base = ["benchmark-planners", "--objects", str(objects), "--observations", str(obs_file), "--planner", "random",
            "--n-grasps", "20", "--sim", "--max-sim-grasps", "5"]
    assert main(base + ["--out", str(root / "bench")]) == 0, capsys.readouterr().err
    assert calls == ["a.obj"]
    summary = json.loads((root / "bench" / "summary.json").read_text())
    assert summary["benchmark"]["planners"][0]["sim_success"] == [100.0] * 4
    assert main(base + ["--engine", "mujoco"]) == 1
    assert "does not run the gpnet protocol" in capsys.readouterr().err


def test_benchmark_planners_on_saved_observations(workspace, capsys):
    root, objects = workspace
    box = trimesh.load(objects / "a.obj")
    points = np.asarray(box.sample(1500))
    obs_file = root / "obs.npz"
    save_observations(obs_file, [Observation("a", points, np.array([0.4, 0.0, 0.3]), 0),
                                 Observation("b", points, None, 1)])
    loaded = load_observations(obs_file)
    assert [(o.object_id, o.view) for o in loaded] == [("a", 0), ("b", 1)] and loaded[1].camera_position is None
    out = root / "bench"
    code = main(["benchmark-planners", "--objects", str(objects), "--ground-truth", str(root / "gt.h5"),
                 "--observations", str(obs_file), "--planner", "random", "--planner", "antipodal",
                 "--n-grasps", "200", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads((out / "summary.json").read_text())
    rows = {r["planner"]: r for r in summary["benchmark"]["planners"]}
    assert set(rows) == {"random", "antipodal"}
    assert rows["random"]["mean_grasps"] == 200 and rows["random"]["observations"] == 2
    assert all(0 <= v <= 100 for r in rows.values() for v in r["success"] + r["coverage"])
    assert (out / "planners.csv").is_file() and (out / "success_coverage.png").is_file()


def test_bad_observations_file(tmp_path, capsys):
    bad = tmp_path / "obs.npz"
    np.savez(bad, **{"a/points": np.zeros((3, 3))})
    objects = tmp_path / "objects"
    objects.mkdir()
    (objects / "a.obj").write_text("v 0 0 0\n")
    assert main(["benchmark-planners", "--objects", str(objects), "--observations", str(bad)]) == 1
    assert "unexpected array 'a/points'" in capsys.readouterr().err


def dataset_record(object_id: str, scenes: int, n: int = 8, seed: int = 0):
    """A hand-built dataset record: ``n`` candidates spread over ``scenes`` scenes."""
    from gpnet.data.records import ObjectRecord

    rng = np.random.default_rng(seed)
    c1 = np.stack([np.full(n, -0.02), np.linspace(-0.2, 0.2, n), np.full(n, 0.04)], axis=1)
    g = Grasps.from_contacts(c1, c1 * [-1, 1, 1], np.full(n, np.pi / 2), normals=np.zeros((n, 2, 3)),
                             groups=np.arange(n))
    success = np.arange(n) % 2 == 0
    views = 1
    return ObjectRecord(
        object_id=object_id, seed=seed, config={}, config_sha256="0", protocol="seed",
        outcome_names={0: "success", 6: "dropped"},
        object_attrs={"mass": 0.2, "com": np.zeros(3), "inertia": np.eye(3) * 1e-4, "friction": 0.5,
                      "spinning_friction": 0.1, "rolling_friction": 0.1, "density": 2000.0, "scale": 1.0,
                      "source": "box.obj", "source_sha256": "f" * 64},
        vertices=rng.random((8, 3)), faces=rng.integers(0, 8, (12, 3)), scene_poses=np.stack([np.eye(4)] * scenes),
        candidates={"scene": (np.arange(n) % scenes).astype(np.int32), "centres": g.centres,
                    "quaternions": g.quaternions, "widths": g.widths, "pitches": g.pitches(), "contacts": g.contacts,
                    "normals": g.normals, "pair": g.groups, "epsilon": np.zeros(n),
                    "outcome": np.where(success, 0, 6).astype(np.int8), "success": success},
        views={"scene": np.zeros(views, np.int32), "intrinsics": np.tile([100.0, 100, 4, 3], (views, 1)),
               "extrinsics": np.tile(np.eye(4), (views, 1, 1)), "depth": np.ones((views, 6, 8), np.float32),
               "rgb": np.zeros((views, 6, 8, 3), np.uint8), "mask": np.zeros((views, 6, 8), np.int16)},
        image_size=(8, 6), versions={"gpnet": "test"})


def test_evaluate_on_a_dataset(tmp_path, capsys):
    from gpnet.data.interop import record_grasps
    from gpnet.data.records import write_record
    from gpnet.data.splits import write_splits
    from gpnet.evaluate.inputs import DatasetGroundTruth

    data = tmp_path / "ds"
    one, two = dataset_record("one", 1), dataset_record("two", 2, seed=1)
    write_record(data / "objects" / "one.h5", one)
    write_record(data / "objects" / "two.h5", two)
    write_splits(data, {"train": ["one"], "test": ["two"]})
    gt = DatasetGroundTruth(data)
    assert gt.object_ids() == ["one", "two_scene0", "two_scene1"]
    assert DatasetGroundTruth(data, "test").object_ids() == ["two_scene0", "two_scene1"]
    grasps, success = gt.grasps("two_scene1")
    expected, ok = record_grasps(two, 1)
    np.testing.assert_allclose(grasps.centres, expected.centres)
    assert success.tolist() == ok.tolist() == [False] * 4           # odd candidates fail
    # predict exactly scene 0's positives of "two"
    positives = gt.grasps("two_scene0")
    write_gpnet_text(tmp_path / "p.txt", {"two_scene0": positives[0][positives[1]]})
    out = tmp_path / "rep"
    assert main(["evaluate", "--predictions", str(tmp_path / "p.txt"), "--data", str(data), "--split", "test",
                 "--out", str(out)]) == 0, capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())["rule"]
    assert summary["missing_predictions"] == ["two_scene1"] and summary["without_positives"] == ["two_scene1"]
    assert summary["success"] == [50.0] * 4 and summary["coverage"][-1] == 100.0
    assert main(["evaluate", "--predictions", str(tmp_path / "p.txt"), "--data", str(tmp_path)]) == 1
    assert "not a gpnet dataset" in capsys.readouterr().err
