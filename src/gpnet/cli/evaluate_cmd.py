"""``gpnet evaluate``, ``gpnet benchmark-planners`` and ``gpnet view``.

The library calls are :func:`gpnet.evaluate` (:func:`gpnet.evaluate.run.evaluate`) and
:func:`gpnet.benchmark_planners` (:func:`gpnet.evaluate.run.benchmark_planners`).
"""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from gpnet.cli.common import OVERWRITE_HINT, UsageError, default
from gpnet.evaluate.config import DEFAULT_TOP_K, BenchmarkConfig, RuleConfig, SimEvalConfig
from gpnet.evaluate.run import BENCHMARK_SIM_GRASPS, benchmark_planners as run_planners
from gpnet.evaluate.topk import TOP_K_RULES
from gpnet.sim.engines import ENGINES, PROTOCOLS

_TOP_K_RULE_HELP = (f"How many predictions the top k % is: {', '.join(TOP_K_RULES)} (default: gpnet-rule for "
                    "rule-based, gpnet-sim for simulated metrics; see gpnet.evaluate.topk).")
_ENGINE_HELP = f"Physics engine of the simulation: {', '.join(ENGINES)} (mujoco: seed protocol only)."


def _progress(total: int, label: str):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    progress = Progress(TextColumn(label), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), transient=True)
    return progress, total


def _print_means(title: str, ks, rows: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title)
    table.add_column("metric")
    for k in ks:
        table.add_column(f"@{k:g}%", justify="right")
    for name, values in rows.items():
        table.add_row(name, *("n/a" if v is None or v != v else f"{v:.1f}" for v in values))
    Console().print(table)


def evaluate(
    predictions: Path = typer.Option(..., "--predictions", help="Predicted grasps: GPNet .txt or gpnet .h5 grasp sets."),
    data: Optional[Path] = typer.Option(None, "--data", help="A gpnet dataset folder (ground truth from its records)."),
    split: Optional[str] = typer.Option(None, "--split", help="With --data: evaluate only this split (train/test)."),
    objects: Optional[Path] = typer.Option(None, "--objects", help="A folder of meshes <object_id>.obj, used as they are."),
    ground_truth: Optional[Path] = typer.Option(None, "--ground-truth", help="Ground-truth grasp file (.txt: all positive; .h5: 'success' quality)."),
    rule: bool = typer.Option(False, "--rule", help="Rule-based success/coverage@k% (default when --sim is not given)."),
    sim: bool = typer.Option(False, "--sim", help="Simulation-based success@k%."),
    protocol: str = typer.Option(default(SimEvalConfig, "protocol"), "--protocol", help=f"Simulation protocol: {' or '.join(PROTOCOLS)} "
                                 "(gpnet takes --objects meshes as they are or --data scenes; seed takes --data)."),
    engine: str = typer.Option(default(SimEvalConfig, "engine"), "--engine", help=_ENGINE_HELP),
    check_contacts: bool = typer.Option(False, "--check-contacts", help="Seed protocol: also fail a grasp whose closed "
                                        "fingers miss its own predicted contacts/width (the annotation check)."),
    centre_threshold: float = typer.Option(default(RuleConfig, "centre_threshold"), help="Rule match: max centre distance (m)."),
    angle_threshold: float = typer.Option(default(RuleConfig, "angle_threshold_deg"), help="Rule match: max orientation difference (degrees)."),
    no_symmetry: bool = typer.Option(False, "--no-symmetry", help="Rule match: do not treat the 180° twin as the same grasp."),
    top_k: List[float] = typer.Option(list(DEFAULT_TOP_K), "--top-k", help="k levels in percent (repeatable)."),
    top_k_rule: Optional[str] = typer.Option(None, "--top-k-rule", help=_TOP_K_RULE_HELP),
    max_sim_grasps: int = typer.Option(default(SimEvalConfig, "max_grasps_per_object"),
                                        help="Simulate at most this many top-ranked predictions per object (0 = all)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Write a report folder here (report.md, CSV, PNG plots; "
                                       "an earlier report there is replaced atomically)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace --out even when it is a non-empty folder that "
                                   "is not a report."),
) -> None:
    """Evaluate predicted grasps: rule-based and/or simulated success@k% (and coverage@k%)."""
    from gpnet.evaluate.run import check_report_output, evaluate as evaluate_predictions
    from gpnet.sim import protocol_spec

    if (data is None) == (objects is None):
        raise UsageError("give exactly one of --data DATASET or --objects DIR")
    if split is not None and data is None:
        raise UsageError("--split chooses objects of a --data DATASET; with --objects every object is evaluated")
    if not rule and not sim:
        rule = True
    ks = tuple(sorted(top_k))
    rules = {"top_k_rule": top_k_rule} if top_k_rule else {}
    sim_config = SimEvalConfig(protocol=protocol, engine=engine, top_k_percent=ks, max_grasps_per_object=max_sim_grasps,
                               **rules) if sim else None  # a bad --engine/--protocol/--top-k-rule fails first
    rule_config = RuleConfig(centre_threshold=centre_threshold, angle_threshold_deg=angle_threshold,
                             symmetric=not no_symmetry, top_k_percent=ks, **rules) if rule else None
    if sim and objects is not None and not protocol_spec(protocol).accepts_mesh:
        raise UsageError(f"--sim --protocol {protocol} needs --data DATASET (prepared objects at their scene "
                         "poses), not meshes used as they are")
    if rule and objects is not None and ground_truth is None:
        raise UsageError("rule-based evaluation with --objects needs --ground-truth FILE")
    if out is not None:
        check_report_output(out, overwrite, hint=OVERWRITE_HINT)
    progress, _ = _progress(0, "simulating")
    with progress:
        task = progress.add_task("sim", total=None)
        result = evaluate_predictions(predictions, data=data, objects=objects, split=split, ground_truth=ground_truth,
                                      rule=rule_config or False, sim=sim_config or False, check_contacts=check_contacts,
                                      out=out, overwrite=overwrite,
                                      progress=lambda done, total: progress.update(task, completed=done, total=total))
    if result.rule is not None:
        _print_means(f"rule-based, {len(result.rule.objects)} objects", ks,
                     {"success %": result.rule.mean_success().tolist(), "coverage %": result.rule.mean_coverage().tolist()})
        if result.rule.missing_predictions:
            typer.echo(f"{len(result.rule.missing_predictions)} object(s) without predictions (counted as 0): "
                       + ", ".join(result.rule.missing_predictions[:20]))
    if result.sim is not None:
        _print_means(f"simulated ({protocol} protocol, {engine}), {len(result.sim.objects)} objects", ks,
                     {"sim success %": result.sim.mean_success().tolist()})
    if result.report is not None:
        typer.echo(f"report: {result.report}")


