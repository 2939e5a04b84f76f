"""``gpnet objects ...`` commands: prepare (progress, summary, skip, one line per failure,
exit code), synth and import-pybullet."""

from __future__ import annotations

import pytest

from gpnet.cli.main import main
from gpnet.objects import load_prepared, synthesize


pytestmark = pytest.mark.usefixtures("private_cache")


def test_prepare_batch_reports_failures_and_skips(tmp_path, capsys):
    inputs = tmp_path / "in"
    inputs.mkdir()
    synthesize("box", 1, 0)[0].export(inputs / "box.obj")
    synthesize("cylinder", 1, 0)[0].export(inputs / "cyl.stl")
    (inputs / "empty.obj").write_bytes(b"")
    (inputs / "noise.ply").write_bytes(bytes(range(256)) * 8)
    out = tmp_path / "out"
    code = main(["objects", "prepare", str(inputs), "--out", str(out), "--density", "1000", "--jobs", "2"])
    captured = capsys.readouterr()
    assert code == 1
    failed = [line for line in captured.err.splitlines() if line.startswith("failed:")]
    assert len(failed) == 2
    assert any("empty.obj" in line and "empty mesh" in line for line in failed)
    assert any("noise.ply" in line for line in failed)
    assert "2 prepared, 0 skipped (already prepared), 2 failed" in captured.out
    assert sorted(p.name for p in out.iterdir()) == ["box", "cyl"]  # nothing partial, nothing temporary
    assert load_prepared(out / "box").density == 1000.0
    code = main(["objects", "prepare", str(inputs / "box.obj"), str(inputs / "cyl.stl"), "--out", str(out), "--density", "1000"])
    assert code == 0
    assert "0 prepared, 2 skipped" in capsys.readouterr().out


def test_prepare_with_nothing_to_do(tmp_path, capsys):
    assert main(["objects", "prepare", str(tmp_path), "--out", str(tmp_path / "o")]) == 1
    assert "error: no mesh files found" in capsys.readouterr().err


def test_synth_writes_prepared_objects_and_meshes(tmp_path, capsys):
    out = tmp_path / "synth"
    assert main(["objects", "synth", "--category", "box", "--count", "2", "--seed", "4", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["box-s4-000", "box-s4-001"]
    obj = load_prepared(out / "box-s4-001")
    assert obj.scale == 1.0 and obj.mesh.is_watertight
    meshes = tmp_path / "meshes"
    assert main(["objects", "synth", "--category", "can", "--count", "3", "--out", str(meshes), "--meshes-only"]) == 0
    assert len(list(meshes.glob("can-s0-*.obj"))) == 3
    assert main(["objects", "synth", "--category", "teapot", "--out", str(meshes)]) == 1
    assert "unknown category" in capsys.readouterr().err


def test_import_pybullet(tmp_path, capsys):
    out = tmp_path / "pb"
    code = main(["objects", "import-pybullet", "--set", "random_urdfs", "--count", "2", "--out", str(out), "--decomposition", "none"])
    assert code == 0, capsys.readouterr()
    assert sorted(p.name for p in out.iterdir()) == ["random_urdfs-000", "random_urdfs-001"]
    obj = load_prepared(out / "random_urdfs-000")
    assert obj.mesh.extents.max() < 0.150
    assert main(["objects", "info", str(out / "random_urdfs-000")]) == 0
    assert "random_urdfs-000: mass" in capsys.readouterr().out


def test_prepare_prints_size_rule_warnings(tmp_path, capsys):
    import trimesh

    trimesh.creation.box(extents=(0.02, 0.03, 0.2)).export(tmp_path / "stick.obj")  # aspect 10
    assert main(["objects", "prepare", str(tmp_path / "stick.obj"), "--out", str(tmp_path / "o")]) == 0
    captured = capsys.readouterr()
    assert "warning: " in captured.err and "stick.obj" in captured.err and "aspect ratio" in captured.err
    assert "1 prepared" in captured.out


@pytest.mark.parametrize("command", ["prepare", "synth", "import-pybullet", "info"])
def test_help(command, capsys):
    assert main(["objects", command, "--help"]) == 0
    assert "Usage" in capsys.readouterr().out
