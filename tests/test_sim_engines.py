"""One simulation interface: the unified TrialResults, the protocol and engine registries,
``gpnet.sim.simulate``, the shared parallel runner, and every caller going through them."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import trimesh  # noqa: E402  (core dependencies, pybullet too: a broken install must fail, not skip)

from gpnet.cli.main import main  # noqa: E402
from gpnet.errors import ConfigError, GpnetError, InputError  # noqa: E402
from gpnet.grasp import Grasps, write_gpnet_text, write_grasp_sets  # noqa: E402
from gpnet.gripper import load_gripper  # noqa: E402
from gpnet.sim import (  # noqa: E402
    ENGINES,
    PROTOCOLS,
    GpnetProtocolConfig,
    GpnetStatus,
    Outcome,
    SeedTrialConfig,
    SimTarget,
    TrialBatch,
    TrialResults,
    engine_function,
    engines,
    protocol_spec,
    run_batches,
    simulate,
    simulate_gpnet,
    simulate_seed,
)
from gpnet.sim.runner import work_units  # noqa: E402
from sim_objects import make_box_object, side_grasps, standing_pose  # noqa: E402


# ----------------------------------------------------------------- helpers
def top_grasps(x_offsets, height=0.05, half_width=0.025) -> Grasps:
    """Grasps from above closing along world X on a box centred on the z axis."""
    x = np.asarray(x_offsets, dtype=np.float64)
    c1 = np.stack([x - half_width, np.zeros_like(x), np.full_like(x, height)], axis=1)
    c2 = np.stack([x + half_width, np.zeros_like(x), np.full_like(x, height)], axis=1)
    return Grasps.from_contacts(c1, c2, np.full(len(x), np.pi / 2))


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    return make_box_object(tmp_path_factory.mktemp("box"))


def results(codes, protocol="seed") -> TrialResults:
    n = len(codes)
    return TrialResults(outcome=codes, contacts=np.full((n, 2, 3), np.nan), opening=np.zeros(n),
                        slip=np.full(n, np.nan), steps=np.arange(n), protocol=protocol)


class Recorder:
    """A fake engine of either signature: records its calls, returns its protocol's success."""

    def __init__(self, protocol: str, code: int = 0):
        self.protocol, self.code, self.calls = protocol, code, []

    def __call__(self, *args, **kwargs):
        grasps = args[2] if self.protocol == "seed" else args[1]
        self.calls.append((args, kwargs))
        return results(np.full(len(grasps), self.code), self.protocol)


# ----------------------------------------------------------------- one result type
def test_trial_results_names_and_success_come_from_the_protocol():
    seed = results([0, 5, 6])
    gpnet = results([0, 5, 6], "gpnet")
    assert seed.names == {int(o): o.label for o in Outcome} and seed.success_code == int(Outcome.SUCCESS)
    assert gpnet.names == {int(s): s.label for s in GpnetStatus} and gpnet.success_code == int(GpnetStatus.SUCCESS)
    assert seed.labels == ["success", "slipped", "dropped"]
    assert gpnet.labels == ["success", "fallen", "timeout"]
    assert list(gpnet.counts()) == [s.label for s in GpnetStatus] and gpnet.counts()["fallen"] == 1
    assert gpnet.success.tolist() == [True, False, False]
    assert gpnet[1:].protocol == "gpnet" and gpnet[2].labels == ["timeout"]
    assert TrialResults.empty("gpnet").protocol == "gpnet" and len(TrialResults.empty()) == 0
    assert set(gpnet.to_dict()) == {"outcome", "contacts", "opening", "slip", "steps"}