def _print_benchmark(result) -> None:
    """Two narrow tables (timings; metrics per k) that fit a terminal."""
    from rich.console import Console
    from rich.table import Table

    console = Console()
    timing = Table(title="planner timings (wall-clock s per observation, after the warm-up call)")
    for name in ("planner", "observations", "grasps/obs", "s/obs", "s per 10k", "warm-up s"):
        timing.add_column(name, justify="left" if name == "planner" else "right")
    rows = result.table()
    for r in rows:
        timing.add_row(r["planner"], str(r["observations"]), f"{r['mean_grasps']:.0f}", f"{r['mean_s']:.2f}",
                       f"{r['seconds_per_10k']:.2f}", f"{r['warmup_s']:.2f}")
    console.print(timing)
    metrics = {(r["planner"], label): r[key] for r in rows
               for key, label in (("success", "success %"), ("coverage", "coverage %"), ("sim_success", "sim success %"))
               if key in r}
    if metrics:
        _print_means("planner metrics", result.config.rule.top_k_percent,
                     {f"{p}: {label}": values for (p, label), values in metrics.items()})


def _print_table1(result) -> None:
    """The seed's table 1 next to ours (times; success and coverage are in the tables above)."""
    from rich.console import Console
    from rich.table import Table

    _, rows = result.table1_rows()
    threads = f"{result.cpu_threads} thr" if result.cpu_threads else "CPU"
    table = Table(title="table 1: s to produce and score 10k grasps per object, seed vs ours")
    for name in ("planner", "seed", "seed s/10k", f"CPU ({threads}) s/10k", "GPU s/10k", "grasps/obs"):
        table.add_column(name, justify="left" if name in ("planner", "seed") else "right")
    for planner, method, seed_time, cpu, gpu, grasps, *_ in rows:
        table.add_row(planner, method, seed_time, *("n/a" if v is None or v != v else f"{v:.2f}" for v in (cpu, gpu)),
                      f"{grasps:.0f}")
    Console().print(table)


