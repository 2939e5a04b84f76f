"""``gpnet demo``: the shipped checkpoint on a bundled object, end to end, offline.

``gpnet demo [--out DIR] [--object-id ID | --all] [--checkpoint FILE]``

1. writes the bundled objects (:func:`gpnet.objects.bundled.bundled_objects`, seed 0: held
   out from the shipped checkpoint's training objects, which use seed 1) to
   ``DIR/sources/`` and prepares the chosen one(s) into ``DIR/objects/<id>/``;
2. puts each at its first stable pose, recentred on the workspace
   (:func:`gpnet.render.run.table_scene_pose`), writes the posed collision parts as
   ``DIR/scenes/<id>.obj`` (the mesh GPNet's simulator and ``gpnet evaluate --objects``
   take as they are) and renders view ``--view`` (:func:`gpnet.render.run.render_view_cloud`);
3. predicts ranked grasps (``DIR/grasps.txt``, GPNet text; ``DIR/grasps.h5``, grasp sets);
4. simulates the best ``--sim-grasps`` of them under the GPNet protocol (and the seed
   protocol with ``--seed-protocol``): ``DIR/simulated.h5`` holds them with their
   ``outcome`` (for ``gpnet view --colour-by outcome``);
5. prints a table (grasps, seconds to predict, simulated success@10/30/50/100 %, top-k
   sets by the original GPNet simulator's rule, :mod:`gpnet.evaluate.topk`) and draws
   ``DIR/grasps.png`` (``DIR/<id>.png`` each with ``--all``): markers coloured by outcome
   on the mesh and on the observed cloud (saved as ``DIR/<id>_cloud.npy``).
   ``DIR/summary.json`` holds the numbers.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

import typer

from gpnet.sim.engines import DEFAULT_ENGINE, ENGINES

TOP_K = (10, 30, 50, 100)
#: Bundled objects written by default: one of each synthetic category.
DEFAULT_COUNT = 7
DEFAULT_OBJECT = "mug-s0-000"
#: What a demo folder holds (module docstring): such a folder is replaced by the next demo.
DEMO_ENTRIES = ("sources", "objects", "scenes", "grasps.txt", "grasps.h5", "simulated.h5", "*.png", "*_cloud.npy",
                "summary.json")


def demo_object(object_id: str, sources: Path, out: Path, *, checkpoint, view: int, seed: int, view_config,
                predict_config, sim_grasps: int, seed_protocol: bool, device: str = "cpu",
                engine: str = DEFAULT_ENGINE) -> dict:
    """One object through the demo (module docstring, steps 1-4); returns its numbers and
    ``grasps``/``points``/``outcome`` arrays for the caller to write."""
    import numpy as np

    from gpnet.errors import InputError
    from gpnet.evaluate.rule import rank_predictions
    from gpnet.evaluate.simulation import ProtocolSimulator, mesh_targets
    from gpnet.evaluate.topk import SIM_TOP_K_RULE, success_at_k
    from gpnet.model.inference import predict
    from gpnet.objects import prepare_object
    from gpnet.objects.urdf import write_posed_parts
    from gpnet.render.run import render_view_cloud, table_scene_pose

    prepared = prepare_object(sources / f"{object_id}.obj", out / "objects", object_id=object_id)
    pose = table_scene_pose(prepared, seed)
    scene_mesh = write_posed_parts(prepared.collision_parts, pose, out / "scenes" / f"{object_id}.obj")
    observed = render_view_cloud(prepared, view, seed, view_config, pose=pose)
    if len(observed.points) == 0:
        raise InputError(f"{object_id}: view {view} sees no object points")
    timings: dict = {}
    start = time.perf_counter()
    grasps = rank_predictions(predict(observed.points, checkpoint=checkpoint, config=predict_config,
                                      device=device, timings=timings,
                                      camera_position=observed.view.camera.position))
    seconds = time.perf_counter() - start
    simulated = grasps[:sim_grasps]
    row = {"object_id": object_id, "n_points": int(len(observed.points)), "n_grasps": int(len(grasps)),
           "predict_s": seconds, "stage_s": {k: float(v) for k, v in timings.items() if not k.startswith("num_")},
           "n_simulated": int(len(simulated)), "scene_pose": pose.tolist(), "scene_mesh": str(scene_mesh),
           "camera_position": np.asarray(observed.view.camera.position).tolist()}
    outcome = np.zeros(0, np.int64)
    if len(simulated):
        start = time.perf_counter()
        simulator = ProtocolSimulator(mesh_targets(out / "scenes"), "gpnet")
        outcome = simulator.simulate(object_id, simulated)
        row["gpnet_sim_s"] = time.perf_counter() - start
        row["gpnet_success"] = success_at_k(outcome == simulator.success_code, TOP_K, SIM_TOP_K_RULE).tolist()
        if seed_protocol:
            from gpnet.sim import SimTarget

            start = time.perf_counter()
            simulator = ProtocolSimulator(lambda _id: SimTarget.scene(prepared, pose, object_id), "seed", engine=engine,
                                          seed=seed)
            seed_outcome = simulator.simulate(object_id, simulated)
            row["seed_sim_s"] = time.perf_counter() - start
            row["seed_success"] = success_at_k(seed_outcome == simulator.success_code, TOP_K,
                                                   SIM_TOP_K_RULE).tolist()
    return {"row": row, "grasps": grasps, "simulated": simulated, "outcome": outcome, "points": observed.points,
            "mesh": (np.asarray(prepared.mesh.vertices) @ pose[:3, :3].T + pose[:3, 3], np.asarray(prepared.mesh.faces))}


def _print_table(rows: list[dict], seed_protocol: bool, sim_grasps: int) -> None:
    """One row per object (and their mean): grasps, seconds to predict, success@k %."""
    import numpy as np
    from rich.console import Console
    from rich.table import Table

    protocols = ["gpnet"] + (["seed"] if seed_protocol else [])
    simulated = max((r["n_simulated"] for r in rows), default=0)
    extra = "; s@k: seed protocol" if seed_protocol else ""
    if simulated:
        title = f"simulated success@k % (gpnet protocol{extra}) among the best {simulated} grasps"
    elif sim_grasps:
        title, protocols = "no grasp to simulate (none scored >= --score-threshold)", []
    else:
        title, protocols = "predictions (no simulation: --sim-grasps 0)", []
    table = Table(title=title)
    table.add_column("object", no_wrap=True)
    for name in ("grasps", "seconds"):
        table.add_column(name, justify="right")
    for protocol in protocols:
        for k in TOP_K:
            table.add_column(f"{'' if protocol == 'gpnet' else 's'}@{k}", justify="right")

    def cells(row):
        out = []
        for protocol in protocols:
            values = row.get(f"{protocol}_success")
            out.extend(f"{v:.0f}" for v in values) if values else out.extend("n/a" for _ in TOP_K)
        return out

    for row in rows:
        table.add_row(row["object_id"], str(row["n_grasps"]), f"{row['predict_s']:.2f}", *cells(row))
    if len(rows) > 1:
        mean = {}
        for protocol in protocols:
            values = [r[f"{protocol}_success"] for r in rows if f"{protocol}_success" in r]
            if values:
                mean[f"{protocol}_success"] = np.mean(values, axis=0).tolist()
        table.add_row("mean", f"{np.mean([r['n_grasps'] for r in rows]):.0f}",
                      f"{np.mean([r['predict_s'] for r in rows]):.2f}", *cells(mean))
    Console(width=max(100, Console().width)).print(table)


def demo(
    out: Path = typer.Option(Path("gpnet-demo"), "--out", help="Output folder (objects, grasps, PNG, summary)."),
    object_id: str = typer.Option(DEFAULT_OBJECT, "--object-id", help="Bundled object to run (see --count)."),
    all_objects: bool = typer.Option(False, "--all", help="Run every one of the --count bundled objects "
                                     "(then `gpnet evaluate --objects OUT/scenes` evaluates them)."),
    count: int = typer.Option(DEFAULT_COUNT, "--count", min=1, help="Bundled objects written (categories cycle: "
                              "box, cylinder, can, bottle, bowl, mug, glass, box, ...)."),
    checkpoint: Optional[Path] = typer.Option(None, "--checkpoint", help="Checkpoint (default: the shipped one)."),
    view: int = typer.Option(0, "--view", help="Index of the rendered view."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the stable pose and the cameras."),
    width: int = typer.Option(320, "--width", min=16, help="Image width (px; the dataset factory's default)."),
    height: int = typer.Option(240, "--height", min=16, help="Image height (px)."),
    sim_grasps: int = typer.Option(100, "--sim-grasps", min=0, help="Best-ranked grasps simulated (0: no simulation)."),
    seed_protocol: bool = typer.Option(False, "--seed-protocol/--no-seed-protocol",
                                       help="Also simulate them under the seed's protocol (slower)."),
    engine: str = typer.Option(DEFAULT_ENGINE, "--engine", help=f"Engine of the seed-protocol simulation ({', '.join(ENGINES)}; "
                               "the GPNet protocol always runs the PyBullet replica)."),
    max_grasps: int = typer.Option(0, "--max-grasps", min=0, help="Keep the best N predictions (0: all)."),
    score_threshold: float = typer.Option(0.2, "--score-threshold", help="Keep predictions whose grasp-classifier "
                                          "score is at least this (method default 0.5)."),
    png: bool = typer.Option(True, "--png/--no-png", help="Draw OUT/<id>.png."),
    device: str = typer.Option("cpu", "--device", help="cpu, cuda or cuda:N."),
    threads: int = typer.Option(0, "--threads", min=0, help="torch CPU threads (0: torch's default)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace --out even when it is a non-empty folder that "
                                   "is not a demo folder (an earlier demo folder is always replaced)."),
) -> None:
    """Run the shipped checkpoint on a held-out bundled object (no download): prepare, render,
    predict, simulate the best grasps, print success@k % and draw them.

    OUT is replaced: an earlier demo folder there is moved aside and deleted once the new one
    is complete (put back if the run fails); a run that fails leaves nothing new behind."""
    import numpy as np

    from gpnet.errors import InputError
    from gpnet.evaluate.inputs import outcome_names_attrs
    from gpnet.sim import check_choice, protocol_spec
    from gpnet.grasp import write_grasp_sets
    from gpnet.io import write_json
    from gpnet.model.inference import PredictConfig, load_model
    from gpnet.objects.bundled import bundled_objects, bundled_plan
    from gpnet.objects.synth import synth_object_id
    from gpnet.render import ViewConfig

    from gpnet.render.views import MAX_VIEWS

    if not 0 <= view < MAX_VIEWS:
        raise InputError(f"--view must be in 0..{MAX_VIEWS - 1}, got {view}")
    check_choice(engine, "seed")
    if threads:
        import torch

        torch.set_num_threads(threads)
    from gpnet.cli.objects_cmd import check_object_count
    from gpnet.io.outputs import made_of, output_folder

    check_object_count(count)
    available = [synth_object_id(category, 0, index) for category, index in bundled_plan(count)]
    ids = available if all_objects else [object_id]
    if not all_objects and object_id not in available:
        raise InputError(f"--object-id {object_id!r} is not among the {count} bundled objects "
                         f"({', '.join(available[:8])}{', ...' if count > 8 else ''}); raise --count?")
    load_model(checkpoint, device)  # a missing checkpoint fails before any work
    view_config = ViewConfig(width=width, height=height)  # bad settings fail before --out is touched
    predict_config = PredictConfig(max_grasps=max_grasps, score_threshold=score_threshold)
    with output_folder(out, overwrite=overwrite, own=made_of(*DEMO_ENTRIES), what="a demo folder",
                       hint="pass --overwrite to replace it", replace=True):
        sources = bundled_objects(out / "sources", count=count, seed=0)
        results = []
        for oid in ids:
            typer.echo(f"{oid}: prepare, stable pose, render view {view}, predict"
                       + (f", simulate {sim_grasps}" if sim_grasps else ""))
            results.append(demo_object(oid, sources, out, checkpoint=checkpoint, view=view, seed=seed,
                                       view_config=view_config, predict_config=predict_config, sim_grasps=sim_grasps,
                                       seed_protocol=seed_protocol, device=device, engine=engine))
        grasps = {r["row"]["object_id"]: r["grasps"] for r in results}
        write_grasp_sets(out / "grasps.txt", grasps)
        write_grasp_sets(out / "grasps.h5", grasps)
        simulated = {r["row"]["object_id"]: r["simulated"] for r in results if len(r["simulated"])}
        if simulated:
            write_grasp_sets(out / "simulated.h5", simulated,
                             {oid: {"outcome": np.asarray(r["outcome"], np.int64)}
                              for r in results if len(r["simulated"]) for oid in [r["row"]["object_id"]]},
                             attrs=outcome_names_attrs(protocol_spec("gpnet").names))
        for r in results:
            oid = r["row"]["object_id"]
            np.save(out / f"{oid}_cloud.npy", r["points"])
            if png:
                from gpnet.viz.markers import outcome_colours, outcome_legend, score_colours
                from gpnet.viz.render_png import render_grasps_png

                if len(r["simulated"]):
                    shown, colours, how = r["simulated"], outcome_colours(r["outcome"]), "simulated outcome"
                    legend = outcome_legend(r["outcome"], protocol_spec("gpnet").names)
                else:
                    shown, colours, how = r["grasps"], score_colours(r["grasps"].scores), "score"
                    legend = None
                picture = out / ("grasps.png" if len(results) == 1 else f"{oid}.png")
                render_grasps_png(picture, shown, colours, mesh=r["mesh"], points=r["points"],
                                  title=f"{oid}: best {min(len(shown), 50)} grasps, coloured by {how}", legend=legend)
                r["row"]["png"] = str(picture)
        rows = [r["row"] for r in results]
        write_json(out / "summary.json", {"checkpoint": str(checkpoint) if checkpoint else "shipped", "view": view,
                                          "seed": seed, "top_k_percent": list(TOP_K), "objects": rows})
        _print_table(rows, seed_protocol, sim_grasps)
        typer.echo(f"grasps: {out / 'grasps.txt'}, {out / 'grasps.h5'}"
                   + (f"; picture(s): {', '.join(r['png'] for r in rows)}" if png else "") + f"; summary: {out / 'summary.json'}")


def register(app: typer.Typer) -> None:
    """Add ``gpnet demo`` to ``app``."""
    app.command("demo")(demo)