def test_trial_results_concatenate_and_bad_input():
    a, b = results([0, 1], "gpnet"), results([5], "gpnet")
    both = TrialResults.concatenate([a, b])
    assert both.protocol == "gpnet" and both.outcome.tolist() == [0, 1, 5] and both.steps.tolist() == [0, 1, 0]
    assert TrialResults.concatenate([], protocol="gpnet").protocol == "gpnet"
    with pytest.raises(InputError, match="several protocols"):
        TrialResults.concatenate([a, results([0])])
    with pytest.raises(InputError, match="opening: expected shape"):
        TrialResults(outcome=[0], contacts=np.zeros((1, 2, 3)), opening=[0.0, 1.0], slip=[0.0], steps=[0])
    with pytest.raises(InputError, match="contacts: expected shape"):
        TrialResults(outcome=[0], contacts=np.zeros((1, 3)), opening=[0.0], slip=[0.0], steps=[0], protocol="gpnet")
    with pytest.raises(InputError, match="the gpnet protocol's"):
        results([7], "gpnet")     # UNSTABLE is a seed code, not a GPNet status
    with pytest.raises(ConfigError, match="unknown protocol 'magic'"):
        results([0], "magic")


# ----------------------------------------------------------------- registries
def test_registries_name_the_choices():
    assert ENGINES == ("pybullet", "mujoco") and PROTOCOLS == ("seed", "gpnet")
    assert protocol_spec("seed").config_type is SeedTrialConfig
    assert protocol_spec("gpnet").config_type is GpnetProtocolConfig and protocol_spec("gpnet").accepts_mesh
    assert engine_function("pybullet", "seed") is simulate_seed
    assert engine_function("pybullet", "gpnet") is simulate_gpnet
    for args, message in [(("odes", "seed"), "unknown engine 'odes' (use pybullet, mujoco)"),
                          (("pybullet", "magic"), "unknown protocol 'magic' (use seed, gpnet)"),
                          (("mujoco", "gpnet"), "the mujoco engine does not run the gpnet protocol (it runs: seed; "
                                                "the gpnet protocol runs on: pybullet)")]:
        with pytest.raises(ConfigError) as info:
            engine_function(*args)
        assert str(info.value) == message and "\n" not in str(info.value)


def test_an_engine_that_cannot_be_imported_is_a_one_line_config_error(monkeypatch):
    monkeypatch.setitem(engines.ENGINE_FUNCTIONS, ("mujoco", "seed"), "gpnet.sim.no_such_engine:simulate")
    with pytest.raises(ConfigError, match=r"^engine 'mujoco' is not available for the seed protocol "
                                          r"\(ModuleNotFoundError: No module named 'gpnet.sim.no_such_engine'\)$"):
        engine_function("mujoco", "seed")
    monkeypatch.setitem(engines.ENGINE_FUNCTIONS, ("mujoco", "seed"), "gpnet.sim.outcomes:no_such_function")
    with pytest.raises(ConfigError, match="gpnet.sim.outcomes has no no_such_function"):
        engine_function("mujoco", "seed")