def benchmark_planners(
    objects: Path = typer.Option(..., "--objects", help="A folder of meshes <object_id>.obj, used as they are."),
    ground_truth: Optional[Path] = typer.Option(None, "--ground-truth", help="Ground-truth grasp file for success/coverage."),
    observations: Optional[Path] = typer.Option(None, "--observations", help="Precomputed clouds (.npz, <id>/view<k>/points); default: render."),
    views: int = typer.Option(default(run_planners, "views"), help="Rendered views per object (without --observations)."),
    planners: List[str] = typer.Option(list(default(BenchmarkConfig, "planners")), "--planner",
                                       help="Planners to run (repeatable): gpnet, graspnet6dof, antipodal, random."),
    n_grasps: int = typer.Option(default(BenchmarkConfig, "n_grasps"), help="Grasps asked of each planner per observation."),
    checkpoint: Optional[Path] = typer.Option(None, help="GPNet checkpoint (default: the shipped one)."),
    graspnet6dof_checkpoint: Optional[Path] = typer.Option(None, "--graspnet6dof-checkpoint",
                                                           help="Checkpoint of the graspnet6dof planner (default: the "
                                                           "shipped one; `gpnet train --model graspnet6dof` makes one)."),
    table1: bool = typer.Option(False, "--table1", help="The seed's table 1 in one run: antipodal (GPD-like), "
                                "graspnet6dof and gpnet (--planner is ignored) timed producing and scoring --n-grasps "
                                "grasps per observation on one CPU thread after a warm-up call (and on the GPU when "
                                "there is one), printed next to the seed's figures and written to the report."),
    seed: int = typer.Option(default(BenchmarkConfig, "seed"), help="Root seed of views and planners."),
    sim: bool = typer.Option(False, "--sim", help="Also simulate (gpnet protocol)."),
    engine: str = typer.Option(default(SimEvalConfig, "engine"), "--engine", help=_ENGINE_HELP),
    max_sim_grasps: int = typer.Option(BENCHMARK_SIM_GRASPS, help="With --sim: top-ranked grasps simulated per observation."),
    out: Optional[Path] = typer.Option(None, "--out", help="Write a report folder here."),
    save_predictions: Optional[Path] = typer.Option(None, "--save-predictions",
                                                    help="Write each planner's grasps (first view per object) to <stem>_<planner>.h5 here."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace --out even when it is a non-empty folder that "
                                   "is not a report."),
) -> None:
    """Time every planner on the same objects and views (seed table 1) and score their grasps."""
    from gpnet.evaluate.run import check_report_output, prediction_file
    from gpnet.render.views import check_view_count

    if views < 1:
        raise UsageError(f"--views must be >= 1, got {views}")
    config = BenchmarkConfig(planners=tuple(planners), n_grasps=n_grasps, seed=seed)
    sim_config = SimEvalConfig(engine=engine, max_grasps_per_object=max_sim_grasps)  # bad --engine fails now
    if observations is None:
        check_view_count(views, owner="--views")
    if out is not None:
        check_report_output(out, overwrite, hint=OVERWRITE_HINT)
    progress, _ = _progress(0, "planning")
    with progress:
        task = progress.add_task("plan", total=None)

        def advance(stage: str, done: int, total: int) -> None:
            if stage == "rendering":
                progress.console.print(f"rendering {views} view(s) of {total // views} object(s)")
            else:
                progress.update(task, completed=done, total=total)

        result = run_planners(objects, config, ground_truth=ground_truth, observations=observations, views=views,
                              checkpoint=checkpoint, sim=sim_config if sim else False, out=out,
                              save_predictions=save_predictions, overwrite=overwrite, progress=advance,
                              table1=table1, graspnet6dof_checkpoint=graspnet6dof_checkpoint)
    _print_benchmark(result)
    if result.table1:
        _print_table1(result)
    if save_predictions is not None:
        for run in result.runs:
            typer.echo(f"predictions: {prediction_file(save_predictions, run.name)}")
    if out is not None:
        typer.echo(f"report: {Path(out) / 'report.md'}")


