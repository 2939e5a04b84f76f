"""Simulation-based success@k % through the Simulator protocol (fake simulators)."""

from __future__ import annotations

import numpy as np
import pytest

from gpnet.errors import ConfigError, GpnetError, InputError
from gpnet.evaluate.config import SimEvalConfig
from gpnet.evaluate.simulation import (
    GpnetProtocolSimulator,
    evaluate_sim,
    find_mesh,
    list_mesh_ids,
)
from gpnet.grasp import Grasps
from gpnet.sim import TrialResults, engines, protocol_spec

GPNET_STATUS_NAMES = protocol_spec("gpnet").names

KS = (10, 30, 50, 100)


def scored(n: int, offset: float = 0.0) -> Grasps:
    """``n`` grasps whose x-centre encodes their index; scores deliberately not in file order."""
    order = np.random.default_rng(n).permutation(n)
    centres = np.zeros((n, 3))
    centres[:, 0] = order.astype(float)
    return Grasps(centres, np.repeat(np.eye(3)[None], n, axis=0), scores=1.0 - order / max(n, 1) + offset)


class StatusBySlot:
    """Fake simulator: status = table[int(centre x)]; records what it was asked."""

    status_names = GPNET_STATUS_NAMES
    success_code = 0

    def __init__(self, table):
        self.table = np.asarray(table)
        self.calls = []

    def simulate(self, object_id, grasps):
        self.calls.append((object_id, len(grasps)))
        return self.table[grasps.centres[:, 0].astype(int)]


def test_success_at_k_on_ranked_predictions():
    # rank r (best first) has x = r; ranks 0, 1, 4 succeed
    table = np.array([0, 0, 1, 3, 0, 5, 5, 2, 1, 6])
    sim = StatusBySlot(table)
    result = evaluate_sim({"a": scored(10)}, ["a"], sim)
    # top 1, 3, 5, 10 -> 1/1, 2/3, 3/5, 3/10
    np.testing.assert_allclose(result.mean_success(), [100.0, 200 / 3, 60.0, 30.0])
    assert sim.calls == [("a", 10)]
    counts = result.outcome_counts()
    assert counts["success"] == 3 and counts["fallen"] == 2 and counts["timeout"] == 1 and sum(counts.values()) == 10
    scores, success = result.scored_outcomes()
    assert scores.shape == (10,) and np.all(np.diff(scores) <= 0) and success.sum() == 3


def test_only_the_deepest_top_k_is_simulated():
    sim = StatusBySlot(np.zeros(10, int))
    result = evaluate_sim({"a": scored(10)}, ["a"], sim, SimEvalConfig(top_k_percent=(10, 30)))
    assert sim.calls == [("a", 3)]
    np.testing.assert_allclose(result.mean_success(), [100.0, 100.0])
    assert result.objects[0].n_ranked == 10


def test_max_grasps_cut_and_missing_objects():
    table = np.array([0, 1, 0, 1, 0, 1, 0, 1, 0, 1])
    sim = StatusBySlot(table)
    cfg = SimEvalConfig(max_grasps_per_object=4)
    result = evaluate_sim({"a": scored(10)}, ["a", "b"], sim, cfg)
    assert sim.calls == [("a", 4)]      # "b" has no predictions: never simulated
    assert result.missing_predictions == ["b"]
    per = {r["object_id"]: r for r in result.per_object()}
    # gpnet-sim top-k sets of 4: int(0.4) -> 1, round(1.2) = 1, round(2.0) = 2, 4
    np.testing.assert_allclose(per["a"]["success"], [100.0, 100.0, 50.0, 50.0])
    assert per["b"]["success"] == [0.0] * 4
    np.testing.assert_allclose(result.mean_success(), [50.0, 50.0, 25.0, 25.0])
    # the ceil rule: ceil(1.2) = 2 at 30 %
    ceil = evaluate_sim({"a": scored(10)}, ["a"], sim, cfg.replace(top_k_rule="ceil"))
    np.testing.assert_allclose(ceil.mean_success(), [100.0, 50.0, 50.0, 50.0])


