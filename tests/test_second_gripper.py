"""A gripper with another opening works end to end: every stage reads the opening (and the
body) from the gripper's folder, none assumes the default gripper's 85 mm.

The gripper is the second bundled one, ``robotiq_2f85_box``, with its fingers moved in to a
70 mm opening (a folder made here: ``gripper.json`` and its URDF, no code).  The object is a
box 50 x 78 x 78 mm: 50 mm fits both grippers, 78 mm only the default one.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
import trimesh

import gpnet
from gpnet.evaluate.config import AntipodalPlannerConfig, SimEvalConfig
from gpnet.evaluate.planners import AntipodalPlanner, Observation
from gpnet.grasp import Grasps
from gpnet.gripper import DEFAULT_GRIPPER, load_gripper
from gpnet.sampling import SamplingConfig
from gpnet.sim import Outcome

NARROW = 0.070
WIDE_SIDE = 0.078


@pytest.fixture(scope="module")
def narrow_gripper(tmp_path_factory):
    """``robotiq_2f85_box`` with a 70 mm opening: pads' inner faces at x = ±35 mm when open."""
    source = load_gripper("robotiq_2f85_box")
    folder = tmp_path_factory.mktemp("grippers") / "robotiq_70"
    folder.mkdir()
    urdf = source.urdf_path.read_text()
    for old, new in (('xyz="-0.0465 0 0"', 'xyz="-0.0390 0 0"'), ('xyz="0.0465 0 0"', 'xyz="0.0390 0 0"'),
                     ('upper="0.0425"', 'upper="0.0350"')):
        assert urdf.count(old) >= 1, old
        urdf = urdf.replace(old, new)
    (folder / source.urdf).write_text(urdf)
    spec = json.loads((source.urdf_path.parent / "gripper.json").read_text())
    (folder / "gripper.json").write_text(json.dumps({**spec, "name": "robotiq_70", "max_opening": NARROW}))
    assert load_gripper(folder).max_opening == NARROW
    return folder


