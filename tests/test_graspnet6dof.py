"""The 6-DOF-GraspNet-style baseline (issue #15): its networks, losses, refinement, training
command, planner and the `benchmark-planners --table1` run."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from gpnet.errors import FileFormatError, GpnetError
from gpnet.model.graspnet6dof.losses import (
    control_point_l1,
    kl_divergence,
    near_any,
    perturb,
    sample_step_grasps,
    step_loss,
    view_grasps,
)
from gpnet.model.graspnet6dof.network import (
    TWIN_PERMUTATION,
    GraspNet6Dof,
    GraspNet6DofConfig,
    axis_angle_to_matrix,
    canonical,
    control_points,
    prepare_cloud,
    rotation_from_6d,
    rotation_to_6d,
)
from gpnet.model.graspnet6dof.train import GraspNet6DofTrainConfig
from gpnet.model.batch import as_view
from gpnet.model.synthetic import synthetic_view

TINY = GraspNet6DofConfig.tiny()


@pytest.fixture(autouse=True)
def _one_thread(one_torch_thread):
    yield


@pytest.fixture(scope="module")
def view():
    return as_view(synthetic_view(3, num_points=900))


def _tiny_model(seed: int = 0) -> GraspNet6Dof:
    torch.manual_seed(seed)
    return GraspNet6Dof(TINY)


def test_geometry_helpers():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(0)
    r = torch.tensor(Rotation.random(50, random_state=1).as_matrix(), dtype=torch.float64)
    np.testing.assert_allclose(rotation_from_6d(rotation_to_6d(r)).numpy(), r.numpy(), atol=1e-12)
    raw = rotation_from_6d(torch.randn(20, 6, dtype=torch.float64))
    eye = torch.eye(3, dtype=torch.float64).expand(20, 3, 3)
    np.testing.assert_allclose((raw.transpose(1, 2) @ raw).numpy(), eye.numpy(), atol=1e-12)
    assert torch.all(torch.linalg.det(raw) > 0.999)
    # Y = Z x X, the gpnet.grasp convention
    np.testing.assert_allclose(raw[:, :, 1].numpy(), torch.cross(raw[:, :, 2], raw[:, :, 0], dim=-1).numpy(), atol=1e-12)
    v = rng.normal(size=(30, 3)) * rng.uniform(0, 2, (30, 1))
    v[0] = 0.0
    v[1] = 1e-6
    np.testing.assert_allclose(axis_angle_to_matrix(torch.tensor(v)).numpy(), Rotation.from_rotvec(v).as_matrix(),
                               atol=1e-10)
    can = canonical(r)
    assert torch.all(can[:, 2, 0] >= 0) and torch.equal(can[:, :, 2], r[:, :, 2])
    # the twin about Z maps the control points onto each other (x, y -> -x, -y)
    cp = control_points()
    np.testing.assert_allclose(cp[list(TWIN_PERMUTATION)], cp * [-1.0, -1.0, 1.0])
    assert cp.shape == (8, 3) and cp[0, 2] < 0 < cp[-1, 2]        # fingertips below the contacts, palm above


def test_encoder_decoder_and_evaluator_shapes(view):
    model = _tiny_model()
    x = prepare_cloud(view.points, TINY)
    assert x.shape == (TINY.num_points, 3) and x.dtype == torch.float32
    assert prepare_cloud(np.zeros((5, 3)), TINY) is None            # only the table: no grasps
    ctx = model.context(x)
    assert ctx.centroid.shape == (3,) and ctx.eval_xyz.shape == (TINY.sa_npoints[0], 3)
    grasps, success = view_grasps(view)
    g = grasps[:7]
    centres = torch.tensor(g.centres, dtype=torch.float32)
    rotations = torch.tensor(g.rotations, dtype=torch.float32)
    mean, logvar = model.encode(ctx, centres, rotations)
    assert mean.shape == logvar.shape == (7, TINY.latent_dim) == (7, 2)
    c, r = model.decode(ctx, mean)
    assert c.shape == (7, 3) and r.shape == (7, 3, 3)
    np.testing.assert_allclose((r.transpose(1, 2) @ r).detach().numpy(), np.broadcast_to(np.eye(3), (7, 3, 3)),
                               atol=1e-5)
    logits = model.evaluate(ctx, centres, rotations)
    assert logits.shape == (7,) and torch.isfinite(logits).all()
    # the evaluator sees the canonical pose: a grasp and its 180° twin score the same
    twin = rotations * torch.tensor([-1.0, -1.0, 1.0])
    torch.testing.assert_close(model.evaluate(ctx, centres, twin), logits)
    assert model.gripper_points(centres, rotations).shape == (7, 8, 3)


def test_losses_and_sampling(view):
    # the control-point L1 takes the nearer of the target and its twin
    pts = torch.tensor(control_points(), dtype=torch.float32)[None]
    twin = pts[:, list(TWIN_PERMUTATION)]
    assert float(control_point_l1(pts, twin)[0]) == 0.0 and float(control_point_l1(pts + 0.1, pts)[0]) == pytest.approx(0.1)
    assert float(kl_divergence(torch.zeros(1, 2), torch.zeros(1, 2))[0]) == 0.0
    assert float(kl_divergence(torch.ones(1, 2), torch.zeros(1, 2))[0]) == pytest.approx(1.0)
    grasps, success = view_grasps(view)
    cfg = GraspNet6DofTrainConfig(vae_grasps=16, eval_grasps=40)
    step = sample_step_grasps(grasps, success, np.random.default_rng(0), cfg)
    assert step.vae_centres.shape == (16, 3) and step.eval_rotations.shape[1:] == (3, 3)
    assert len(step.eval_labels) <= 40 and (step.eval_kind == 0).sum() == 20
    hard = step.eval_kind == 2
    assert hard.sum() > 0 and np.all(step.eval_labels[hard] == 0)
    # hard negatives are far from every success; the perturbations move or turn the grasps
    assert not near_any(step.eval_centres[hard], step.eval_rotations[hard], grasps[success], 0.01, 20.0).any()
    c, r = perturb(grasps[:50], np.random.default_rng(1), (0.02, 0.05), (0.35, 1.2))
    moved = np.linalg.norm(c - grasps[:50].centres, axis=1)
    assert np.all((moved == 0) | ((moved >= 0.02 - 1e-12) & (moved <= 0.05 + 1e-12)))
    assert near_any(grasps.centres[success][:5], grasps.rotations[success][:5], grasps[success], 0.001, 1.0).all()
    # a view without successes: the VAE gets nothing, the evaluator failures only
    none = sample_step_grasps(grasps, np.zeros(len(grasps), bool), np.random.default_rng(0), cfg)
    assert len(none.vae_centres) == 0 and np.all(none.eval_kind == 1)


def test_tiny_overfit_on_one_view(view):
    """A few dozen steps on one synthetic view: both losses fall by a clear margin."""
    model = _tiny_model(1)
    x = prepare_cloud(view.points, TINY)
    grasps, success = view_grasps(view)
    cfg = GraspNet6DofTrainConfig(vae_grasps=32, eval_grasps=64)
    step = sample_step_grasps(grasps, success, np.random.default_rng(0), cfg)
    optimiser = torch.optim.Adam(model.parameters(), lr=1e-2)

    def losses():
        with torch.no_grad():
            t = step_loss(model, x, step, 1e-3, 1.0, torch.Generator().manual_seed(0))
        return float(t["reconstruction"]), float(t["evaluator"])

    rec0, ev0 = losses()
    for i in range(60):
        terms = step_loss(model, x, step, 1e-3, 1.0, torch.Generator().manual_seed(i))
        optimiser.zero_grad()
        terms["total"].backward()
        optimiser.step()
    rec1, ev1 = losses()
    assert rec1 < 0.6 * rec0, (rec0, rec1)      # the latent is used: below the mean grasp's error
    assert ev1 < 0.3 * ev0, (ev0, ev1)


class _Bowl:
    """A stand-in evaluator whose logit peaks at a known pose: centre ``target`` and the
    approach straight down (Z up)."""

    def __init__(self, target):
        self.target = torch.tensor(target, dtype=torch.float32)

    def evaluate(self, ctx, centres, rotations):
        return 4.0 - 400.0 * (centres - self.target).square().sum(-1) - 3.0 * (1.0 - rotations[:, 2, 2])


def test_refinement_raises_the_evaluator_score():
    from scipy.spatial.transform import Rotation

    from gpnet.model.graspnet6dof.planner import refine, score_and_gradient

    rng = np.random.default_rng(0)
    bowl = _Bowl([0.0, 0.0, 0.05])
    centres = torch.tensor(rng.normal([0, 0, 0.05], 0.03, (64, 3)), dtype=torch.float32)
    tilt = Rotation.from_rotvec(rng.normal(size=(64, 3)) * 0.4).as_matrix()
    rotations = torch.tensor(tilt, dtype=torch.float32)
    before, g_t, _ = score_and_gradient(bowl, None, centres, rotations)
    # the gradient points towards the peak
    assert torch.all((g_t * (bowl.target - centres)).sum(-1) > 0)
    c, r, after = refine(bowl, None, centres, rotations, 8, 0.01, 0.1)
    assert torch.all(after >= before) and float((after - before).mean()) > 0.5
    torch.testing.assert_close(after, bowl.evaluate(None, c, r))
    assert float((c - bowl.target).norm(dim=-1).mean()) < 0.5 * float((centres - bowl.target).norm(dim=-1).mean())
    assert float(r[:, 2, 2].mean()) > float(rotations[:, 2, 2].mean())
    np.testing.assert_allclose((r.transpose(1, 2) @ r).numpy(), np.broadcast_to(np.eye(3), (64, 3, 3)), atol=1e-5)
    # the real (untrained) evaluator: never lower, higher on average
    model = _tiny_model(2).eval().requires_grad_(False)
    ctx = model.context(prepare_cloud(synthetic_view(5, num_points=700)["points"], TINY)).detach()
    with torch.no_grad():
        cz, rz = model.decode(ctx, torch.randn(200, 2, generator=torch.Generator().manual_seed(0)))
        start = model.evaluate(ctx, cz, canonical(rz))
        _, _, end = refine(model, ctx, cz, canonical(rz), 3, 0.01, 0.1, chunk=64)
    assert torch.all(end >= start) and float((end - start).mean()) > 0


def test_planner_ranks_grasps_and_reports_stages(view):
    from gpnet.evaluate.planners import Observation
    from gpnet.grasp import Grasps
    from gpnet.model.graspnet6dof.planner import GraspNet6DofPlanner, GraspNet6DofPlannerConfig

    model = _tiny_model(3).eval().requires_grad_(False)
    planner = GraspNet6DofPlanner(model=model, config=GraspNet6DofPlannerConfig(n_grasps=300, refine_steps=2,
                                                                                collision_check=False,
                                                                                score_threshold=0.0))
    obs = Observation("synthetic", view.points, view=0)
    grasps, timing = planner.plan(obs)
    assert isinstance(grasps, Grasps) and len(grasps) == 300 and np.all(np.diff(grasps.scores) <= 0)
    assert np.all((grasps.scores >= 0) & (grasps.scores <= 1)) and np.all(grasps.rotations[:, 2, 0] >= -1e-12)
    assert {"context_s", "sampling_s", "scoring_s", "refine_s", "collision_s", "total_s"} <= set(timing)
    again, _ = planner.plan(obs)                                   # seeded per observation: the same grasps
    np.testing.assert_array_equal(again.centres, grasps.centres)
    checked, _ = GraspNet6DofPlanner(model=model, config=GraspNet6DofPlannerConfig(n_grasps=300, refine_steps=0)).plan(obs)
    assert len(checked) <= 300
    empty, _ = planner.plan(Observation("o", np.zeros((3, 3))))
    assert len(empty) == 0


def test_checkpoint_kinds_and_the_missing_checkpoint(tmp_path, monkeypatch, tiny_checkpoint):
    from gpnet.evaluate.planners import make_planner
    from gpnet.model.checkpoint import load_checkpoint, model_from_checkpoint, save_checkpoint
    from gpnet.model.graspnet6dof import planner as planner_module

    path = tmp_path / "g6.pt"
    save_checkpoint(path, _tiny_model())
    assert load_checkpoint(path, kind="graspnet6dof")["model_kind"] == "graspnet6dof"
    again = planner_module.model_from_checkpoint(path)
    assert not any(p.requires_grad for p in again.parameters())
    with pytest.raises(FileFormatError, match="graspnet6dof.*checkpoint, not a GPNet one") as err:
        model_from_checkpoint(path)
    assert "\n" not in str(err.value)
    with pytest.raises(FileFormatError, match="a GPNet checkpoint, not a 6-DOF-GraspNet-style"):
        make_planner("graspnet6dof", 10, checkpoint=tiny_checkpoint)
    monkeypatch.setattr(planner_module, "DEFAULT_CHECKPOINT", tmp_path / "none" / "graspnet6dof.pt")
    with pytest.raises(GpnetError, match=r"no shipped checkpoint at .*none[/\\]graspnet6dof.pt; pass graspnet6dof_checkpoint=FILE") as err:
        make_planner("graspnet6dof", 10)
    assert "\n" not in str(err.value)
    assert isinstance(make_planner("graspnet6dof", 10, checkpoint=path), planner_module.GraspNet6DofPlanner)


def test_train_command_round_trip(tmp_path, capsys):
    from gpnet.cli.main import main
    from gpnet.model.graspnet6dof.train import METRIC_COLUMNS

    run = tmp_path / "run"
    base = ["train", "--data", "synthetic:2:1", "--out", str(run), "--threads", "1"]
    assert main(base + ["--model", "graspnet6dof", "--epochs", "1", "--lr", "1e-3"]) == 0, capsys.readouterr().err
    saved = json.loads((run / "config.json").read_text())
    assert saved["model_kind"] == "graspnet6dof" and saved["train"]["lr"] == 1e-3
    assert (run / "checkpoints" / "last.pt").is_file() and (run / "checkpoints" / "best.pt").is_file()
    out = capsys.readouterr().out
    assert "val_evaluator_accuracy=" in out or "train_total=" in out
    # resumed without --model: the run's own kind
    assert main(base + ["--resume", "--epochs", "2", "--lr", "1e-3"]) == 0, capsys.readouterr().err
    lines = (run / "metrics.csv").read_text().splitlines()
    assert lines[0].split(",") == list(METRIC_COLUMNS) and len(lines) == 3
    from gpnet.model.graspnet6dof.planner import model_from_checkpoint

    model = model_from_checkpoint(run / "checkpoints" / "last.pt")
    assert model.config == GraspNet6DofConfig()
    # a GPNet command given the wrong kind of checkpoint: one line
    capsys.readouterr()
    assert main(["predict", "--cloud", str(_cloud_file(tmp_path)), "--checkpoint", str(run / "checkpoints" / "last.pt"),
                 "--out", str(tmp_path / "p.h5")]) == 1
    err = capsys.readouterr().err
    assert err.startswith("error:") and err.count("\n") == 1 and "not a GPNet one" in err


def test_training_resumes_as_the_uninterrupted_run_and_names_its_arguments(tmp_path):
    """The shared epoch loop (gpnet.model.loop) on the baseline: a run stopped after one epoch
    and resumed gives the uninterrupted run's rows and weights; refusals name the library's
    arguments, not the CLI's flags."""
    from gpnet.errors import ConfigError
    from gpnet.model.checkpoint import load_checkpoint
    from gpnet.model.graspnet6dof.train import train
    from gpnet.model.loop import RunExistsError
    from gpnet.model.synthetic import synthetic_views

    views = synthetic_views(2, 2, seed=0, num_points=400)
    cfg = dict(lr=1e-3, val_fraction=0.5, vae_grasps=16, eval_grasps=32, val_samples=8, yaw_augmentation=True)
    train(views, tmp_path / "full", GraspNet6DofTrainConfig(epochs=2, **cfg), TINY)
    train(views, tmp_path / "part", GraspNet6DofTrainConfig(epochs=1, **cfg), TINY)
    with pytest.raises(RunExistsError, match="already holds a run; pass resume=True"):
        train(views, tmp_path / "part", GraspNet6DofTrainConfig(epochs=2, **cfg), TINY)
    train(views, tmp_path / "part", GraspNet6DofTrainConfig(epochs=2, **cfg), resume=True)

    def rows(run):  # metrics.csv without the wall-clock column
        lines = [line.split(",") for line in (run / "metrics.csv").read_text().splitlines()]
        keep = [i for i, name in enumerate(lines[0]) if name != "seconds"]
        return [[cells[i] for i in keep] for cells in lines]

    assert rows(tmp_path / "part") == rows(tmp_path / "full") and len(rows(tmp_path / "full")) == 3
    a, b = (load_checkpoint(tmp_path / r / "checkpoints" / "last.pt", kind="graspnet6dof") for r in ("full", "part"))
    assert all(torch.equal(a["model_state"][k], b["model_state"][k]) for k in a["model_state"])
    assert a["train_state"]["step"] == b["train_state"]["step"] == 4
    with pytest.raises(ConfigError, match=r"^resume: setting\(s\) lr differ"):
        train(views, tmp_path / "part", GraspNet6DofTrainConfig(epochs=3, **{**cfg, "lr": 1e-2}), resume=True)
    with pytest.raises(GpnetError, match=r"^resume: .* holds no run to resume"):
        train(views, tmp_path / "nothing", GraspNet6DofTrainConfig(epochs=1, **cfg), resume=True)
    with pytest.raises(ConfigError, match=r"^init .*: the checkpoint's model config differs"):
        train(views, tmp_path / "other", GraspNet6DofTrainConfig(epochs=1, **cfg), GraspNet6DofConfig(),
              init=tmp_path / "full" / "checkpoints" / "last.pt")