def test_importing_gpnet_sim_does_not_import_mujoco():
    code = ("import sys, gpnet.sim, gpnet.cli.main; "
            "print(sorted(m for m in sys.modules if m == 'mujoco' or m.startswith('gpnet.sim.mujoco')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


# ----------------------------------------------------------------- simulate()
def test_simulate_is_the_protocol_functions_bit_for_bit(box, cube_obj):
    pose = standing_pose(box)
    grasps = top_grasps([0.0, 0.004, 0.3])
    ours = simulate(SimTarget.scene(box, pose), grasps, "seed", seed=5, gripper="gpnet_box")
    direct = simulate_seed(box, pose, grasps, load_gripper("gpnet_box"), seed=5)
    for name in TrialResults.field_names():
        np.testing.assert_array_equal(getattr(ours, name), getattr(direct, name))
    assert ours.protocol == "seed" and ours.labels[2] == "untouched"
    on_cube = side_grasps([[0, 0, 0.03], [0, 0, 0.0]])
    ours = simulate(SimTarget.from_mesh(cube_obj), on_cube, "gpnet")
    direct = simulate_gpnet(cube_obj, on_cube)
    assert ours.protocol == "gpnet" and ours.labels == ["success", "collide_ground"]
    for name in ("outcome", "steps", "opening"):
        np.testing.assert_array_equal(getattr(ours, name), getattr(direct, name))
    assert np.isnan(ours.contacts).all() and np.isnan(ours.slip).all()


def test_simulate_rejects_bad_input(box, cube_obj):
    grasps = top_grasps([0.0])
    with pytest.raises(InputError, match="seed protocol needs a prepared object at a scene pose"):
        simulate(SimTarget.from_mesh(cube_obj), grasps, "seed")
    with pytest.raises(ConfigError, match="the gpnet protocol takes a GpnetProtocolConfig, got SeedTrialConfig"):
        simulate(SimTarget.from_mesh(cube_obj), grasps, "gpnet", config=SeedTrialConfig())
    with pytest.raises(InputError, match="target must be a SimTarget"):
        simulate(cube_obj, grasps, "gpnet")
    with pytest.raises(InputError, match="grasps must be"):
        simulate(SimTarget.from_mesh(cube_obj), np.zeros((1, 7)), "gpnet")
    with pytest.raises(ConfigError, match="does not run the gpnet protocol"):
        simulate(SimTarget.from_mesh(cube_obj), grasps, "gpnet", engine="mujoco")
    with pytest.raises(InputError, match="not both or neither"):
        SimTarget()
    with pytest.raises(InputError, match="finite"):
        SimTarget.scene(box, np.eye(3))
    with pytest.raises(InputError, match="used as it is"):
        SimTarget(mesh=cube_obj, pose=np.eye(4))


def test_targets_reach_the_engines_as_their_signatures_say(box, monkeypatch, tmp_path):
    seed_engine, gpnet_engine = Recorder("seed"), Recorder("gpnet")
    monkeypatch.setitem(engines.ENGINE_FUNCTIONS, ("pybullet", "seed"), seed_engine)
    monkeypatch.setitem(engines.ENGINE_FUNCTIONS, ("pybullet", "gpnet"), gpnet_engine)
    pose = standing_pose(box, x=0.1)
    grasps = top_grasps([0.0, 0.01], height=0.0)
    # object-frame grasps move with the pose; a gripper name is loaded
    simulate(SimTarget(prepared=box, pose=pose, grasps_frame="object"), grasps, "seed", gripper="gpnet_box", seed=4)
    (prepared, got_pose, got, gripper, config, seed), _ = seed_engine.calls[0]
    assert prepared is box and gripper.name == "gpnet_box" and seed == 4 and isinstance(config, SeedTrialConfig)
    np.testing.assert_allclose(got_pose, pose)
    np.testing.assert_allclose(got.centres, grasps.centres + pose[:3, 3])
    # a prepared folder at its first seeded stable pose, read where the trials run
    from gpnet.sim import find_stable_poses

    simulate(SimTarget.at_stable_pose(str(box.root), stable_seed=2), grasps, "seed")
    (prepared, got_pose, got, *_), _ = seed_engine.calls[1]
    assert prepared.object_id == box.object_id
    np.testing.assert_array_equal(got_pose, find_stable_poses(box, 1, seed=2)[0])
    np.testing.assert_allclose(got.centres, grasps.transformed(got_pose).centres)
    # the GPNet protocol on a prepared object: its posed collision parts, as an OBJ used as it is
    seen = {}

    def gpnet_fake(mesh_path, grasps, config, progress=None, gpnet_object=None):
        mesh = trimesh.load(mesh_path, force="mesh")
        seen.update(name=mesh_path.name, bounds=mesh.bounds.tolist(), n=len(grasps))
        return results(np.zeros(len(grasps)), "gpnet")

    monkeypatch.setitem(engines.ENGINE_FUNCTIONS, ("pybullet", "gpnet"), gpnet_fake)
    out = simulate(SimTarget.scene(box, pose), grasps, "gpnet")
    assert out.protocol == "gpnet" and seen["name"] == "box.obj" and seen["n"] == 2
    np.testing.assert_allclose(seen["bounds"], [[0.075, -0.025, 0.0], [0.125, 0.025, 0.08]], atol=1e-6)
    # an engine must answer with one row per grasp of its protocol
    monkeypatch.setitem(engines.ENGINE_FUNCTIONS, ("pybullet", "seed"), lambda *a: results([0]))
    with pytest.raises(GpnetError, match="engine 'pybullet' returned 1 seed-protocol results for 2"):
        simulate(SimTarget.scene(box, pose), grasps, "seed")


# ----------------------------------------------------------------- the parallel runner
def test_work_units_follow_each_protocols_replay_unit(cube_obj):
    batches = {"a": TrialBatch(SimTarget.from_mesh(cube_obj), side_grasps(np.zeros((5, 3)))),
               "b": TrialBatch(SimTarget.from_mesh(cube_obj), side_grasps(np.zeros((0, 3))))}
    config = GpnetProtocolConfig(trials_per_world=2)
    assert work_units(batches, "gpnet", config) == [("a", 0, 2), ("a", 2, 4), ("a", 4, 5)]
    assert work_units(batches, "seed", SeedTrialConfig()) == [("a", 0, 5)]


def test_runner_results_do_not_depend_on_the_worker_count(box, cube_obj, tmp_path):
    other = make_box_object(tmp_path, extents=(0.04, 0.06, 0.07), name="other")
    seed_batches = {
        ("box", 0): TrialBatch(SimTarget.scene(box, standing_pose(box)), top_grasps([0.0, 0.004])),
        ("other", 0): TrialBatch(SimTarget.scene(other, standing_pose(other)), top_grasps([0.0, 0.3], 0.04, 0.02)),
    }
    gpnet_batches = {"cube": TrialBatch(SimTarget.from_mesh(cube_obj),
                                        side_grasps([[0, 0, 0.03], [0, 0, 0.0], [0.004, 0, 0.04], [0.5, 0, 0.1],
                                                     [0, 0.003, 0.035]]))}
    config = GpnetProtocolConfig(trials_per_world=2)
    for protocol, batches, cfg in (("seed", seed_batches, None), ("gpnet", gpnet_batches, config)):
        advanced = []
        one = run_batches(batches, protocol, config=cfg, seed=3, jobs=1)
        two = run_batches(batches, protocol, config=cfg, seed=3, jobs=2, advance=advanced.append)
        assert list(one) == list(two) == list(batches) and sum(advanced) == sum(len(b.grasps) for b in batches.values())
        for key in batches:
            assert one[key].protocol == two[key].protocol == protocol
            for name in TrialResults.field_names():
                np.testing.assert_array_equal(getattr(one[key], name), getattr(two[key], name), err_msg=f"{key} {name}")
    assert one["cube"].labels[:2] == ["success", "collide_ground"]
    with pytest.raises(InputError, match="jobs must be an integer >= 1"):
        run_batches(gpnet_batches, "gpnet", jobs=0)
    with pytest.raises(ConfigError, match="unknown engine"):
        run_batches(gpnet_batches, "gpnet", engine="bullet", jobs=2)


# ----------------------------------------------------------------- every caller goes through the interface
def test_gpnet_simulate_goes_through_the_registry(tmp_path, cube_obj, box, monkeypatch, capsys):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    (meshes / "cube.obj").write_bytes(cube_obj.read_bytes())
    # success only at rank 1 of 15: gpnet-sim top 1, 4, 8, 15 -> 0 / 25 / 12.5 / 6.7; ceil 2, 5, 8, 15 -> 50 / 20
    codes = np.ones(15, np.int8)
    codes[1] = 0

    def fake(mesh_path, grasps, config, progress=None, gpnet_object=None):
        fake.calls.append((mesh_path.name, len(grasps), config.reuse_world))
        return results(codes[:len(grasps)], "gpnet")

    fake.calls = []
    monkeypatch.setitem(engines.ENGINE_FUNCTIONS, ("pybullet", "gpnet"), fake)
    grasp_file = tmp_path / "poses.txt"
    write_gpnet_text(grasp_file, {"cube": side_grasps(np.tile([0.0, 0.0, 0.03], (15, 1)))})
    table = tmp_path / "t.csv"
    assert main(["simulate", str(grasp_file), "--objects", str(meshes), "--out", str(table)]) == 0
    printed = capsys.readouterr().out
    assert fake.calls == [("cube.obj", 15, True)]
    assert "gpnet-sim" in printed and "25.0" in printed and "50.0" not in printed
    assert table.read_text().splitlines()[2] == "cube,1,0,success"
    assert main(["simulate", str(grasp_file), "--objects", str(meshes), "--top-k-rule", "ceil", "--fresh-worlds"]) == 0
    printed = capsys.readouterr().out
    assert "50.0" in printed and "20.0" in printed and fake.calls[-1] == ("cube.obj", 15, False)

    # the seed protocol on another (fake) engine, on prepared objects at their stable poses
    mujoco = Recorder("seed", code=int(Outcome.DROPPED))
    monkeypatch.setitem(engines.ENGINE_FUNCTIONS, ("mujoco", "seed"), mujoco)
    sets = tmp_path / "sets.h5"
    write_grasp_sets(sets, {"box": top_grasps([0.0, 0.01])})
    assert main(["simulate", str(sets), "--objects", str(box.root.parent), "--protocol", "seed",
                 "--engine", "mujoco", "--scene-seed", "2", "--out", str(table)]) == 0
    (prepared, pose, grasps, gripper, config, seed), _ = mujoco.calls[0]
    assert prepared.object_id == "box" and seed == 2 and gripper.name == "gpnet_box" and len(grasps) == 2
    assert [line.split(",")[3] for line in table.read_text().splitlines()[1:]] == ["dropped", "dropped"]


@pytest.mark.parametrize("args, message", [
    (["--engine", "odes"], "unknown engine 'odes' (use pybullet, mujoco)"),
    (["--engine", "mujoco"], "the mujoco engine does not run the gpnet protocol"),
    (["--protocol", "magic"], "unknown protocol 'magic' (use seed, gpnet)"),
    (["--top-k-rule", "floor"], "unknown top-k rule 'floor' (use ceil, gpnet-sim, gpnet-rule)"),
])
def test_gpnet_simulate_bad_choices_are_one_line(tmp_path, cube_obj, capsys, args, message):
    grasp_file = tmp_path / "poses.txt"
    write_gpnet_text(grasp_file, {"cube": side_grasps([[0, 0, 0.03]])})
    assert main(["simulate", str(grasp_file), "--objects", str(cube_obj.parent), *args]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error:") and err.count("\n") == 1 and message in err, err


def test_gpnet_simulate_help_names_the_registered_choices(capsys):
    assert main(["simulate", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.replace("│", " ").split())  # rich wraps help in a box
    assert "pybullet, mujoco" in text and "ceil, gpnet-sim, gpnet-rule" in text


def test_the_dataset_factory_runs_its_engine_and_records_it(tmp_path, monkeypatch, capsys):
    from factory_configs import small_generate_config
    from gpnet.data.factory import generate_dataset
    from gpnet.data.records import read_header, read_record
    from gpnet.objects.synth import write_synthesized

    meshes = tmp_path / "meshes"
    meshes.mkdir()
    write_synthesized("cylinder", 1, 0, meshes)
    fake = Recorder("seed", code=int(Outcome.SUCCESS))
    monkeypatch.setitem(engines.ENGINE_FUNCTIONS, ("mujoco", "seed"), fake)
    config = small_generate_config(pairs=6, pitches=1, size=(32, 24), seed=3, engine="mujoco")
    manifest = generate_dataset([meshes], tmp_path / "ds", config)
    assert not manifest["failed"] and manifest["engine"] == "mujoco" and manifest["protocol"] == "seed"
    (prepared, pose, grasps, gripper, trial_config, seed), _ = fake.calls[0]
    assert len(fake.calls) == 1 and trial_config == config.seed_trial and gripper.name == config.gripper
    path = next((tmp_path / "ds" / "objects").glob("*.h5"))
    record = read_record(path)
    assert record.engine == "mujoco" and read_header(path)["engine"] == "mujoco"
    assert record.candidates["success"].all() and len(record.candidates["success"]) > 0
    assert json.loads((tmp_path / "ds" / "config.json").read_text())["engine"] == "mujoco"
    # the CLI option, and its bad values
    assert main(["generate", "--objects", str(meshes), "--out", str(tmp_path / "bad"), "--engine", "odes"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error:") and "unknown engine 'odes'" in err and err.count("\n") == 1
    assert main(["generate", "--objects", str(meshes), "--out", str(tmp_path / "bad"), "--engine", "mujoco",
                 "--protocol", "gpnet"]) == 1
    assert "does not run the gpnet protocol" in capsys.readouterr().err


def test_generate_config_engine_default_and_validation():
    from gpnet.data.config import GenerateConfig

    assert GenerateConfig().engine == "pybullet"
    assert GenerateConfig().trial_config() == SeedTrialConfig()
    assert GenerateConfig(protocol="gpnet").trial_config() == GpnetProtocolConfig()
    with pytest.raises(ConfigError, match="GenerateConfig: unknown engine 'odes'"):
        GenerateConfig(engine="odes")
    with pytest.raises(ConfigError, match="GenerateConfig: the mujoco engine does not run the gpnet protocol"):
        GenerateConfig(engine="mujoco", protocol="gpnet")


def test_evaluation_and_the_planner_benchmark_go_through_the_registry(box, monkeypatch):
    """``gpnet evaluate --sim`` and ``benchmark-planners`` simulate through ProtocolSimulator,
    which calls the registered engine function of the chosen (engine, protocol)."""
    from gpnet.evaluate.simulation import ProtocolSimulator

    fake = Recorder("seed", code=int(Outcome.DROPPED))
    monkeypatch.setitem(engines.ENGINE_FUNCTIONS, ("mujoco", "seed"), fake)
    simulator = ProtocolSimulator(lambda _id: SimTarget.scene(box, standing_pose(box), "box"), "seed", "mujoco")
    codes = simulator.simulate("box", top_grasps([0.0, 0.01]))
    assert codes.tolist() == [int(Outcome.DROPPED)] * 2 and len(fake.calls) == 1
    assert simulator.status_names == protocol_spec("seed").names and simulator.success_code == 0


def test_engine_config_reaches_the_engine_and_is_checked(box, monkeypatch):
    from gpnet.sim.mjcf import MujocoModelConfig

    fake = Recorder("seed")
    monkeypatch.setitem(engines.ENGINE_FUNCTIONS, ("mujoco", "seed"), fake)
    chosen = MujocoModelConfig(condim=6)
    simulate(SimTarget.scene(box, standing_pose(box)), top_grasps([0.0]), "seed", "mujoco", engine_config=chosen)
    assert fake.calls[-1][1] == {"engine_config": chosen}
    simulate(SimTarget.scene(box, standing_pose(box)), top_grasps([0.0]), "seed", "mujoco")
    assert fake.calls[-1][1] == {}  # the engine's defaults
    with pytest.raises(ConfigError, match="takes no engine config"):
        simulate(SimTarget.scene(box, standing_pose(box)), top_grasps([0.0]), "seed", "pybullet", engine_config=chosen)
    with pytest.raises(ConfigError, match="takes a MujocoModelConfig"):
        simulate(SimTarget.scene(box, standing_pose(box)), top_grasps([0.0]), "seed", "mujoco",
                 engine_config=SeedTrialConfig())