@pytest.fixture(scope="module")
def dataset(narrow_gripper, tmp_path_factory):
    """A one-object dataset made with the narrow gripper (sampling and seed-protocol trials)."""
    from factory_configs import small_generate_config
    from gpnet.objects import ObjectConfig
    from gpnet.objects.normalise import NormalisationWarning

    root = tmp_path_factory.mktemp("second-gripper")
    mesh = trimesh.creation.box(extents=(0.05, WIDE_SIDE, WIDE_SIDE))
    mesh.export(root / "box.obj")
    config = small_generate_config(pairs=12, pitches=2, size=(32, 24), seed=2, gripper=str(narrow_gripper),
                                   object=ObjectConfig(scale_policy="none", decomposition="none"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NormalisationWarning)
        gpnet.generate(root / "ds", [root / "box.obj"], config)
    return root / "ds"


def _record(dataset):
    from gpnet.data.records import read_record

    return read_record(dataset / "objects" / "box.h5", with_images=False)


def _surface_points(dataset, n: int = 1500) -> np.ndarray:
    """The box's surface above the table, world frame (the dataset's scene)."""
    from gpnet.objects import load_prepared

    pose = _record(dataset).scene_poses[0]
    points = load_prepared(dataset / "prepared" / "box").mesh.sample(n, seed=0)
    world = points @ pose[:3, :3].T + pose[:3, 3]
    return world[world[:, 2] > 0.002]


def _wide_grasps(dataset) -> Grasps:
    """Top-down grasps across a 78 mm side of the box in the dataset's scene: only the
    default gripper opens wide enough."""
    pose = _record(dataset).scene_poses[0]
    rotation = pose[:3, :3]
    axis = max((1, 2), key=lambda k: 1.0 - abs(rotation[2, k]))          # the most horizontal wide side
    half = 0.5 * WIDE_SIDE * rotation[:, axis]
    centre = pose[:3, 3] + np.array([0.0, 0.0, 0.01])                    # 1 cm above the box's centre
    shifts = np.array([[0.0, 0.0, 0.0], [0.004, 0.0, 0.0], [0.0, 0.004, 0.0], [-0.004, -0.004, 0.0]])
    c1, c2 = centre - half + shifts, centre + half + shifts
    grasps = Grasps.from_contacts(c1, c2, np.full(len(shifts), np.pi / 2))
    assert np.allclose(grasps.rotations[:, 2, 2], 1.0)                    # approach straight down
    return grasps.replace(scores=np.linspace(1.0, 0.5, len(grasps)))


def test_the_factory_samples_and_simulates_with_the_gripper_of_its_config(dataset):
    record = _record(dataset)
    c = record.candidates
    assert record.config["gripper"].endswith("robotiq_70") and len(c["widths"]) > 0
    assert np.nanmax(c["widths"]) <= NARROW
    assert c["success"].any()                                            # the 50 mm side fits


def test_sampling_reads_the_opening_from_the_gripper(dataset, narrow_gripper):
    config = SamplingConfig(n_pairs=30, pitches=1)
    narrow = gpnet.sample(dataset / "prepared" / "box", None, config, seed=0, gripper=str(narrow_gripper))
    default = gpnet.sample(dataset / "prepared" / "box", None, config, seed=0)  # the same scene: 50 and 78 mm sides across
    assert len(narrow.grasps) and narrow.grasps.widths.max() <= NARROW
    assert default.grasps.widths.max() > NARROW                          # the 78 mm sides too


def test_simulation_runs_the_gripper_it_is_given(dataset, narrow_gripper):
    grasps = _wide_grasps(dataset)
    scene = {"box": _record(dataset).scene_poses[0]}
    narrow = gpnet.simulate({"box": grasps}, dataset / "prepared", protocol="seed", gripper=str(narrow_gripper),
                            scene_poses=scene).results["box"]
    wide = gpnet.simulate({"box": grasps}, dataset / "prepared", protocol="seed", scene_poses=scene).results["box"]
    assert set(narrow.outcome.tolist()) == {int(Outcome.COLLIDED_OBJECT)}  # its open pads are inside the box
    assert wide.success.any()


def test_inference_drops_grasps_wider_than_the_gripper(dataset, narrow_gripper, tiny_checkpoint):
    from gpnet.model.inference import PredictConfig

    points = _surface_points(dataset)
    loose = PredictConfig(antipodal_threshold=0.0, score_threshold=0.0, nms=False, collision_check=False,
                          max_occluded=1.0, friction_cone_deg=0.0, max_proposals=3000)
    narrow = gpnet.predict(points, checkpoint=tiny_checkpoint, config=loose.replace(gripper=str(narrow_gripper)))
    default = gpnet.predict(points, checkpoint=tiny_checkpoint, config=loose)
    assert len(narrow) and narrow.widths.max() < NARROW
    assert default.widths.max() >= NARROW and default.widths.max() < load_gripper(DEFAULT_GRIPPER).max_opening
    # the collision check builds the narrow gripper's body
    gpnet.predict(points, checkpoint=tiny_checkpoint, config=PredictConfig(gripper=str(narrow_gripper)))


def test_evaluation_plans_and_simulates_with_the_gripper(dataset, narrow_gripper):
    points = _surface_points(dataset)
    config = AntipodalPlannerConfig(n_grasps=40, pitches_per_pair=2)
    for check in (False, True):                  # the opening bounds the pairs, not only the collision check
        planner = AntipodalPlanner(config.replace(collision_check=check), seed=0, gripper=str(narrow_gripper))
        planned, _ = planner.plan(Observation("box", points))
        assert len(planned) and planned.widths.max() <= NARROW
    unchecked, _ = AntipodalPlanner(config.replace(collision_check=False), seed=0).plan(Observation("box", points))
    assert unchecked.widths.max() > NARROW
    # seed-protocol evaluation on the dataset: its own gripper by default, another when asked
    sim = SimEvalConfig(protocol="seed")
    own = gpnet.evaluate({"box": _wide_grasps(dataset)}, data=dataset, rule=False, sim=sim).sim
    other = gpnet.evaluate({"box": _wide_grasps(dataset)}, data=dataset, rule=False, sim=sim,
                           gripper=DEFAULT_GRIPPER).sim
    assert set(own.objects[0].statuses.tolist()) == {int(Outcome.COLLIDED_OBJECT)}
    assert (other.objects[0].statuses == int(Outcome.SUCCESS)).any()
