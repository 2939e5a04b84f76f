"""The method check's split (stratified, seeded, disjoint) and the dense config's scale, scene and view options."""
import json
import subprocess
import sys
from pathlib import Path

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


def _run(*args):
    return subprocess.run([sys.executable, *map(str, args)], capture_output=True, text=True)


def test_split_is_stratified_seeded_and_disjoint(tmp_path):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    ids = [f"box{i:03d}" for i in range(8)] + [f"cylinder{i:03d}" for i in range(6)] + [f"{i:032x}" for i in range(40)]
    for object_id in ids:
        (meshes / f"{object_id}.obj").write_text("v 0 0 0\n")
    results = []
    for work in ("a", "b"):
        done = _run(SCRIPTS / "method_check" / "split.py", meshes, tmp_path / work)
        assert done.returncode == 0, done.stderr
        results.append(json.loads((tmp_path / work / "split.json").read_text()))
    split = results[0]
    assert split == results[1]                                    # seeded
    held, train = split["heldout"], split["train"]
    assert len(held) == 30 and len(train) == len(ids) - 30
    assert sorted(held + train) == sorted(ids)                    # disjoint and complete
    assert sum(i.startswith("box") for i in held) == 3
    assert sum(i.startswith("cylinder") for i in held) == 2
    assert sorted(p.stem for p in (tmp_path / "a" / "heldout").glob("*.obj")) == sorted(held)
    assert sorted(p.stem for p in (tmp_path / "a" / "sources").glob("*.obj")) == sorted(train)


def test_split_refuses_too_few_objects(tmp_path):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    for object_id in ("box000", "cylinder000", "abc"):
        (meshes / f"{object_id}.obj").write_text("v 0 0 0\n")
    done = _run(SCRIPTS / "method_check" / "split.py", meshes, tmp_path / "w")
    assert done.returncode != 0 and "stratum 'box'" in done.stderr
    assert not (tmp_path / "w" / "split.json").exists()


def test_dense_config_keeps_its_default_and_takes_a_scale_policy(tmp_path):
    from gpnet.data.config import GenerateConfig

    script = SCRIPTS / "dense" / "generate_config.py"
    assert _run(script, tmp_path / "a.json").returncode == 0
    assert _run(script, tmp_path / "b.json", "--scale-policy", "none").returncode == 0
    a = GenerateConfig.from_json((tmp_path / "a.json").read_text())
    b = GenerateConfig.from_json((tmp_path / "b.json").read_text())
    assert a.object.scale_policy == GenerateConfig().object.scale_policy != "none"
    assert b.object.scale_policy == "none"
    assert a.replace(object=b.object) == b                        # nothing else differs
    assert (a.scenes_per_object, a.views_per_scene, a.sampling.n_pairs, a.sampling.pitches, a.engine) == (2, 16, 375, 4, "mujoco")


def test_dense_config_takes_the_friction_cone_sets_scenes_and_views(tmp_path):
    from gpnet.data.config import GenerateConfig

    script = SCRIPTS / "dense" / "generate_config.py"
    assert _run(script, tmp_path / "a.json").returncode == 0
    assert _run(script, tmp_path / "c.json", "--scenes", "1", "--views", "4").returncode == 0
    a = GenerateConfig.from_json((tmp_path / "a.json").read_text())
    c = GenerateConfig.from_json((tmp_path / "c.json").read_text())
    assert (c.scenes_per_object, c.views_per_scene) == (1, 4)
    assert a.replace(scenes_per_object=1, views_per_scene=4) == c     # nothing else differs


def test_dense_config_refuses_a_bad_value_in_one_line(tmp_path):
    done = _run(SCRIPTS / "dense" / "generate_config.py", tmp_path / "x.json", "--views", "0")
    assert done.returncode != 0 and "views_per_scene must be an integer >= 1" in done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / "x.json").exists()
