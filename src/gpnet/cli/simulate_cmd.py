"""``gpnet simulate``: run grasp files through a physics protocol, report success@k %.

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

from gpnet.errors import GpnetError
from gpnet.evaluate.topk import SIM_TOP_K_RULE, TOP_K_RULES
from gpnet.sim.engines import DEFAULT_ENGINE, ENGINES, PROTOCOLS

TOP_K = (10, 30, 50, 100)


def _mesh_targets(objects: Path, object_ids) -> dict:
    """``{object_id: SimTarget}`` of ``objects/<object_id>.obj`` meshes used as they are."""
    from gpnet.sim import SimTarget

    if not objects.is_dir():
        raise GpnetError(f"--objects {objects}: not a folder")
    paths = {oid: objects / f"{oid}.obj" for oid in object_ids}
    missing = [oid for oid, p in paths.items() if not p.is_file()]
    if missing:
        more = f" (and {len(missing) - 3} more)" if len(missing) > 3 else ""
        raise GpnetError(f"--objects {objects}: no mesh for object(s) {', '.join(missing[:3])}{more} "
                         f"(expected <object_id>.obj)")
    return {oid: SimTarget.from_mesh(path, oid) for oid, path in paths.items()}


POSES = ("auto", "stable", "as-is")


def _prepared_targets(objects: Path, object_ids, scene_seed: int, pose: str = "auto",
                      scene_poses: dict | None = None) -> dict:
    """``{object_id: SimTarget}`` of prepared objects ``objects/<object_id>/``, placed by ``pose``:

    * ``auto``: at the scene pose the grasp file stores with the object's grasps (world-frame
      grasps, e.g. ``gpnet sample``'s), else as ``stable``;
    * ``stable``: at the first stable pose seeded by ``scene_seed`` (found in the worker that
      runs them), the grasps in the object frame moving with it;
    * ``as-is``: standing as the source mesh stood (its own frame is the world frame, the
      grasps in it; e.g. predictions made on a view of the mesh as given).
    """
    from gpnet.sim import SimTarget

    if not objects.is_dir():
        raise GpnetError(f"--objects {objects}: not a folder")
    folders = {oid: objects / oid for oid in object_ids}
    missing = [oid for oid, f in folders.items() if not (f / "object.json").is_file()]
    if missing:
        raise GpnetError(f"--objects {objects}: no prepared object for {', '.join(missing[:3])}"
                         f"{' and more' if len(missing) > 3 else ''} (expected <object_id>/object.json "
                         f"from `gpnet objects prepare`)")
    if pose not in POSES:
        raise GpnetError(f"--pose {pose!r}: use {', '.join(POSES)}")
    targets = {}
    for oid, folder in folders.items():
        if pose == "as-is":
            import numpy as np

            from gpnet.objects import load_prepared

            to_object = np.asarray(load_prepared(folder).metadata["source_to_object"], dtype=np.float64)
            targets[oid] = SimTarget.scene(str(folder), np.linalg.inv(to_object), oid)
        elif pose == "auto" and scene_poses and oid in scene_poses:
            targets[oid] = SimTarget.scene(str(folder), scene_poses[oid], oid)
        else:
            targets[oid] = SimTarget.at_stable_pose(str(folder), scene_seed, oid)
    return targets


def _require_pyarrow(path: Path) -> None:
    try:
        import pyarrow  # noqa: F401
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        raise GpnetError(f"--out {path}: writing Parquet needs pyarrow (pip install pyarrow), or use a .csv name") from None


def write_outcome_table(path: Path, rows: dict[str, list]) -> None:
    """Per-grasp table, CSV or Parquet by extension, written atomically."""
    from gpnet.io.atomic import atomic_path, atomic_write_text

    suffix = path.suffix.lower()
    if suffix == ".parquet":
        _require_pyarrow(path)
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table(rows)
        with atomic_path(path) as tmp:
            pq.write_table(table, str(tmp))
        return
    if suffix != ".csv":
        raise GpnetError(f"--out {path}: unknown table extension {suffix!r} (use .csv or .parquet)")
    import csv
    import io

    names = list(rows)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(names)
    writer.writerows(zip(*(rows[n] for n in names)))
    atomic_write_text(path, buffer.getvalue())


def _print_summary(per_object: dict[str, list[float]], counts: dict[str, int], rule: str) -> None:
    import numpy as np
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"simulation success@k % (top-k rule {rule})")
    table.add_column("object")
    for k in TOP_K:
        table.add_column(f"@{k}%", justify="right")
    for oid, values in per_object.items():
        table.add_row(oid, *(f"{v:.1f}" for v in values))
    if per_object:
        overall = np.nanmean(np.array(list(per_object.values())), axis=0)
        table.add_row("overall (mean)", *(f"{v:.1f}" for v in overall), style="bold")
    console = Console()
    console.print(table)
    console.print("outcomes: " + ", ".join(f"{name} {n}" for name, n in counts.items()))


def simulate(
    grasps_file: Path = typer.Argument(..., metavar="GRASPS", help="Grasp file: GPNet .txt or gpnet .h5 grasp sets."),
    objects: Path = typer.Option(..., "--objects", help="gpnet protocol: folder of <object_id>.obj meshes (used as they are); "
                                                        "seed protocol: folder of prepared objects."),
    protocol: str = typer.Option("gpnet", "--protocol", help=f"Protocol: {' or '.join(PROTOCOLS)} "
                                 "(gpnet: GPNet's public simulator test)."),
    engine: str = typer.Option(DEFAULT_ENGINE, "--engine", help=f"Physics engine: {', '.join(ENGINES)} "
                               "(mujoco: seed protocol only)."),
    jobs: int = typer.Option(1, "--jobs", min=1, help="Worker processes (one world per worker)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Per-grasp outcome table (.csv, or .parquet with pyarrow)."),
    fresh_worlds: bool = typer.Option(False, "--fresh-worlds",
                                      help="gpnet: a new world per grasp, exactly as the original (slower)."),
    gripper: str = typer.Option("gpnet_box", "--gripper", help="seed: the gripper (bundled name or folder)."),
    scene_seed: int = typer.Option(0, "--scene-seed", min=0, help="seed: seeds (>= 0) each object's stable pose and shake."),
    pose: str = typer.Option("auto", "--pose", help="seed: where each object stands: auto (the scene pose the grasp "
                             "file stores, e.g. gpnet sample's; else stable), stable (its first stable pose seeded by "
                             "--scene-seed, grasps in the object frame) or as-is (as the source mesh stood)."),
    top_k_rule: str = typer.Option(SIM_TOP_K_RULE, "--top-k-rule", help=f"How many grasps the top k % is: "
                                   f"{', '.join(TOP_K_RULES)} (gpnet.evaluate.topk)."),
) -> None:
    """Simulate every grasp of GRASPS and print success@10/30/50/100 % per object."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from gpnet.evaluate.topk import check_top_k_rule, success_at_k
    from gpnet.grasp import read_grasp_sets
    from gpnet.sim import GpnetProtocolConfig, TrialBatch, check_choice, protocol_spec, run_batches

    check_choice(engine, protocol)
    check_top_k_rule(top_k_rule)
    if out is not None and out.suffix.lower() not in (".csv", ".parquet"):
        raise GpnetError(f"--out {out}: unknown table extension {out.suffix!r} (use .csv or .parquet)")
    if out is not None and out.suffix.lower() == ".parquet":
        _require_pyarrow(out)  # fail before simulating, not after
    if out is not None:
        from gpnet.io.outputs import check_output_file

        check_output_file(out)
    sets = read_grasp_sets(grasps_file)
    # the protocol's kind of target: meshes used as they are, or prepared objects
    if protocol_spec(protocol).accepts_mesh:
        targets = _mesh_targets(objects, list(sets))
    else:
        from gpnet.grasp import read_scene_poses

        targets = _prepared_targets(objects, list(sets), scene_seed, pose, read_scene_poses(grasps_file))
    config = GpnetProtocolConfig(reuse_world=not fresh_worlds) if protocol == "gpnet" else None  # --fresh-worlds
    batches = {oid: TrialBatch(targets[oid], grasps) for oid, grasps in sets.items()}
    total = sum(len(g) for g in sets.values())
    with Progress(TextColumn("simulating"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TimeRemainingColumn(), transient=True) as bar:
        task = bar.add_task("trials", total=total)
        results = run_batches(batches, protocol, engine, config, gripper=gripper, seed=scene_seed, jobs=jobs,
                              advance=lambda n: bar.advance(task, n))

    per_object = {oid: success_at_k(r.success, TOP_K, top_k_rule).tolist() for oid, r in results.items() if len(r)}
    names = protocol_spec(protocol).names
    counts = {name: sum(int((r.outcome == code).sum()) for r in results.values()) for code, name in sorted(names.items())}
    _print_summary(per_object, counts, top_k_rule)
    if out is not None:
        rows = {"object_id": [], "grasp_index": [], "outcome": [], "outcome_name": []}
        for oid, r in results.items():
            rows["object_id"].extend([oid] * len(r))
            rows["grasp_index"].extend(range(len(r)))
            rows["outcome"].extend(int(v) for v in r.outcome)
            rows["outcome_name"].extend(r.labels)
        write_outcome_table(out, rows)
        typer.echo(f"wrote {out}")


def register(app):
    """Add ``gpnet simulate`` to ``app``."""
    app.command("simulate")(simulate)