def test_unknown_objects_and_bad_simulator_output():
    sim = StatusBySlot(np.zeros(10, int))
    with pytest.raises(InputError, match="unknown to the objects: x"):
        evaluate_sim({"x": scored(3)}, ["a"], sim)

    class Short(StatusBySlot):
        def simulate(self, object_id, grasps):
            return np.zeros(len(grasps) - 1, int)

    with pytest.raises(GpnetError, match="returned 2 statuses for 3 grasps"):
        evaluate_sim({"a": scored(3)}, ["a"], Short(np.zeros(3, int)))


class Prepared:
    """Stands in for a prepared object (the fake engines never open it)."""

    def __init__(self, object_id: str):
        self.object_id = object_id


def fake_gpnet_results(n: int, code: int) -> TrialResults:
    return TrialResults.unmeasured(np.full(n, code), np.zeros(n), np.full(n, np.nan), protocol="gpnet")


def test_gpnet_protocol_adapter_finds_meshes_and_passes_grasps(tmp_path, monkeypatch):
    (tmp_path / "obj1.obj").write_text("v 0 0 0\n")
    (tmp_path / "obj2.stl").write_bytes(b"solid\n")
    (tmp_path / "notes.md").write_text("x")
    assert list_mesh_ids(tmp_path) == ["obj1", "obj2"]
    assert find_mesh(tmp_path, "obj2").name == "obj2.stl"
    seen = {}

    def fake(mesh_path, grasps, config=None, progress=None, gpnet_object=None):
        seen["mesh"], seen["n"], seen["config"] = mesh_path, len(grasps), type(config).__name__
        return fake_gpnet_results(len(grasps), 5)

    # the simulator reaches the physics through the engine registry, nothing else
    monkeypatch.setitem(engines.ENGINE_FUNCTIONS, ("pybullet", "gpnet"), fake)
    sim = GpnetProtocolSimulator(tmp_path)
    assert sim.status_names == GPNET_STATUS_NAMES and sim.success_code == 0
    result = evaluate_sim({"obj1": scored(4)}, ["obj1"], sim)
    assert seen == {"mesh": tmp_path / "obj1.obj", "n": 4, "config": "GpnetProtocolConfig"}
    assert result.outcome_counts()["fallen"] == 4
    with pytest.raises(InputError, match="no mesh for object 'nope'"):
        sim.simulate("nope", scored(1))
    with pytest.raises(InputError, match="not a folder"):
        list_mesh_ids(tmp_path / "absent")


def test_an_engine_returning_the_wrong_rows_is_an_error(tmp_path, monkeypatch):
    (tmp_path / "obj1.obj").write_text("v 0 0 0\n")
    monkeypatch.setitem(engines.ENGINE_FUNCTIONS, ("pybullet", "gpnet"),
                        lambda mesh, grasps, config, **kw: fake_gpnet_results(len(grasps) - 1, 0))
    with pytest.raises(GpnetError, match="returned 2 gpnet-protocol results for 3"):
        GpnetProtocolSimulator(tmp_path).simulate("obj1", scored(3))


def test_bad_sim_config():
    with pytest.raises(ConfigError, match="unknown protocol 'mujoco'"):
        SimEvalConfig(protocol="mujoco")
    with pytest.raises(ConfigError, match="unknown engine 'bullet'.*pybullet, mujoco"):
        SimEvalConfig(engine="bullet")
    with pytest.raises(ConfigError, match="does not run the gpnet protocol"):
        SimEvalConfig(engine="mujoco", protocol="gpnet")
    assert SimEvalConfig(engine="mujoco", protocol="seed").engine == "mujoco"
    with pytest.raises(ConfigError, match="top_k_rule"):
        SimEvalConfig(top_k_rule="floor")
    with pytest.raises(ConfigError, match="max_grasps_per_object"):
        SimEvalConfig(max_grasps_per_object=-1)


