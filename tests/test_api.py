"""Library first: every command is a thin layer over a documented library call with the same
defaults (issue #16).  The README's Python use of the main job runs here, and gives what the
command gives."""

from __future__ import annotations

import functools
import inspect
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import gpnet
from gpnet.cli.main import app, main

REPO = Path(__file__).resolve().parents[1]

#: The library calls, and the function each one is.
CALLS = {
    "objects.prepare": "gpnet.objects.run:prepare_objects",
    "sample": "gpnet.sampling.run:sample",
    "simulate": "gpnet.sim.files:simulate_grasps",
    "render": "gpnet.render.run:render_folder",
    "generate": "gpnet.data.generate:generate",
    "train": "gpnet.model.run:train",
    "predict": "gpnet.model.run:predict",
    "evaluate": "gpnet.evaluate.run:evaluate",
    "benchmark_planners": "gpnet.evaluate.run:benchmark_planners",
    "demo": "gpnet.demo_run:demo",
}


def _resolve(dotted: str):
    value = gpnet
    for part in dotted.split("."):
        value = getattr(value, part)
    return value


def _target(spec: str):
    import importlib

    module, _, name = spec.partition(":")
    return getattr(importlib.import_module(module), name)


def test_import_gpnet_loads_no_heavy_dependency():
    code = ("import sys, gpnet; fns = [gpnet.sample, gpnet.simulate, gpnet.generate, gpnet.train, gpnet.predict, "
            "gpnet.benchmark_planners, gpnet.demo]; "
            "print(sorted(m for m in ('torch', 'pybullet', 'trimesh', 'mujoco') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@pytest.mark.parametrize("name", list(CALLS))
def test_every_library_call_exists_and_is_documented(name):
    call = _resolve(name)
    target = _target(CALLS[name])
    assert callable(call)
    doc = inspect.getdoc(call if inspect.isfunction(call) else call.__wrapped__)
    assert doc and "Returns:" in doc and ("Args:" in doc or "Give exactly one input" in doc), name
    target_doc = inspect.getdoc(target)
    assert target_doc and "Returns:" in target_doc and "Args:" in target_doc
    # every parameter of the library function is documented where the user looks
    documented = doc + target_doc
    for param in inspect.signature(target).parameters.values():
        if param.kind not in (param.VAR_KEYWORD, param.VAR_POSITIONAL):
            assert f"``{param.name}``" in documented or f"{param.name}:" in documented, (name, param.name)
    if not inspect.isfunction(call):  # a callable package or module: its signature is the function's
        assert inspect.signature(call) == inspect.signature(target)


def test_callable_packages_are_still_the_packages():
    import gpnet.objects.prepare as prepare_module

    assert prepare_module.prepare_batch is not None and gpnet.objects.prepare is prepare_module
    from gpnet.render import ViewConfig

    assert gpnet.render.ViewConfig is ViewConfig and gpnet.evaluate.RuleConfig is not None


# ------------------------------------------------------------------ the same defaults
def _command(*path):
    import typer

    command = typer.main.get_command(app)
    for name in path:
        command = command.commands[name]
    return {p.name: p.default for p in command.params}


def _defaults(function) -> dict:
    return {k: p.default for k, p in inspect.signature(function).parameters.items() if p.default is not p.empty}


def _fields(cls) -> dict:
    import dataclasses

    return {f.name: getattr(cls(), f.name) for f in dataclasses.fields(cls)}


def test_cli_defaults_are_the_library_defaults():
    from gpnet.data.generate import generate
    from gpnet.demo_run import VIEW_HEIGHT, VIEW_WIDTH, demo
    from gpnet.evaluate.config import BenchmarkConfig, RuleConfig, SimEvalConfig
    from gpnet.evaluate.run import BENCHMARK_SIM_GRASPS, benchmark_planners
    from gpnet.model import run as model_run
    from gpnet.model.inference import PredictConfig
    from gpnet.model.train import TrainConfig
    from gpnet.objects.run import MAX_SYNTH_COUNT, prepare_objects
    from gpnet.render.run import render_folder
    from gpnet.render.views import ViewConfig
    from gpnet.sampling.run import sample
    from gpnet.sim.files import simulate_grasps

    def same(cli: dict, library: dict, names: dict) -> None:
        for cli_name, lib_name in names.items():
            value = cli[cli_name]
            value = tuple(value) if isinstance(value, list) else value
            assert value == library[lib_name], (cli_name, value, library[lib_name])

    same(_command("objects", "prepare"), _defaults(prepare_objects), {"jobs": "jobs", "force": "force",
                                                                       "overwrite": "overwrite"})
    from gpnet.cli import objects_cmd

    assert objects_cmd.MAX_SYNTH_COUNT == MAX_SYNTH_COUNT
    from gpnet.cli import model_cmd

    assert model_cmd.MODEL_PRESETS == model_run.MODEL_PRESETS
    same(_command("sample"), _defaults(sample), {"seed": "seed", "gripper": "gripper", "solid": "solid"})
    same(_command("simulate"), _defaults(simulate_grasps),
         {k: k for k in ("protocol", "engine", "jobs", "fresh_worlds", "gripper", "scene_seed", "pose", "top_k_rule")})
    same(_command("render"), {**_defaults(render_folder), **_fields(ViewConfig)},
         {"views": "views", "width": "width", "height": "height", "fov": "fov_y_deg", "seed": "seed",
          "depth_format": "depth_format", "previews": "previews", "pose": "pose", "overwrite": "overwrite"})
    same(_command("generate"), _defaults(generate), {"jobs": "jobs", "backend": "backend",
                                                     "bundled_count": "bundled_count", "overwrite": "overwrite"})
    same(_command("train"), {**_fields(TrainConfig), **_defaults(model_run.train)},
         {"epochs": "epochs", "seed": "seed", "lr": "lr", "weight_decay": "weight_decay",
          "proposals": "proposals_per_view", "grasps": "grasps_per_view", "val_fraction": "val_fraction",
          "checkpoint_every": "checkpoint_every", "offset_weight": "offset_weight", "angle_weight": "angle_weight",
          "decoded_grasps": "decoded_grasps_per_view", "device": "device", "threads": "threads",
          "resume": "resume", "overwrite": "overwrite", "yaw_augmentation": "yaw_augmentation",
          "fresh_subsample": "fresh_subsample", "weight_repeats": "weight_repeats", "offset_loss": "offset_loss",
          "lr_schedule": "lr_schedule", "lr_min_fraction": "lr_min_fraction",
          "inference_val_views": "inference_val_views"})
    assert _command("train")["no_cache"] is (not TrainConfig().cache_geometry)
    same(_command("predict"), {**_fields(PredictConfig), **_defaults(model_run.predict),
                               "width": model_run.VIEW_WIDTH, "height": model_run.VIEW_HEIGHT},
         {"nms": "nms", "collision": "collision_check", "approach": "approach_distance",
          "score_threshold": "score_threshold", "friction_cone": "friction_cone_deg", "axis_snap": "axis_snap_deg",
          "friction_cone_tolerance": "friction_cone_tolerance", "normal_radius": "normal_radius",
          "pitch_samples": "pitch_samples", "max_occluded": "max_occluded", "max_grasps": "max_grasps", "view": "view", "seed": "seed",
          "device": "device", "width": "width", "height": "height"})
    same(_command("evaluate"), {**_fields(SimEvalConfig), **{f"rule_{k}": v for k, v in _fields(RuleConfig).items()},
                                **_defaults(gpnet.evaluate.run.evaluate)},
         {"protocol": "protocol", "engine": "engine", "max_sim_grasps": "max_grasps_per_object",
          "centre_threshold": "rule_centre_threshold", "angle_threshold": "rule_angle_threshold_deg",
          "top_k": "top_k_percent", "check_contacts": "check_contacts", "overwrite": "overwrite"})
    same(_command("benchmark-planners"), {**_fields(BenchmarkConfig), **_defaults(benchmark_planners),
                                          "max_sim_grasps": BENCHMARK_SIM_GRASPS, "engine": SimEvalConfig().engine},
         {"views": "views", "planners": "planners", "n_grasps": "n_grasps", "seed": "seed",
          "max_sim_grasps": "max_sim_grasps", "engine": "engine", "overwrite": "overwrite"})
    demo_cli = _command("demo")
    same(demo_cli, {**_defaults(demo), **_fields(PredictConfig), "width": VIEW_WIDTH, "height": VIEW_HEIGHT},
         {k: k for k in ("object_id", "all_objects", "count", "view", "seed", "sim_grasps", "seed_protocol", "engine",
                         "png", "device", "threads", "overwrite", "max_grasps", "score_threshold", "width", "height")})
    assert str(demo_cli["out"]) == _defaults(demo)["out"]
    assert (VIEW_WIDTH, VIEW_HEIGHT) == (model_run.VIEW_WIDTH, model_run.VIEW_HEIGHT)


# ------------------------------------------------------------------ the README's main job
def readme_block(after: str) -> str:
    """The first ```python block of the README after the line containing ``after``."""
    text = (REPO / "README.md").read_text(encoding="utf-8")
    start = text.index(after)
    match = re.search(r"```python\n(.*?)```", text[start:], re.S)
    assert match, f"no python block after {after!r}"
    return match.group(1)


OBJECT = "box-s0-000"


@pytest.mark.usefixtures("one_torch_thread")
def test_the_readme_demo_block_runs_and_gives_the_cli_result(tmp_path, monkeypatch, capsys):
    """The README's Python demo, on the embedded default (shipped checkpoint, bundled
    objects), with fewer grasps simulated; then `gpnet demo` with the same settings.

    It runs on the bundled box rather than the default mug: the shipped network finds no
    collision-free grasp on the mug's view (a quality target of issue #14), and this test
    checks the API's contract, which needs simulated grasps."""
    code = readme_block("or, the same job as a library call")
    assert 'gpnet.demo("demo/")' in code
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(gpnet, "demo", functools.partial(gpnet.demo, sim_grasps=6, threads=1, object_id=OBJECT))
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    result, mug = scope["result"], scope["mug"]
    out = tmp_path / "demo"
    assert result.out == Path("demo") and mug.object_id == OBJECT
    assert len(mug.grasps) > 0 and len(mug.points) > 100 and mug.points.shape[1] == 3
    assert np.all(np.diff(mug.grasps.scores) <= 0)
    assert len(mug.simulated) == min(6, len(mug.grasps)) == len(mug.outcome) > 0
    assert mug.outcome.dtype == np.int64 and set(mug.outcome.tolist()) <= set(result.outcome_names)
    assert len(mug.success) == 4 and all(0 <= v <= 100 for v in mug.success)
    for name in ("grasps_txt", "grasps_h5", "simulated", "summary", f"png:{OBJECT}", f"cloud:{OBJECT}"):
        assert (tmp_path / result.files[name]).is_file(), name
    from gpnet.evaluate.inputs import read_quality
    from gpnet.grasp import read_grasp_sets

    written = read_grasp_sets(out / "grasps.h5")[OBJECT]
    np.testing.assert_allclose(written.centres, mug.grasps.centres, atol=1e-9)
    np.testing.assert_array_equal(read_quality(out / "simulated.h5", "outcome")[OBJECT], mug.outcome)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["objects"][0]["gpnet_success"] == mug.success
    # the command, same settings: the same grasps and outcomes
    capsys.readouterr()
    assert main(["demo", "--out", str(tmp_path / "cli"), "--sim-grasps", "6", "--threads", "1",
                 "--object-id", OBJECT]) == 0
    assert OBJECT in capsys.readouterr().out
    cli = read_grasp_sets(tmp_path / "cli" / "grasps.h5")[OBJECT]
    np.testing.assert_allclose(cli.centres, mug.grasps.centres, atol=1e-9)
    np.testing.assert_array_equal(read_quality(tmp_path / "cli" / "simulated.h5", "outcome")[OBJECT],
                                  mug.outcome)


# ------------------------------------------------------------------ cheap calls
@pytest.fixture(scope="module")
def meshes(tmp_path_factory):
    import trimesh

    folder = tmp_path_factory.mktemp("meshes")
    for name, size in (("a", (0.04, 0.06, 0.05)), ("b", (0.05, 0.05, 0.07))):
        box = trimesh.creation.box(size)
        box.apply_translation((0, 0, size[2] / 2))
        box.export(folder / f"{name}.obj")
    return folder


def _small_config():
    from factory_configs import small_generate_config

    # the config `gpnet generate --scenes 1 --views 1 --pairs 5 --pitches 1` makes (default image size)
    return small_generate_config(views=1, pairs=5, pitches=1, size=None)


def test_generate_writes_the_splits_as_the_command_does(tmp_path, meshes):
    manifest = gpnet.generate(tmp_path / "lib", meshes, _small_config())
    assert manifest["totals"]["objects"] == 2 and not manifest["failed"]
    splits = json.loads((tmp_path / "lib" / "splits.json").read_text())
    assert sorted(splits["train"] + splits["test"]) == ["a", "b"] and splits["train"] and splits["test"]
    assert main(["generate", "--objects", str(meshes), "--out", str(tmp_path / "cli"), "--scenes", "1", "--views", "1",
                 "--pairs", "5", "--pitches", "1"]) == 0
    for name in ("splits.json", "config.json", "objects/a.h5", "objects/b.h5"):
        assert (tmp_path / "lib" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name


def test_generate_refuses_a_foreign_folder_without_naming_a_flag(tmp_path, meshes):
    from gpnet.errors import OutputError

    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("x")
    with pytest.raises(OutputError, match=r"pass overwrite=True to replace it\)$"):
        gpnet.generate(tmp_path / "mine", meshes, _small_config())


def test_prepare_sample_and_simulate_return_what_they_write(tmp_path, meshes):
    from gpnet.grasp import read_acronym_h5
    from gpnet.objects.prepare import ObjectConfig
    from gpnet.sampling import SamplingConfig

    batch = gpnet.objects.prepare([meshes / "a.obj"], tmp_path / "objs", ObjectConfig(decomposition="none"))
    assert batch.counts == {"prepared": 1, "skipped": 0, "failed": 0} and (tmp_path / "objs" / "a" / "object.json").is_file()
    result = gpnet.sample(tmp_path / "objs" / "a", tmp_path / "a.h5", SamplingConfig(n_pairs=20, pitches=2), seed=3)
    assert len(result.grasps) > 0 and result.epsilon.shape == (len(result.grasps),) and result.pose.shape == (4, 4)
    object_id, grasps, qualities = read_acronym_h5(tmp_path / "a.h5")
    assert object_id == result.object_id == "a"
    np.testing.assert_allclose(grasps.centres, result.grasps.centres)
    np.testing.assert_allclose(qualities["epsilon"], result.epsilon)
    assert main(["sample", str(tmp_path / "objs" / "a"), "--pairs", "20", "--pitches", "2", "--seed", "3",
                 "--out", str(tmp_path / "cli.h5")]) == 0
    np.testing.assert_allclose(read_acronym_h5(tmp_path / "cli.h5")[1].centres, result.grasps.centres)
    sim = gpnet.simulate(tmp_path / "a.h5", tmp_path / "objs", protocol="seed", out=tmp_path / "t.csv")
    assert list(sim.results) == ["a"] and len(sim.results["a"]) == len(result.grasps)
    assert sim.success["a"].shape == (4,) and sum(sim.counts.values()) == len(result.grasps)
    rows = (tmp_path / "t.csv").read_text().splitlines()
    assert rows[0] == "object_id,grasp_index,outcome,outcome_name" and len(rows) == len(result.grasps) + 1
