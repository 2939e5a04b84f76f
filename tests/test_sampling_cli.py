"""``gpnet sample``: candidates with their Ferrari–Canny ε, written atomically with a config sidecar."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from gpnet.cli.main import main
from gpnet.grasp import read_acronym_h5
from gpnet.quality import ferrari_canny


@pytest.fixture(scope="module")
def object_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ring")
    mesh = trimesh.creation.annulus(0.02, 0.04, 0.05)
    mesh.apply_translation([0.01, 0, 0.005])  # its lowest point 2 cm below the support plane
    mesh.export(folder / "mesh.obj")
    return folder


def test_sample_writes_candidates_with_epsilon(object_dir, tmp_path):
    out = tmp_path / "grasps.h5"
    assert main(["sample", str(object_dir), "--pairs", "40", "--pitches", "3", "--out", str(out),
                 "--seed", "3", "--friction", "0.4"]) == 0
    object_id, grasps, qualities = read_acronym_h5(out)
    assert object_id == object_dir.name and len(grasps) == 120
    eps = qualities["epsilon"]
    assert eps.shape == (120,) and np.all(eps.reshape(40, 3) == eps.reshape(40, 3)[:, :1])
    assert np.mean(eps > 0) > 0.5
    mesh = trimesh.load(object_dir / "mesh.obj", force="mesh")
    mesh.apply_translation([0, 0, 0.02])  # resting on z = 0
    _, distance, _ = trimesh.proximity.closest_point(mesh, grasps.contacts.reshape(-1, 3))
    assert distance.max() < 1e-5
    expected = ferrari_canny(grasps.contacts, grasps.normals, 0.4, mesh.center_mass)
    np.testing.assert_allclose(eps, expected, rtol=1e-9, atol=1e-12)
    sidecar = json.loads((tmp_path / "grasps.h5.config.json").read_text())
    assert sidecar["sampling"]["n_pairs"] == 40 and sidecar["friction"] == 0.4 and sidecar["seed"] == 3
    np.testing.assert_allclose(np.array(sidecar["object_pose"])[:3, 3], [0, 0, 0.02], atol=1e-12)
    # same seed, same file contents
    again = tmp_path / "again.h5"
    assert main(["sample", str(object_dir), "--pairs", "40", "--pitches", "3", "--out", str(again),
                 "--seed", "3", "--friction", "0.4"]) == 0
    np.testing.assert_array_equal(read_acronym_h5(again)[1].contacts, grasps.contacts)


def test_sample_errors_are_one_line(object_dir, tmp_path, capsys):
    assert main(["sample", str(tmp_path / "missing"), "--out", str(tmp_path / "x.h5")]) == 1
    assert main(["sample", str(tmp_path), "--out", str(tmp_path / "x.h5")]) == 1  # no mesh.obj
    assert main(["sample", str(object_dir), "--out", str(tmp_path / "x.csv")]) == 1
    assert main(["sample", str(object_dir), "--pitches", "0", "--out", str(tmp_path / "x.h5")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 4 and all(line.startswith("error: ") for line in err)
    assert not (tmp_path / "x.h5").exists()


def test_sample_uses_the_union_of_convex_groups(tmp_path):
    folder = tmp_path / "split"
    folder.mkdir()
    lines, base = [], 0
    for k, x in enumerate((-0.025, 0.025)):  # a box cut in two at x = 0, standing on z = 0
        part = trimesh.creation.box([0.05, 0.04, 0.06])
        part.apply_translation([x, 0, 0.03])
        lines.append(f"o part_{k}")
        lines += [f"v {a:.9f} {b:.9f} {c:.9f}" for a, b, c in part.vertices]
        lines += [f"f {i + 1 + base} {j + 1 + base} {m + 1 + base}" for i, j, m in part.faces]
        base += len(part.vertices)
    (folder / "mesh.obj").write_text("\n".join(lines) + "\n")
    out = tmp_path / "split.h5"
    assert main(["sample", str(folder), "--pairs", "60", "--pitches", "1", "--out", str(out)]) == 0
    sidecar = json.loads((tmp_path / "split.h5.config.json").read_text())
    assert sidecar["solid"] == "union of 2 convex parts"
    _, grasps, _ = read_acronym_h5(out)
    contacts = grasps.contacts.reshape(-1, 3)
    normals = grasps.normals.reshape(-1, 3)
    assert not np.any((np.abs(contacts[:, 0]) < 1e-6) & (np.abs(normals[:, 0]) > 0.5))  # never on the cut
    assert main(["sample", str(folder), "--pairs", "5", "--out", str(out), "--solid", "mesh"]) == 0
    assert main(["sample", str(folder), "--pairs", "5", "--out", str(out), "--solid", "cubes"]) == 1