def test_seed_protocol_adapter_passes_prepared_object_pose_and_gripper(monkeypatch):
    from gpnet.evaluate.simulation import SeedProtocolSimulator

    seen = {}

    def fake(prepared, pose, grasps, gripper, config, seed):
        seen.update(prepared=prepared.object_id, pose=pose.tolist(), n=len(grasps), gripper=gripper.name, seed=seed,
                    contacts=bool(np.isnan(grasps.contacts).all()))
        n = len(grasps)
        return TrialResults(np.array([0, 6, 0][:n]), np.full((n, 2, 3), np.nan), np.zeros(n), np.zeros(n),
                            np.zeros(n), protocol="seed")

    monkeypatch.setitem(engines.ENGINE_FUNCTIONS, ("pybullet", "seed"), fake)
    pose = np.eye(4)
    sim = SeedProtocolSimulator(lambda oid: (Prepared(f"prepared:{oid}"), pose), seed=7)
    assert sim.status_names[6] == "dropped"
    result = evaluate_sim({"a": scored(3)}, ["a"], sim)
    assert seen == {"prepared": "prepared:a", "pose": pose.tolist(), "n": 3, "gripper": "gpnet_box", "seed": 7,
                    "contacts": True}
    assert result.outcome_counts()["dropped"] == 1
    # gpnet-sim top-k sets of 3: 1, 1, 2, 3
    np.testing.assert_allclose(result.mean_success(), [100.0, 100.0, 50.0, 200 / 3])


def test_the_same_simulator_runs_another_engine(monkeypatch):
    """``engine`` picks the registry entry: a fake mujoco seed engine is called instead of pybullet's."""
    from gpnet.evaluate.simulation import ProtocolSimulator
    from gpnet.sim import SimTarget

    calls = []

    def fake(name):
        def run(prepared, pose, grasps, gripper, config, seed):
            calls.append(name)
            n = len(grasps)
            return TrialResults(np.zeros(n), np.full((n, 2, 3), np.nan), np.zeros(n), np.zeros(n), np.zeros(n))
        return run

    monkeypatch.setitem(engines.ENGINE_FUNCTIONS, ("pybullet", "seed"), fake("pybullet"))
    monkeypatch.setitem(engines.ENGINE_FUNCTIONS, ("mujoco", "seed"), fake("mujoco"))
    target = SimTarget.scene(Prepared("p"), np.eye(4))
    ProtocolSimulator(lambda oid: target, "seed", "mujoco").simulate("a", scored(2))
    ProtocolSimulator(lambda oid: target, "seed").simulate("a", scored(2))
    assert calls == ["mujoco", "pybullet"]
    with pytest.raises(ConfigError, match="unknown engine 'odes'"):
        ProtocolSimulator(lambda oid: target, "seed", "odes")


def test_seed_adapter_judges_the_lift_not_the_predicted_contacts(tmp_path):
    """The contact-mismatch case of the seed protocol (fingers close on a 50 mm box, the
    grasp claims 70 mm) fails as an annotation check but is a successful grasp for a planner."""
    from sim_objects import make_box_object, standing_pose

    from gpnet.evaluate.simulation import SeedProtocolSimulator, without_contacts
    from gpnet.sim import Outcome

    box = make_box_object(tmp_path)
    pose = standing_pose(box)
    claims_70mm = Grasps.from_contacts(np.array([[-0.035, 0.0, 0.05]]), np.array([[0.035, 0.0, 0.05]]),
                                       np.array([np.pi / 2]))
    stripped = without_contacts(claims_70mm)
    assert np.isnan(stripped.contacts).all() and np.isnan(stripped.widths).all()
    np.testing.assert_array_equal(stripped.centres, claims_70mm.centres)
    np.testing.assert_array_equal(stripped.rotations, claims_70mm.rotations)
    planner_view = SeedProtocolSimulator(lambda oid: (box, pose))
    annotation_view = SeedProtocolSimulator(lambda oid: (box, pose), check_contacts=True)
    assert planner_view.simulate("box", claims_70mm).tolist() == [int(Outcome.SUCCESS)]
    assert annotation_view.simulate("box", claims_70mm).tolist() == [int(Outcome.CONTACT_MISMATCH)]
