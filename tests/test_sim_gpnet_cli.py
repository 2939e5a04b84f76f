"""``gpnet simulate`` with the GPNet protocol: tables, success@k, process pool, bad input."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from gpnet.cli.main import main  # noqa: E402
from gpnet.evaluate.topk import success_at_k  # noqa: E402
from gpnet.grasp import Grasps, write_gpnet_text, write_grasp_sets  # noqa: E402
from sim_objects import make_box_object, side_grasps  # noqa: E402

# SIMULATOR centres on the 5 cm cube: success, ground collision, untouched, success
CENTRES = [[0.0, 0.0, 0.03], [0.0, 0.0, 0.0], [0.5, 0.0, 0.1], [0.003, 0.0, 0.035]]
EXPECTED = [0, 1, 3, 0]


@pytest.fixture(scope="module")
def objects(cube_obj) -> Path:
    """A folder of meshes holding only ``cube.obj`` (object id ``cube``)."""
    return cube_obj.parent


def read_table(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_success_at_k_uses_file_order():
    success = np.array([1, 0, 0, 0, 0, 0, 0, 0, 0, 1], bool)
    assert success_at_k(success, (10, 30, 50, 100), "gpnet-sim").tolist() == pytest.approx([100.0, 100 / 3, 20.0, 20.0])


def test_simulate_text_file_writes_the_table(tmp_path, objects, capsys):
    grasp_file = tmp_path / "poses.txt"
    write_gpnet_text(grasp_file, {"cube": side_grasps(CENTRES)})
    out = tmp_path / "outcomes.csv"
    assert main(["simulate", str(grasp_file), "--objects", str(objects), "--out", str(out)]) == 0
    rows = read_table(out)
    assert [r["object_id"] for r in rows] == ["cube"] * 4
    assert [int(r["grasp_index"]) for r in rows] == [0, 1, 2, 3]
    assert [int(r["outcome"]) for r in rows] == EXPECTED
    assert [r["outcome_name"] for r in rows] == ["success", "collide_ground", "untouched", "success"]
    printed = capsys.readouterr().out
    assert "cube" in printed and "overall" in printed and "@100%" in printed
    assert "50.0" in printed  # 2 of 4 succeed


def test_jobs_and_h5_input_give_the_same_table(tmp_path, objects):
    grasp_file = tmp_path / "sets.h5"
    write_grasp_sets(grasp_file, {"cube": side_grasps(CENTRES)})
    out = tmp_path / "jobs.csv"
    assert main(["simulate", str(grasp_file), "--objects", str(objects), "--jobs", "2", "--out", str(out)]) == 0
    assert [int(r["outcome"]) for r in read_table(out)] == EXPECTED


def test_missing_object_is_a_clear_error(tmp_path, objects, capsys):
    grasp_file = tmp_path / "poses.txt"
    write_gpnet_text(grasp_file, {"sphere": side_grasps(CENTRES)})
    assert main(["simulate", str(grasp_file), "--objects", str(objects)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error:") and "sphere" in err and err.count("\n") == 1


def test_malformed_pose_file_names_the_line(tmp_path, objects, capsys):
    grasp_file = tmp_path / "bad.txt"
    grasp_file.write_text("cube\n0,0,0.03,1,0,0,0\n0,0,oops,1,0,0,0\n")
    assert main(["simulate", str(grasp_file), "--objects", str(objects)]) == 1
    err = capsys.readouterr().err
    assert "bad.txt:3" in err and "not a number" in err


def test_bad_options(tmp_path, objects, capsys):
    grasp_file = tmp_path / "poses.txt"
    write_gpnet_text(grasp_file, {"cube": side_grasps(CENTRES)})
    assert main(["simulate", str(grasp_file), "--objects", str(objects), "--out", str(tmp_path / "t.xlsx")]) == 1
    assert "extension" in capsys.readouterr().err
    assert main(["simulate", str(grasp_file), "--objects", str(objects), "--protocol", "magic"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error:") and "unknown protocol 'magic'" in err and "seed, gpnet" in err


def test_parquet_table(tmp_path, objects, capsys):
    grasp_file = tmp_path / "poses.txt"
    write_gpnet_text(grasp_file, {"cube": side_grasps(CENTRES)[:2]})
    out = tmp_path / "outcomes.parquet"
    code = main(["simulate", str(grasp_file), "--objects", str(objects), "--out", str(out)])
    try:
        import pyarrow.parquet as pq
    except ImportError:
        assert code == 1 and "pyarrow" in capsys.readouterr().err and not out.exists()
        return
    assert code == 0
    table = pq.read_table(out).to_pydict()
    assert table["outcome"] == EXPECTED[:2] and table["object_id"] == ["cube", "cube"]


def test_seed_protocol_on_prepared_objects(tmp_path, capsys):
    from gpnet.sim.outcomes import Outcome

    make_box_object(tmp_path / "prepared", extents=(0.05, 0.05, 0.05), name="cube")
    c1 = np.array([[-0.025, 0.0, 0.0], [-0.025, 0.0, 0.01]])
    c2 = np.array([[0.025, 0.0, 0.0], [0.025, 0.0, 0.01]])
    grasp_file = tmp_path / "sets.h5"
    write_grasp_sets(grasp_file, {"cube": Grasps.from_contacts(c1, c2, np.array([np.pi / 2, np.pi / 2]))})
    tables = []
    for run in range(2):
        out = tmp_path / f"seed{run}.csv"
        assert main(["simulate", str(grasp_file), "--objects", str(tmp_path / "prepared"), "--protocol", "seed",
                     "--out", str(out)]) == 0
        tables.append(read_table(out))
    assert tables[0] == tables[1]  # seeded: replays are identical
    labels = {int(o): o.label for o in Outcome}
    assert [labels[int(r["outcome"])] for r in tables[0]] == [r["outcome_name"] for r in tables[0]]
    # a mesh folder is not a folder of prepared objects
    assert main(["simulate", str(grasp_file), "--objects", str(tmp_path), "--protocol", "seed"]) == 1
    assert "prepared object" in capsys.readouterr().err
