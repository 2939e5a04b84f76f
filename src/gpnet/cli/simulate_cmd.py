"""``gpnet simulate``: run grasp files through a physics protocol, report success@k %.

The library call is :func:`gpnet.simulate` (:func:`gpnet.sim.files.simulate_grasps`).

``gpnet simulate GRASPS --objects DIR [--protocol gpnet|seed] [--engine pybullet|mujoco] [--jobs N] [--out TABLE]``

* GRASPS: GPNet pose text (``.txt``) or gpnet grasp sets (``.h5``); grasps are taken in
  file order, which is score order (best first).
* ``--protocol gpnet`` (default): GPNet's public simulator test
  (:mod:`gpnet.sim.gpnet_protocol`) on ``DIR/<object_id>.obj`` meshes used as they are.
* ``--protocol seed``: the seed's annotation protocol (:mod:`gpnet.sim.seed_protocol`) on
  prepared objects ``DIR/<object_id>/`` (``gpnet objects prepare``), placed by ``--pose``:
  at the scene pose the grasp file stores with an object's grasps (``gpnet sample`` writes
  it; the grasps are then in that scene's world frame), else at its first stable pose
  seeded by ``--scene-seed`` with the grasps in the object frame moving with it
  (``--pose stable`` always does this), or standing as the source mesh stood
  (``--pose as-is``: e.g. predictions made on a view of the mesh as given).
* ``--engine``: the physics engine (:data:`gpnet.sim.ENGINES`; ``mujoco`` runs the seed
  protocol only).
* ``--jobs N``: a pool of N worker processes (:func:`gpnet.sim.run_batches`: work units
  that make the outcomes independent of N; ``--fresh-worlds``: a new world per grasp,
  exactly as the original).
* ``--out TABLE``: one row per grasp (``object_id, grasp_index, outcome, outcome_name``),
  CSV, or Parquet when TABLE ends in ``.parquet`` (needs pyarrow).

success@k % of an object = share of successes among its first ``n_k`` grasps, ``n_k`` by
``--top-k-rule`` (default ``gpnet-sim``, the original simulator's; see
:mod:`gpnet.evaluate.topk`); "overall" is the mean over objects.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from gpnet.cli.common import default
from gpnet.evaluate.topk import TOP_K_RULES
from gpnet.sim.engines import ENGINES, PROTOCOLS
from gpnet.sim.files import simulate_grasps

def _print_summary(result) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"simulation success@k % (top-k rule {result.top_k_rule})")
    table.add_column("object")
    for k in result.top_k:
        table.add_column(f"@{k}%", justify="right")
    for oid, values in result.success.items():
        table.add_row(oid, *(f"{v:.1f}" for v in values))
    if result.success:
        table.add_row("overall (mean)", *(f"{v:.1f}" for v in result.mean_success), style="bold")
    console = Console()
    console.print(table)
    console.print("outcomes: " + ", ".join(f"{name} {n}" for name, n in result.counts.items()))


def simulate(
    grasps_file: Path = typer.Argument(..., metavar="GRASPS", help="Grasp file: GPNet .txt or gpnet .h5 grasp sets."),
    objects: Path = typer.Option(..., "--objects", help="gpnet protocol: folder of <object_id>.obj meshes (used as they are); "
                                                        "seed protocol: folder of prepared objects."),
    protocol: str = typer.Option(default(simulate_grasps, "protocol"), "--protocol", help=f"Protocol: {' or '.join(PROTOCOLS)} "
                                 "(gpnet: GPNet's public simulator test)."),
    engine: str = typer.Option(default(simulate_grasps, "engine"), "--engine", help=f"Physics engine: {', '.join(ENGINES)} "
                               "(mujoco: seed protocol only)."),
    jobs: int = typer.Option(default(simulate_grasps, "jobs"), "--jobs", min=1, help="Worker processes (one world per worker)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Per-grasp outcome table (.csv, or .parquet with pyarrow)."),
    fresh_worlds: bool = typer.Option(default(simulate_grasps, "fresh_worlds"), "--fresh-worlds",
                                      help="gpnet: a new world per grasp, exactly as the original (slower)."),
    gripper: str = typer.Option(default(simulate_grasps, "gripper"), "--gripper", help="seed: the gripper (bundled name or folder)."),
    scene_seed: int = typer.Option(default(simulate_grasps, "scene_seed"), "--scene-seed", min=0,
                                   help="seed: seeds (>= 0) each object's stable pose and shake."),
    pose: str = typer.Option(default(simulate_grasps, "pose"), "--pose", help="seed: where each object stands: auto (the scene pose the grasp "
                             "file stores, e.g. gpnet sample's; else stable), stable (its first stable pose seeded by "
                             "--scene-seed, grasps in the object frame) or as-is (as the source mesh stood)."),
    top_k_rule: str = typer.Option(default(simulate_grasps, "top_k_rule"), "--top-k-rule", help=f"How many grasps the top k % is: "
                                   f"{', '.join(TOP_K_RULES)} (gpnet.evaluate.topk)."),
) -> None:
    """Simulate every grasp of GRASPS and print success@10/30/50/100 % per object."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    with Progress(TextColumn("simulating"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TimeRemainingColumn(), transient=True) as bar:
        task = bar.add_task("trials", total=None)
        result = simulate_grasps(grasps_file, objects, protocol=protocol, engine=engine, jobs=jobs, out=out,
                                 fresh_worlds=fresh_worlds, gripper=gripper, scene_seed=scene_seed, pose=pose,
                                 top_k_rule=top_k_rule, progress=lambda done, total: bar.update(task, completed=done, total=total))
    _print_summary(result)
    if out is not None:
        typer.echo(f"wrote {out}")


def register(app):
    """Add ``gpnet simulate`` to ``app``."""
    app.command("simulate")(simulate)
