"""``gpnet evaluate``, ``gpnet benchmark-planners`` and ``gpnet view``."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from gpnet.evaluate.topk import TOP_K_RULES
from gpnet.sim.engines import DEFAULT_ENGINE, ENGINES, PROTOCOLS

_TOP_K_RULE_HELP = (f"How many predictions the top k % is: {', '.join(TOP_K_RULES)} (default: gpnet-rule for "
                    "rule-based, gpnet-sim for simulated metrics; see gpnet.evaluate.topk).")
_ENGINE_HELP = f"Physics engine of the simulation: {', '.join(ENGINES)} (mujoco: seed protocol only)."


def _progress(total: int, label: str):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    progress = Progress(TextColumn(label), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), transient=True)
    return progress, total


def _ground_truth(data: Optional[Path], split: Optional[str], ground_truth: Optional[Path], object_ids):
    """The ground-truth source for the evaluated objects (None when there is none)."""
    from gpnet.evaluate.inputs import DatasetGroundTruth, RestrictedGroundTruth
    from gpnet.evaluate.rule import GraspFileGroundTruth

    if ground_truth is not None:
        source, name = GraspFileGroundTruth(ground_truth), str(ground_truth)
    elif data is not None:
        source, name = DatasetGroundTruth(data, split), str(data)
    else:
        return None
    ids = object_ids if object_ids is not None else source.object_ids()
    return RestrictedGroundTruth(source, ids, name)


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
    protocol: str = typer.Option("gpnet", "--protocol", help=f"Simulation protocol: {' or '.join(PROTOCOLS)} "
                                 "(gpnet takes --objects meshes as they are or --data scenes; seed takes --data)."),
    engine: str = typer.Option(DEFAULT_ENGINE, "--engine", help=_ENGINE_HELP),
    check_contacts: bool = typer.Option(False, "--check-contacts", help="Seed protocol: also fail a grasp whose closed "
                                        "fingers miss its own predicted contacts/width (the annotation check)."),
    centre_threshold: float = typer.Option(0.025, help="Rule match: max centre distance (m)."),
    angle_threshold: float = typer.Option(30.0, help="Rule match: max orientation difference (degrees)."),
    no_symmetry: bool = typer.Option(False, "--no-symmetry", help="Rule match: do not treat the 180° twin as the same grasp."),
    top_k: List[float] = typer.Option([10, 30, 50, 100], "--top-k", help="k levels in percent (repeatable)."),
    top_k_rule: Optional[str] = typer.Option(None, "--top-k-rule", help=_TOP_K_RULE_HELP),
    max_sim_grasps: int = typer.Option(0, help="Simulate at most this many top-ranked predictions per object (0 = all)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Write a report folder here (report.md, CSV, PNG plots; "
                                       "an earlier report there is replaced atomically)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace --out even when it is a non-empty folder that "
                                   "is not a report."),
) -> None:
    """Evaluate predicted grasps: rule-based and/or simulated success@k% (and coverage@k%)."""
    from gpnet.errors import InputError
    from gpnet.evaluate.config import RuleConfig, SimEvalConfig
    from gpnet.evaluate.inputs import load_predictions
    from gpnet.evaluate.report import write_report
    from gpnet.evaluate.rule import evaluate_rule
    from gpnet.evaluate.simulation import ProtocolSimulator, evaluate_sim, list_mesh_ids, mesh_targets
    from gpnet.sim import protocol_spec

    if (data is None) == (objects is None):
        raise InputError("give exactly one of --data DATASET or --objects DIR")
    if split is not None:
        from gpnet.data.splits import check_split_name

        if data is None:
            raise InputError("--split chooses objects of a --data DATASET; with --objects every object is evaluated")
        check_split_name(split)
    if not rule and not sim:
        rule = True
    ks = tuple(sorted(top_k))
    rules = {"top_k_rule": top_k_rule} if top_k_rule else {}
    sim_config = SimEvalConfig(protocol=protocol, engine=engine, top_k_percent=ks, max_grasps_per_object=max_sim_grasps,
                               **rules) if sim else None  # a bad --engine/--protocol/--top-k-rule fails first
    rule_config = RuleConfig(centre_threshold=centre_threshold, angle_threshold_deg=angle_threshold,
                             symmetric=not no_symmetry, top_k_percent=ks, **rules) if rule else None
    preds = load_predictions(predictions)
    if out is not None:
        _check_report_folder(out, overwrite)  # after the settings and predictions, before any work
    object_ids = list_mesh_ids(objects) if objects is not None else None
    inputs = {"predictions": str(predictions), "data" if data else "objects": str(data or objects)}
    rule_result = sim_result = None
    if rule:
        if objects is not None and ground_truth is None:
            raise InputError("rule-based evaluation with --objects needs --ground-truth FILE")
        gt = _ground_truth(data, split, ground_truth, object_ids)
        source = str(objects if objects is not None else data)
        rule_result = evaluate_rule(preds, gt, rule_config, source=source)
        if ground_truth is not None:
            inputs["ground_truth"] = str(ground_truth)
        _print_means(f"rule-based, {len(rule_result.objects)} objects", ks,
                     {"success %": rule_result.mean_success().tolist(), "coverage %": rule_result.mean_coverage().tolist()})
        if rule_result.missing_predictions:
            typer.echo(f"{len(rule_result.missing_predictions)} object(s) without predictions (counted as 0): "
                       + ", ".join(rule_result.missing_predictions[:20]))
    if sim:
        if objects is not None:
            if not protocol_spec(protocol).accepts_mesh:
                raise InputError(f"--sim --protocol {protocol} needs --data DATASET (prepared objects at their scene "
                                 "poses), not meshes used as they are")
            targets, ids = mesh_targets(objects), object_ids
        else:
            from gpnet.evaluate.inputs import DatasetGroundTruth

            dataset = DatasetGroundTruth(data, split)
            targets, ids = dataset.sim_target, dataset.object_ids()
        simulator = ProtocolSimulator(targets, protocol, engine, check_contacts=check_contacts)
        progress, total = _progress(len(ids), "simulating")
        with progress:
            task = progress.add_task("sim", total=total)
            sim_result = evaluate_sim(preds, ids, simulator, sim_config, progress=lambda _id: progress.advance(task),
                                      source=str(objects if objects is not None else data))
        _print_means(f"simulated ({protocol} protocol, {engine}), {len(sim_result.objects)} objects", ks,
                     {"sim success %": sim_result.mean_success().tolist()})
    if out is not None:
        extra = None if sim_result is None else (lambda folder: _write_simulated(folder / "simulated.h5", preds,
                                                                                 sim_result))
        report = write_report(out, title="gpnet evaluation", rule=rule_result, sim=sim_result, inputs=inputs,
                              extra=extra)
        typer.echo(f"report: {report}")


def _check_report_folder(out: Path, overwrite: bool) -> None:
    """A report folder (report.md) is replaced; any other non-empty folder only with --overwrite."""
    from gpnet.io.outputs import check_output_folder, holds

    check_output_folder(out, overwrite=overwrite, own=holds("report.md"), what="a gpnet report",
                        hint="pass --overwrite to replace it")


def _write_simulated(path: Path, predictions, sim_result) -> None:
    """The simulated grasps with their ``outcome`` and ``score`` qualities (for ``gpnet view``)."""
    from gpnet.evaluate.rule import rank_predictions
    from gpnet.grasp import write_grasp_sets

    sets, qualities = {}, {}
    for item in sim_result.objects:
        if item.n_predictions:
            ranked = rank_predictions(predictions[item.object_id])[: item.n_predictions]
            sets[item.object_id] = ranked
            qualities[item.object_id] = {"outcome": item.statuses.astype("int64")}
    if sets:
        from gpnet.evaluate.inputs import outcome_names_attrs

        write_grasp_sets(path, sets, qualities, attrs=outcome_names_attrs(sim_result.status_names))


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


def benchmark_planners(
    objects: Path = typer.Option(..., "--objects", help="A folder of meshes <object_id>.obj, used as they are."),
    ground_truth: Optional[Path] = typer.Option(None, "--ground-truth", help="Ground-truth grasp file for success/coverage."),
    observations: Optional[Path] = typer.Option(None, "--observations", help="Precomputed clouds (.npz, <id>/view<k>/points); default: render."),
    views: int = typer.Option(1, help="Rendered views per object (without --observations)."),
    planners: List[str] = typer.Option(["gpnet", "antipodal", "random"], "--planner", help="Planners to run (repeatable)."),
    n_grasps: int = typer.Option(10_000, help="Grasps asked of each planner per observation."),
    checkpoint: Optional[Path] = typer.Option(None, help="GPNet checkpoint (default: the shipped one)."),
    seed: int = typer.Option(0, help="Root seed of views and planners."),
    sim: bool = typer.Option(False, "--sim", help="Also simulate (gpnet protocol)."),
    engine: str = typer.Option(DEFAULT_ENGINE, "--engine", help=_ENGINE_HELP),
    max_sim_grasps: int = typer.Option(100, help="With --sim: top-ranked grasps simulated per observation."),
    out: Optional[Path] = typer.Option(None, "--out", help="Write a report folder here."),
    save_predictions: Optional[Path] = typer.Option(None, "--save-predictions",
                                                    help="Write each planner's grasps (first view per object) to <stem>_<planner>.h5 here."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace --out even when it is a non-empty folder that "
                                   "is not a report."),
) -> None:
    """Time every planner on the same objects and views (seed table 1) and score their grasps."""
    from gpnet.errors import InputError
    from gpnet.evaluate.benchmark import render_observations, run_benchmark
    from gpnet.evaluate.config import BenchmarkConfig, SimEvalConfig
    from gpnet.evaluate.inputs import load_observations
    from gpnet.evaluate.planners import make_planner
    from gpnet.evaluate.report import write_report
    from gpnet.evaluate.simulation import ProtocolSimulator, list_mesh_ids, mesh_targets

    from gpnet.io.outputs import check_output_file
    from gpnet.render.views import check_view_count

    if views < 1:
        raise InputError(f"--views must be >= 1, got {views}")
    config = BenchmarkConfig(planners=tuple(planners), n_grasps=n_grasps, seed=seed)
    sim_config = SimEvalConfig(engine=engine, max_grasps_per_object=max_sim_grasps)  # bad --engine fails now
    if observations is None:
        check_view_count(views, owner="--views")
    if out is not None:
        _check_report_folder(out, overwrite)
    for name in config.planners:
        if save_predictions is not None:
            check_output_file(_prediction_target(save_predictions, name))
    ids = list_mesh_ids(objects)
    if observations is not None:
        obs = load_observations(observations)
        unknown = sorted({o.object_id for o in obs} - set(ids))
        if unknown:
            raise InputError(f"{observations}: observations of objects not in {objects}: {', '.join(unknown[:5])}")
    if "gpnet" in config.planners:
        from gpnet.model.inference import load_model

        load_model(checkpoint)  # fail now, not after the other planners ran (the model is cached)
    if observations is None:
        typer.echo(f"rendering {views} view(s) of {len(ids)} object(s)")
        obs = render_observations(objects, ids, views, seed)
    if not obs:
        raise InputError("no observations to plan on")
    gt = _ground_truth(None, None, ground_truth, sorted({o.object_id for o in obs})) if ground_truth else None
    planner_objs = [make_planner(name, n_grasps, seed, checkpoint) for name in config.planners]
    simulator = ProtocolSimulator(mesh_targets(objects), sim_config.protocol, sim_config.engine) if sim else None
    progress, total = _progress(len(obs) * len(planner_objs), "planning")
    with progress:
        task = progress.add_task("plan", total=total)
        result = run_benchmark(obs, planner_objs, gt, config, simulator, sim_config,
                               progress=lambda _p, _o: progress.advance(task))
    _print_benchmark(result)
    if save_predictions is not None:
        from gpnet.grasp import write_grasp_sets

        for run in result.runs:
            target = _prediction_target(save_predictions, run.name)
            write_grasp_sets(target, run.first_view_predictions())
            typer.echo(f"predictions: {target}")
    if out is not None:
        inputs = {"objects": str(objects), "observations": str(observations) if observations else f"rendered, {views} view(s), seed {seed}"}
        if ground_truth:
            inputs["ground_truth"] = str(ground_truth)
        typer.echo(f"report: {write_report(out, title='gpnet planner benchmark', benchmark=result, inputs=inputs)}")


def _prediction_target(save_predictions: Path, planner: str) -> Path:
    return save_predictions.with_name(f"{save_predictions.stem}_{planner}{save_predictions.suffix or '.h5'}")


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
        raise InputError("give --png FILE and/or --serve")

    if colour_by not in ("score", "outcome"):
        raise InputError(f"--colour-by must be 'score' or 'outcome', got {colour_by!r}")
    if mesh is not None and objects is not None:
        raise InputError("give --mesh FILE or --objects DIR, not both")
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
