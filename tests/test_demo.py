"""``gpnet demo`` end to end (tiny explicit checkpoint, small views), its consistency with
``gpnet predict`` and ``gpnet evaluate``, and its clear errors."""

import json

import numpy as np
import pytest

from gpnet.cli.main import main
from gpnet.evaluate.rule import top_k_counts
from gpnet.grasp import read_gpnet_text, read_grasp_sets

SMALL = ["--width", "160", "--height", "120"]
MUG = "mug-s0-000"


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory, tiny_checkpoint):
    """The demo (both protocols), every engine call recorded through the engine registry."""
    from gpnet.sim import engines

    out = tmp_path_factory.mktemp("demo") / "out"
    calls = []
    with pytest.MonkeyPatch.context() as patch:
        for key in (("pybullet", "gpnet"), ("pybullet", "seed")):
            real = engines.engine_function(*key)

            def recorder(*args, _real=real, _key=key, **kwargs):
                calls.append(_key)
                return _real(*args, **kwargs)

            patch.setitem(engines.ENGINE_FUNCTIONS, key, recorder)
        assert main(["demo", "--out", str(out), "--checkpoint", str(tiny_checkpoint), *SMALL, "--sim-grasps", "6",
                     "--count", "6", "--threads", "1", "--seed-protocol"]) == 0
    return out, calls


@pytest.fixture(scope="module")
def demo_out(demo_run):
    return demo_run[0]


def test_demo_simulates_through_the_engine_registry(demo_run):
    out, calls = demo_run
    row = json.loads((out / "summary.json").read_text())["objects"][0]
    assert calls == [("pybullet", "gpnet"), ("pybullet", "seed")]
    assert len(row["gpnet_success"]) == len(row["seed_success"]) == 4


def test_demo_writes_grasps_simulation_summary_and_picture(demo_out):
    text = read_gpnet_text(demo_out / "grasps.txt")
    h5 = read_grasp_sets(demo_out / "grasps.h5")
    assert list(text) == list(h5) == [MUG]
    grasps = h5[MUG]
    assert len(grasps) > 0
    np.testing.assert_allclose(text[MUG].centres, grasps.centres, atol=1e-9)
    assert np.all(np.diff(grasps.scores) <= 0)                                       # best first
    summary = json.loads((demo_out / "summary.json").read_text())
    row = summary["objects"][0]
    assert row["object_id"] == MUG and row["n_grasps"] == len(grasps) and row["predict_s"] > 0
    n_sim = min(6, len(grasps))
    assert row["n_simulated"] == n_sim
    # the printed success@k % are those of the simulated outcomes written beside them
    from gpnet.evaluate.inputs import read_quality

    outcome = read_quality(demo_out / "simulated.h5", "outcome")[MUG]
    assert outcome.shape == (n_sim,)
    counts = top_k_counts(n_sim, [10, 30, 50, 100], "gpnet-sim")  # the simulation rule
    expected = [100.0 * np.mean(outcome[:c] == 0) for c in counts]
    np.testing.assert_allclose(row["gpnet_success"], expected)
    np.testing.assert_allclose(read_grasp_sets(demo_out / "simulated.h5")[MUG].centres, grasps.centres[:n_sim])
    # the posed scene mesh stands on the table, centred on the workspace
    from gpnet.viz.render_png import load_mesh_arrays

    vertices, _ = load_mesh_arrays(demo_out / "scenes" / f"{MUG}.obj")
    assert abs(vertices[:, 2].min()) < 0.005
    np.testing.assert_allclose(0.5 * (vertices.min(0) + vertices.max(0))[:2], 0.0, atol=0.005)
    assert row["png"] == str(demo_out / "grasps.png")
    png = (demo_out / "grasps.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    cloud = np.load(demo_out / f"{MUG}_cloud.npy")
    assert cloud.shape[1] == 3 and len(cloud) == row["n_points"]


def test_demo_grasps_equal_gpnet_predict_on_the_prepared_object(demo_out, tiny_checkpoint, tmp_path):
    out = tmp_path / "p.txt"
    assert main(["predict", "--object", str(demo_out / "objects" / MUG), "--view", "0", *SMALL,
                 "--checkpoint", str(tiny_checkpoint), "--out", str(out)]) == 0
    np.testing.assert_allclose(read_gpnet_text(out)[MUG].centres, read_grasp_sets(demo_out / "grasps.h5")[MUG].centres,
                               atol=1e-9)


def test_evaluate_reproduces_the_demo_simulation(demo_out, tmp_path):
    report = tmp_path / "report"
    assert main(["evaluate", "--predictions", str(demo_out / "grasps.h5"), "--objects", str(demo_out / "scenes"),
                 "--sim", "--protocol", "gpnet", "--max-sim-grasps", "6", "--out", str(report)]) == 0
    assert (report / "report.md").is_file()
    from gpnet.evaluate.inputs import read_quality

    # the same top grasps on the same posed mesh under the same protocol: the same outcomes
    np.testing.assert_array_equal(read_quality(report / "simulated.h5", "outcome")[MUG],
                                  read_quality(demo_out / "simulated.h5", "outcome")[MUG])


def test_demo_errors_are_one_line_and_write_nothing(tmp_path, tiny_checkpoint, monkeypatch, capsys):
    import gpnet.model.checkpoint as checkpoint

    monkeypatch.setattr(checkpoint, "DEFAULT_CHECKPOINT", tmp_path / "none" / "gpnet_compact.pt")
    assert main(["demo", "--out", str(tmp_path / "a")]) == 1
    err = capsys.readouterr().err
    assert "no shipped checkpoint" in err and "pass --checkpoint FILE" in err and len(err.strip().splitlines()) == 1
    assert main(["demo", "--out", str(tmp_path / "a"), "--checkpoint", str(tiny_checkpoint), "--object-id", "teapot"]) == 1
    assert "teapot" in capsys.readouterr().err
    assert main(["demo", "--out", str(tmp_path / "a"), "--checkpoint", str(tiny_checkpoint), "--view", "-2"]) == 1
    assert "--view" in capsys.readouterr().err
    assert not (tmp_path / "a").exists()


def test_demo_all_writes_an_evaluable_held_out_set(tmp_path, tiny_checkpoint):
    from gpnet.evaluate.simulation import list_mesh_ids

    out = tmp_path / "all"
    assert main(["demo", "--out", str(out), "--all", "--count", "2", "--checkpoint", str(tiny_checkpoint), *SMALL,
                 "--sim-grasps", "0", "--no-png", "--threads", "1"]) == 0
    ids = ["box-s0-000", "cylinder-s0-000"]
    assert sorted(read_grasp_sets(out / "grasps.h5")) == ids == list_mesh_ids(out / "scenes")
    assert not (out / "simulated.h5").exists()
    rows = json.loads((out / "summary.json").read_text())["objects"]
    assert [r["object_id"] for r in rows] == ids and all("gpnet_success" not in r for r in rows)