def view(
    grasps_file: Path = typer.Option(..., "--grasps", help="Grasp file (.txt or .h5) to show."),
    object_id: Optional[str] = typer.Option(None, "--object", help="Object id in the file (default: the first)."),
    mesh: Optional[Path] = typer.Option(None, "--mesh", help="The object's mesh file."),
    objects: Optional[Path] = typer.Option(None, "--objects", help="A folder of meshes; <object_id>.obj is used."),
    points: Optional[Path] = typer.Option(None, "--points", help="Observed point cloud (.npy, .npz, .txt)."),
    colour_by: str = typer.Option("score", "--colour-by", help="score, or outcome (the file's 'outcome' quality)."),
    max_grasps: int = typer.Option(50, min=0, help="Best-ranked grasps drawn."),
    png: Optional[Path] = typer.Option(None, "--png", help="Write an offscreen PNG here."),
    serve: bool = typer.Option(False, "--serve", help="Serve the interactive viewer (viser) until Ctrl-C."),
    host: str = typer.Option("127.0.0.1", help="Viewer host (localhost by default)."),
    port: int = typer.Option(8080, min=0, max=65535, help="Viewer port (0: any free port)."),
) -> None:
    """Show grasps (markers coloured by score or outcome) on the mesh and the observed cloud."""
    import numpy as np

    from gpnet.errors import InputError
    from gpnet.evaluate.inputs import load_predictions, read_outcome_names, read_quality
    from gpnet.io.clouds import read_cloud
    from gpnet.evaluate.rule import rank_predictions
    from gpnet.evaluate.simulation import find_mesh
    from gpnet.viz.markers import outcome_colours, outcome_legend, score_colours
    from gpnet.viz.render_png import load_mesh_arrays, render_grasps_png

    if not png and not serve:
        raise UsageError("give --png FILE and/or --serve")

    if colour_by not in ("score", "outcome"):
        raise UsageError(f"--colour-by must be 'score' or 'outcome', got {colour_by!r}")
    if mesh is not None and objects is not None:
        raise UsageError("give --mesh FILE or --objects DIR, not both")
    sets = load_predictions(grasps_file)
    object_id = object_id or next(iter(sets))
    if object_id not in sets:
        raise InputError(f"{grasps_file}: no object {object_id!r} (has {', '.join(list(sets)[:5])})")
    grasps = sets[object_id]
    legend = None
    if colour_by == "outcome":
        outcome = read_quality(grasps_file, "outcome").get(object_id)
        if outcome is None or outcome.shape != (len(grasps),):
            raise InputError(f"{grasps_file}: no 'outcome' quality for {object_id!r} (evaluate --sim --out writes one)")
        # file order: a simulated file is stored ranked, and the outcomes follow it
        shown = grasps[:max_grasps]
        colours = outcome_colours(np.asarray(outcome))[:max_grasps]
        legend = outcome_legend(np.asarray(outcome)[:max_grasps], read_outcome_names(grasps_file))
    else:
        shown = rank_predictions(grasps)[:max_grasps]
        colours = score_colours(shown.scores)
    mesh_path = mesh if mesh is not None else (find_mesh(objects, object_id) if objects is not None else None)
    mesh_arrays = load_mesh_arrays(mesh_path) if mesh_path is not None else None
    cloud = read_cloud(points) if points is not None else None
    if png:
        from gpnet.io.outputs import check_output_file

        check_output_file(png)  # after the inputs are read, before drawing
    if mesh_arrays is None and cloud is None:
        typer.echo("note: no --mesh/--objects/--points given; drawing the grasps alone")
    if png:
        render_grasps_png(png, shown, colours, mesh=mesh_arrays, points=cloud, title=f"{object_id} ({colour_by})",
                          max_grasps=max_grasps, legend=legend)
        typer.echo(f"wrote {png}")
    if serve:
        from gpnet.viz.web import serve_viewer

        server = serve_viewer(shown, colours, mesh=mesh_arrays, points=cloud, host=host, port=port,
                              initial_grasps=max_grasps)
        typer.echo(f"viewer on http://{host}:{server.get_port()} (Ctrl-C to stop)")
        try:
            server.sleep_forever()
        except KeyboardInterrupt:
            server.stop()


def register(app):
    """Add this stage's commands to ``app``."""
    app.command("evaluate")(evaluate)
    app.command("benchmark-planners")(benchmark_planners)
    app.command("view")(view)