def _cloud_file(tmp_path):
    path = tmp_path / "cloud.npy"
    np.save(path, synthetic_view(4, num_points=600)["points"])
    return path


def test_cli_defaults_are_the_trainers():
    import typer

    from gpnet.cli import model_cmd
    from gpnet.cli.main import app
    from gpnet.model import run as model_run

    params = {p.name: p.default for p in typer.main.get_command(app).commands["train"].params}
    cfg = GraspNet6DofTrainConfig()
    for flag in ("epochs", "seed", "lr", "weight_decay", "val_fraction", "checkpoint_every", "yaw_augmentation",
                 "lr_schedule", "lr_min_fraction"):
        assert params[flag] == getattr(cfg, flag), flag
    assert model_cmd.GRASPNET6DOF == model_run.GRASPNET6DOF == "graspnet6dof"


def test_benchmark_planners_table1_on_one_small_object(tmp_path, capsys, tiny_checkpoint):
    """`--table1` on one box: the three planners on the same view, the seed's table next to
    ours in the printout and the report (tiny untrained networks: the plumbing, not the numbers)."""
    import trimesh

    from gpnet.cli.main import main
    from gpnet.evaluate.inputs import save_observations
    from gpnet.evaluate.planners import Observation
    from gpnet.grasp import Grasps, write_grasp_sets
    from gpnet.model.checkpoint import save_checkpoint

    objects = tmp_path / "objects"
    objects.mkdir()
    box = trimesh.creation.box((0.04, 0.06, 0.05))
    box.apply_translation((0, 0, 0.025))
    box.export(objects / "box.obj")
    c1 = np.array([[-0.02, y, 0.03] for y in np.linspace(-0.02, 0.02, 5)])
    gt = Grasps.from_contacts(c1, c1 * [-1, 1, 1], np.full(5, np.pi / 2))
    write_grasp_sets(tmp_path / "gt.h5", {"box": gt}, {"box": {"success": np.ones(5)}})
    points, _ = trimesh.sample.sample_surface(box, 1500, seed=0)
    points = points[points[:, 2] > 0.003]
    save_observations(tmp_path / "obs.npz", [Observation("box", points, np.array([0.4, 0.0, 0.3]), 0)])
    g6 = tmp_path / "g6.pt"
    save_checkpoint(g6, _tiny_model())
    threads = torch.get_num_threads()
    out = tmp_path / "report"
    code = main(["benchmark-planners", "--objects", str(objects), "--ground-truth", str(tmp_path / "gt.h5"),
                 "--observations", str(tmp_path / "obs.npz"), "--table1", "--n-grasps", "200",
                 "--checkpoint", str(tiny_checkpoint), "--graspnet6dof-checkpoint", str(g6), "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert torch.get_num_threads() == threads                       # one thread only inside the run
    assert "table 1" in captured.out and "~10 s" in captured.out and "> 10 s" in captured.out
    summary = json.loads((out / "summary.json").read_text())
    table = summary["benchmark"]["table1"]
    assert [row[0] for row in table["rows"]] == ["antipodal", "graspnet6dof", "gpnet"]
    assert table["cpu_threads"] == 1 and "success@10%" in table["headers"] and "coverage@100%" in table["headers"]
    rows = {r["planner"]: r for r in summary["benchmark"]["planners"]}
    assert set(rows) == {"antipodal", "graspnet6dof", "gpnet"}
    assert all(r["seconds_per_10k"] > 0 and len(r["success"]) == 4 for r in rows.values())
    assert rows["graspnet6dof"]["observations"] == 1
    report = (out / "report.md").read_text()
    assert "## Table 1" in report and "> 10 s" in report and "~2.0 s (GPU)" in report
    assert (out / "table1.csv").read_text().splitlines()[0].startswith("planner,seed's method")
    # without a graspnet6dof checkpoint: one line naming the missing file, before any work
    from gpnet.model.graspnet6dof import planner as planner_module

    capsys.readouterr()
    old = planner_module.DEFAULT_CHECKPOINT
    planner_module.DEFAULT_CHECKPOINT = tmp_path / "missing" / "graspnet6dof.pt"
    try:
        code = main(["benchmark-planners", "--objects", str(objects), "--observations", str(tmp_path / "obs.npz"),
                     "--table1", "--n-grasps", "50", "--checkpoint", str(tiny_checkpoint)])
    finally:
        planner_module.DEFAULT_CHECKPOINT = old
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and "graspnet6dof.pt; pass --graspnet6dof-checkpoint FILE" in err


def test_the_shipped_checkpoint_plans_ranked_collision_free_grasps_on_a_rendered_box(prepared_bundled):
    """The shipped file is package data under 30 MB, loads as a graspnet6dof network, and on a
    rendered view of a held-out box returns grasps the evaluator predicts succeed, best first."""
    from pathlib import Path

    import gpnet
    from gpnet.evaluate.planners import Observation, make_planner
    from gpnet.model.graspnet6dof.planner import DEFAULT_CHECKPOINT
    from gpnet.render import ViewConfig
    from gpnet.render.run import render_view_cloud

    assert DEFAULT_CHECKPOINT == Path(gpnet.__file__).parent / "checkpoints" / "graspnet6dof.pt"
    assert DEFAULT_CHECKPOINT.is_file(), "the shipped graspnet6dof checkpoint is missing from the package"
    assert DEFAULT_CHECKPOINT.stat().st_size < 30 * 2**20
    box = prepared_bundled("box-s0-000")
    observed = render_view_cloud(box, 0, 0, ViewConfig(width=160, height=120))
    planner = make_planner("graspnet6dof", 500, 0)                       # the default checkpoint
    grasps, timing = planner.plan(Observation("box-s0-000", observed.points, observed.view.camera.position))
    assert len(grasps) > 0 and np.all(np.diff(grasps.scores) <= 0) and np.all(grasps.scores >= 0.5)
    # grasps at the object, not in the air: every centre inside the posed box's bounding box grown by 2 cm
    world = np.asarray(box.mesh.vertices) @ observed.pose[:3, :3].T + observed.pose[:3, 3]
    low, high = world.min(0) - 0.02, world.max(0) + 0.02
    assert np.all((grasps.centres >= low) & (grasps.centres <= high))
