"""``gpnet demo``: the shipped checkpoint on a bundled object, end to end, offline.

``gpnet demo [--out DIR] [--object-id ID | --all] [--checkpoint FILE]``

The library call is :func:`gpnet.demo` (:func:`gpnet.demo_run.demo`; its module docstring
lists the steps and what OUT holds); this command prints a table (grasps, seconds to
predict, simulated success@10/30/50/100 %, top-k sets by the original GPNet simulator's
rule, :mod:`gpnet.evaluate.topk`).  The defaults are the library's (those of
:class:`gpnet.model.inference.PredictConfig` are written here too, since importing it would
load torch on every command; ``tests/test_api.py`` checks that they agree).
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from gpnet.cli.common import OVERWRITE_HINT, UsageError, default
from gpnet.demo_run import TOP_K, VIEW_HEIGHT, VIEW_WIDTH, demo as run_demo
from gpnet.sim.engines import ENGINES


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
    out: Path = typer.Option(Path(default(run_demo, "out")), "--out", help="Output folder (objects, grasps, PNG, summary)."),
    object_id: str = typer.Option(default(run_demo, "object_id"), "--object-id", help="Bundled object to run (see --count)."),
    all_objects: bool = typer.Option(default(run_demo, "all_objects"), "--all", help="Run every one of the --count bundled objects "
                                     "(then `gpnet evaluate --objects OUT/scenes` evaluates them)."),
    count: int = typer.Option(default(run_demo, "count"), "--count", min=1, help="Bundled objects written (categories cycle: "
                              "box, cylinder, can, bottle, bowl, mug, glass, box, ...)."),
    checkpoint: Optional[Path] = typer.Option(None, "--checkpoint", help="Checkpoint (default: the shipped one)."),
    view: int = typer.Option(default(run_demo, "view"), "--view", help="Index of the rendered view."),
    seed: int = typer.Option(default(run_demo, "seed"), "--seed", min=0, help="Seed of the stable pose and the cameras."),
    width: int = typer.Option(VIEW_WIDTH, "--width", min=16, help="Image width (px; the dataset factory's default)."),
    height: int = typer.Option(VIEW_HEIGHT, "--height", min=16, help="Image height (px)."),
    sim_grasps: int = typer.Option(default(run_demo, "sim_grasps"), "--sim-grasps", min=0,
                                    help="Best-ranked grasps simulated (0: no simulation)."),
    seed_protocol: bool = typer.Option(default(run_demo, "seed_protocol"), "--seed-protocol/--no-seed-protocol",
                                       help="Also simulate them under the seed's protocol (slower)."),
    engine: str = typer.Option(default(run_demo, "engine"), "--engine", help=f"Engine of the seed-protocol simulation ({', '.join(ENGINES)}; "
                               "the GPNet protocol always runs the PyBullet replica)."),
    max_grasps: int = typer.Option(0, "--max-grasps", min=0, help="Keep the best N predictions (0: all)."),
    score_threshold: float = typer.Option(0.2, "--score-threshold", help="Keep predictions whose grasp-classifier "
                                          "score is at least this (method default 0.5)."),
    png: bool = typer.Option(default(run_demo, "png"), "--png/--no-png", help="Draw OUT/<id>.png."),
    device: str = typer.Option(default(run_demo, "device"), "--device", help="cpu, cuda or cuda:N."),
    threads: int = typer.Option(default(run_demo, "threads"), "--threads", min=0, help="torch CPU threads (0: torch's default)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace --out even when it is a non-empty folder that "
                                   "is not a demo folder (an earlier demo folder is always replaced)."),
) -> None:
    """Run the shipped checkpoint on a held-out bundled object (no download): prepare, render,
    predict, simulate the best grasps, print success@k % and draw them.

    OUT is replaced: an earlier demo folder there is moved aside and deleted once the new one
    is complete (put back if the run fails); a run that fails leaves nothing new behind."""
    from gpnet.demo_run import check_demo_output, demo as run_demo
    from gpnet.model.inference import PredictConfig
    from gpnet.render import ViewConfig
    from gpnet.render.views import MAX_VIEWS

    if not 0 <= view < MAX_VIEWS:
        raise UsageError(f"--view must be in 0..{MAX_VIEWS - 1}, got {view}")
    view_config = ViewConfig(width=width, height=height)  # bad settings fail before --out is touched
    predict_config = PredictConfig(max_grasps=max_grasps, score_threshold=score_threshold)
    check_demo_output(out, overwrite, hint=OVERWRITE_HINT)

    def announce(oid: str, _index: int, _total: int) -> None:
        typer.echo(f"{oid}: prepare, stable pose, render view {view}, predict"
                   + (f", simulate {sim_grasps}" if sim_grasps else ""))

    result = run_demo(out, object_id=object_id, all_objects=all_objects, count=count, checkpoint=checkpoint, view=view,
                      seed=seed, view_config=view_config, predict_config=predict_config, sim_grasps=sim_grasps,
                      seed_protocol=seed_protocol, engine=engine, png=png, device=device, threads=threads,
                      overwrite=overwrite, on_object=announce)
    rows = result.rows
    _print_table(rows, seed_protocol, sim_grasps)
    typer.echo(f"grasps: {result.files['grasps_txt']}, {result.files['grasps_h5']}"
               + (f"; picture(s): {', '.join(r['png'] for r in rows)}" if png else "")
               + f"; summary: {result.files['summary']}")


def register(app: typer.Typer) -> None:
    """Add ``gpnet demo`` to ``app``."""
    app.command("demo")(demo)
