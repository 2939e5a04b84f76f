"""``gpnet simulate``: run grasp files through a physics protocol, report success@k %.

``gpnet simulate GRASPS --objects DIR [--protocol gpnet|seed] [--jobs N] [--out TABLE]``

* GRASPS: GPNet pose text (``.txt``) or gpnet grasp sets (``.h5``); grasps are taken in
  file order, which is score order (best first).
* ``--protocol gpnet`` (default): GPNet's public simulator test
  (:mod:`gpnet.sim.gpnet_protocol`) on ``DIR/<object_id>.obj`` meshes used as they are.
* ``--protocol seed``: the seed's annotation protocol (:mod:`gpnet.sim.seed_protocol`) on
  prepared objects ``DIR/<object_id>/`` (``gpnet objects prepare``).  The grasps are in
  the object frame; each object is dropped to its first stable pose seeded by
  ``--scene-seed`` and the grasps move with it.
* ``--jobs N``: a pool of N worker processes; each work unit is one run of 32 grasps of an
  object sharing a world (``--fresh-worlds``: a new world per grasp, exactly as the
  original), so the outcomes do not depend on N.
* ``--out TABLE``: one row per grasp (``object_id, grasp_index, outcome, outcome_name``),
  CSV, or Parquet when TABLE ends in ``.parquet`` (needs pyarrow).

success@k % of an object = share of successes among its first ``ceil(k / 100 · N)`` grasps
(the rule of :func:`gpnet.evaluate.rule.top_k_counts`); "overall" is the mean over objects.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Optional

import typer

from gpnet.errors import GpnetError

TOP_K = (10, 30, 50, 100)

_WORKER_OBJECTS: dict = {}  # per worker process: (mesh path, mass per volume) -> GpnetObject


def _gpnet_chunk(mesh_path: str, grasps, config_json: str):
    """Worker: one run of ``trials_per_world`` grasps (a world of its own, so the results
    do not depend on which worker runs which chunk)."""
    from gpnet.sim.gpnet_protocol import GpnetProtocolConfig, load_gpnet_object, simulate_gpnet

    config = GpnetProtocolConfig.from_json(config_json)
    key = (mesh_path, config.mass_per_volume)
    if key not in _WORKER_OBJECTS:
        _WORKER_OBJECTS.clear()
        _WORKER_OBJECTS[key] = load_gpnet_object(mesh_path, config.mass_per_volume)
    return simulate_gpnet(mesh_path, grasps, config, gpnet_object=_WORKER_OBJECTS[key])


def _pool_context():
    """Fork where it exists (workers start in milliseconds; the parent holds no pybullet
    client, and DIRECT clients run no threads), spawn elsewhere."""
    import multiprocessing

    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else "spawn")


def _mesh_paths(objects: Path, object_ids) -> dict[str, Path]:
    if not objects.is_dir():
        raise GpnetError(f"--objects {objects}: not a folder")
    paths = {oid: objects / f"{oid}.obj" for oid in object_ids}
    missing = [oid for oid, p in paths.items() if not p.is_file()]
    if missing:
        more = f" (and {len(missing) - 3} more)" if len(missing) > 3 else ""
        raise GpnetError(f"--objects {objects}: no mesh for object(s) {', '.join(missing[:3])}{more} "
                         f"(expected <object_id>.obj)")
    return paths


def run_gpnet(sets: dict, objects: Path, jobs: int, config=None, advance=None) -> dict:
    """``{object_id: GpnetTrialResults}`` for every object of ``sets`` (file order kept)."""
    from gpnet.sim.gpnet_protocol import GpnetProtocolConfig, GpnetTrialResults, simulate_gpnet

    config = config or GpnetProtocolConfig()
    meshes = _mesh_paths(objects, list(sets))
    if jobs <= 1:
        out = {}
        for oid, grasps in sets.items():
            done = [0]

            def tick(k, done=done):
                if advance is not None:
                    advance(k - done[0])
                done[0] = k

            out[oid] = simulate_gpnet(meshes[oid], grasps, config, progress=tick)
        return out

    import concurrent.futures as futures

    # work units aligned to the protocol's runs of trials per world: results do not depend on jobs
    chunk = config.trials_per_world
    units = [(oid, start) for oid, grasps in sets.items() for start in range(0, len(grasps), chunk)]
    parts: dict[tuple[str, int], object] = {}
    with futures.ProcessPoolExecutor(max_workers=jobs, mp_context=_pool_context()) as pool:
        pending = {pool.submit(_gpnet_chunk, str(meshes[oid]), sets[oid][start:start + chunk], config.to_json()):
                   (oid, start) for oid, start in units}
        try:
            for future in futures.as_completed(pending):
                unit = pending[future]
                parts[unit] = future.result()
                if advance is not None:
                    advance(len(parts[unit]))
        except BaseException:
            for future in pending:
                future.cancel()
            raise
    return {oid: GpnetTrialResults.concatenate([parts[(oid, s)] for s in range(0, len(g), chunk)])
            for oid, g in sets.items()}


def _seed_object(folder: str, grasps, gripper_name: str, scene_seed: int):
    """Worker: the seed protocol on one prepared object at its first seeded stable pose."""
    from gpnet.gripper import load_gripper
    from gpnet.objects.prepare import load_prepared
    from gpnet.sim import find_stable_poses, simulate_seed

    prepared = load_prepared(folder)
    pose = find_stable_poses(prepared, 1, seed=scene_seed)[0]
    return simulate_seed(prepared, pose, grasps.transformed(pose), load_gripper(gripper_name), seed=scene_seed)


def run_seed(sets: dict, objects: Path, jobs: int, gripper: str, scene_seed: int, advance=None) -> dict:
    """``{object_id: TrialResults}``: the seed protocol, one work unit per object (its shake
    direction is seeded once per object, so results do not depend on ``jobs``)."""
    if not objects.is_dir():
        raise GpnetError(f"--objects {objects}: not a folder")
    folders = {oid: objects / oid for oid in sets}
    missing = [oid for oid, f in folders.items() if not (f / "object.json").is_file()]
    if missing:
        raise GpnetError(f"--objects {objects}: no prepared object for {', '.join(missing[:3])}"
                         f"{' and more' if len(missing) > 3 else ''} (expected <object_id>/object.json "
                         f"from `gpnet objects prepare`)")
    if jobs <= 1:
        out = {}
        for oid, grasps in sets.items():
            out[oid] = _seed_object(str(folders[oid]), grasps, gripper, scene_seed)
            if advance is not None:
                advance(len(grasps))
        return out
    import concurrent.futures as futures

    out = {}
    with futures.ProcessPoolExecutor(max_workers=jobs, mp_context=_pool_context()) as pool:
        pending = {pool.submit(_seed_object, str(folders[oid]), g, gripper, scene_seed): oid for oid, g in sets.items()}
        for future in futures.as_completed(pending):
            oid = pending[future]
            out[oid] = future.result()
            if advance is not None:
                advance(len(sets[oid]))
    return {oid: out[oid] for oid in sets}


def success_at_k(success, ks=TOP_K) -> list[float]:
    """Percent successes among the first ``ceil(k/100 · N)`` entries of ``success`` (N > 0)."""
    import numpy as np

    from gpnet.evaluate.rule import top_k_counts

    success = np.asarray(success, dtype=bool)
    if len(success) == 0:
        return [math.nan] * len(ks)
    return [100.0 * float(success[:n].mean()) for n in top_k_counts(len(success), ks)]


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


def _print_summary(per_object: dict[str, list[float]], counts: dict[str, int]) -> None:
    import numpy as np
    from rich.console import Console
    from rich.table import Table

    table = Table(title="simulation success@k %")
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
    protocol: str = typer.Option("gpnet", "--protocol", help="gpnet (GPNet's public simulator test) or seed."),
    jobs: int = typer.Option(1, "--jobs", min=1, help="Worker processes (one world per worker)."),
    out: Optional[Path] = typer.Option(None, "--out", help="Per-grasp outcome table (.csv, or .parquet with pyarrow)."),
    fresh_worlds: bool = typer.Option(False, "--fresh-worlds",
                                      help="gpnet: a new world per grasp, exactly as the original (slower)."),
    gripper: str = typer.Option("gpnet_box", "--gripper", help="seed: the gripper (bundled name or folder)."),
    scene_seed: int = typer.Option(0, "--scene-seed", help="seed: seeds each object's stable pose and shake."),
) -> None:
    """Simulate every grasp of GRASPS and print success@10/30/50/100 % per object."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from gpnet.grasp import read_grasp_sets

    if protocol not in ("gpnet", "seed"):
        raise GpnetError(f"--protocol {protocol!r}: use gpnet or seed")
    if out is not None and out.suffix.lower() not in (".csv", ".parquet"):
        raise GpnetError(f"--out {out}: unknown table extension {out.suffix!r} (use .csv or .parquet)")
    if out is not None and out.suffix.lower() == ".parquet":
        _require_pyarrow(out)  # fail before simulating, not after
    sets = read_grasp_sets(grasps_file)
    total = sum(len(g) for g in sets.values())
    with Progress(TextColumn("simulating"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TimeRemainingColumn(), transient=True) as bar:
        task = bar.add_task("trials", total=total)
        advance = lambda n: bar.advance(task, n)  # noqa: E731
        if protocol == "gpnet":
            from gpnet.sim.gpnet_protocol import GpnetProtocolConfig, GpnetStatus

            results = run_gpnet(sets, objects, jobs, GpnetProtocolConfig(reuse_world=not fresh_worlds), advance)
            codes = {oid: r.status for oid, r in results.items()}
            names, success_code = {int(s): s.label for s in GpnetStatus}, int(GpnetStatus.SUCCESS)
        else:
            try:
                from gpnet.sim.outcomes import Outcome
            except ImportError as exc:
                raise GpnetError(f"--protocol seed is not available ({exc})") from None
            results = run_seed(sets, objects, jobs, gripper, scene_seed, advance)
            codes = {oid: r.outcome for oid, r in results.items()}
            names, success_code = {int(o): o.label for o in Outcome}, int(Outcome.SUCCESS)

    per_object = {oid: success_at_k(c == success_code) for oid, c in codes.items() if len(c)}
    counts = {name: sum(int((c == code).sum()) for c in codes.values()) for code, name in sorted(names.items())}
    _print_summary(per_object, counts)
    if out is not None:
        rows = {"object_id": [], "grasp_index": [], "outcome": [], "outcome_name": []}
        for oid, c in codes.items():
            rows["object_id"].extend([oid] * len(c))
            rows["grasp_index"].extend(range(len(c)))
            rows["outcome"].extend(int(v) for v in c)
            rows["outcome_name"].extend(names.get(int(v), "unknown") for v in c)
        write_outcome_table(out, rows)
        typer.echo(f"wrote {out}")


def register(app):
    """Add ``gpnet simulate`` to ``app``."""
    app.command("simulate")(simulate)
