"""A scene is one thing: the object's pose travels with the grasps from ``gpnet sample`` (and
from a dataset) to ``gpnet simulate --protocol seed``, which puts the object exactly there."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from gpnet.cli.main import main
from gpnet.grasp import read_grasp_sets, read_scene_poses, write_grasp_sets
from gpnet.render.run import table_scene_pose
from gpnet.sim import Outcome, SimTarget, simulate
from factory_configs import small_generate_config


@pytest.fixture(scope="module")
def bottle(prepared_bundled):
    """A prepared bundled bottle (seed 7: graspable by the box gripper)."""
    return prepared_bundled("bottle-s7-000")


def outcome_column(path) -> list[int]:
    with open(path, newline="") as f:
        return [int(row["outcome"]) for row in csv.DictReader(f)]


def test_sample_then_simulate_uses_the_sampled_scene(bottle, tmp_path):
    grasps_file, table = tmp_path / "s.h5", tmp_path / "t.csv"
    assert main(["sample", str(bottle.root), "--pairs", "15", "--pitches", "2", "--seed", "3",
                 "--out", str(grasps_file)]) == 0
    pose = read_scene_poses(grasps_file)[bottle.object_id]
    np.testing.assert_allclose(pose, table_scene_pose(bottle, 3))  # the seeded stable pose
    assert main(["simulate", str(grasps_file), "--objects", str(bottle.root.parent), "--protocol", "seed",
                 "--scene-seed", "3", "--out", str(table)]) == 0
    grasps = read_grasp_sets(grasps_file)[bottle.object_id]
    direct = simulate(SimTarget.scene(bottle, pose), grasps, "seed", seed=3)
    assert outcome_column(table) == direct.outcome.tolist() and len(direct) == 30
    # the candidates were sampled at that pose: few reach the table (measured: 3 of 30, and 8
    # successes; the object-frame reading of world grasps put 51 of 60 into the table)
    assert int((direct.outcome == Outcome.COLLIDED_GROUND).sum()) == 3 and int(direct.success.sum()) == 8
    # the old reading (object frame, dropped anew) puts the same world grasps elsewhere
    assert main(["simulate", str(grasps_file), "--objects", str(bottle.root.parent), "--protocol", "seed",
                 "--scene-seed", "3", "--pose", "stable", "--out", str(tmp_path / "stable.csv")]) == 0
    assert outcome_column(tmp_path / "stable.csv") != direct.outcome.tolist()


def test_dataset_candidates_simulate_to_the_factorys_outcomes(bottle, bundled_sources, tmp_path):
    """The factory's own trials of a scene's candidates, replayed by ``gpnet simulate`` from a
    grasp file that carries the scene pose (and the factory's trial seed)."""
    from gpnet.data.factory import generate_dataset
    from gpnet.data.pipeline import STAGES, object_seed
    from gpnet.data.records import read_record
    from gpnet.grasp import Grasps

    config = small_generate_config(pairs=10, pitches=2, size=(32, 24), seed=5)
    source = bundled_sources(7) / "bottle-s7-000.obj"
    generate_dataset([source], tmp_path / "ds", config)
    record = read_record(tmp_path / "ds" / "objects" / "bottle-s7-000.h5", with_images=False)
    c = record.candidates
    grasps = Grasps.from_centre_quaternion(c["centres"], c["quaternions"], widths=c["widths"],
                                           contacts=c["contacts"], normals=c["normals"])
    assert len(grasps) > 0 and c["success"].any()
    # the factory's trial seed of scene 0 (gpnet.data.pipeline: the physics stage's generator)
    trial_seed = int(np.random.default_rng(object_seed(config.seed, "bottle-s7-000").spawn(len(STAGES))[4])
                     .integers(2**31 - 1))
    grasps_file = tmp_path / "d.h5"
    from gpnet.grasp.formats import write_acronym_h5

    write_acronym_h5(grasps_file, grasps, object_id="bottle-s7-000", scene_pose=record.scene_poses[0])
    table = tmp_path / "t.csv"
    assert main(["simulate", str(grasps_file), "--objects", str(tmp_path / "ds" / "prepared"), "--protocol", "seed",
                 "--scene-seed", str(trial_seed), "--out", str(table)]) == 0
    assert outcome_column(table) == c["outcome"].tolist()


def test_as_is_pose_stands_the_object_as_its_mesh_stood(bottle, tmp_path):
    """``--pose as-is``: the source mesh's own frame is the world (e.g. predictions on a view
    of the mesh as given): a grasp written in it is simulated there."""
    to_object = np.asarray(bottle.metadata["source_to_object"], dtype=np.float64)
    as_is = np.linalg.inv(to_object)
    grasps_file = tmp_path / "g.h5"
    sampled = tmp_path / "s.h5"
    assert main(["sample", str(bottle.root), "--pairs", "6", "--pitches", "1", "--seed", "1",
                 "--out", str(sampled)]) == 0
    world = read_grasp_sets(sampled)[bottle.object_id]
    # the same grasps, moved from the sampled scene into the mesh's own frame
    in_mesh_frame = world.transformed(as_is @ np.linalg.inv(read_scene_poses(sampled)[bottle.object_id]))
    write_grasp_sets(grasps_file, {bottle.object_id: in_mesh_frame})
    assert main(["simulate", str(grasps_file), "--objects", str(bottle.root.parent), "--protocol", "seed",
                 "--pose", "as-is", "--out", str(tmp_path / "t.csv")]) == 0
    direct = simulate(SimTarget.scene(bottle, as_is), in_mesh_frame, "seed", seed=0)
    assert outcome_column(tmp_path / "t.csv") == direct.outcome.tolist()
    assert main(["simulate", str(grasps_file), "--objects", str(bottle.root.parent), "--protocol", "seed",
                 "--pose", "sideways"]) == 1
