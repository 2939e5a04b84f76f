"""``gpnet generate`` and ``gpnet dataset ...``: the dataset factory's CLI."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from gpnet.cli.common import OVERWRITE_HINT, UsageError, default
from gpnet.data.generate import generate as generate_dataset
from gpnet.errors import GpnetError
from gpnet.sim.engines import ENGINES, PROTOCOLS

dataset_app = typer.Typer(help="Inspect, export and import grasp datasets.", no_args_is_help=True)


def generate(
    out: Path = typer.Option(..., "--out", help="Dataset folder to create or resume."),
    objects: Optional[list[Path]] = typer.Option(None, "--objects", help="Mesh files or folders (default: the bundled synthetic objects)."),
    preset: str = typer.Option("default", help="Config preset: default (laptop) or paper (~100k candidates/object)."),
    config_file: Optional[Path] = typer.Option(None, "--config", help="A GenerateConfig JSON (overrides --preset)."),
    scenes: Optional[int] = typer.Option(None, help="Stable poses (scenes) per object."),
    views: Optional[int] = typer.Option(None, help="Rendered views per scene."),
    pairs: Optional[int] = typer.Option(None, help="Antipodal contact pairs per scene."),
    pitches: Optional[int] = typer.Option(None, help="Pitches sampled per contact pair."),
    protocol: Optional[str] = typer.Option(None, help=f"Physics protocol: {' or '.join(PROTOCOLS)}."),
    engine: Optional[str] = typer.Option(None, help=f"Physics engine: {', '.join(ENGINES)} (mujoco: seed protocol only)."),
    seed: Optional[int] = typer.Option(None, help="Master seed."),
    renderer: Optional[str] = typer.Option(None, help="Renderer of the views: pybullet (default) or blender "
                                           "(Cycles on the CPU; needs the Blender Python, see the README)."),
    jobs: int = typer.Option(default(generate_dataset, "jobs"), help="Worker processes (or Ray CPUs)."),
    backend: str = typer.Option(default(generate_dataset, "backend"), help="local (process pool) or ray."),
    ray_address: Optional[str] = typer.Option(None, help="Address of a running Ray cluster (with --backend ray)."),
    bundled_count: int = typer.Option(default(generate_dataset, "bundled_count"), min=1,
                                       help="Number of bundled synthetic objects when --objects is not given."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Start --out afresh: replace the dataset (or any other "
                                   "non-empty folder) there instead of resuming it."),
) -> None:
    """Meshes in, a grasp dataset out: prepare, stable poses, candidates, scores, trials, clean-up, views.

    A dataset folder made by an earlier run is resumed (objects already done are kept); a
    non-empty folder that is not a gpnet dataset is refused unless --overwrite.  A run that
    fails before any object is written leaves no folder behind."""
    from gpnet.data.config import ExecutionOptions, GenerateConfig, preset as make_preset
    from gpnet.data.generate import check_dataset_output

    try:
        config = GenerateConfig.from_json(config_file.read_text(encoding="utf-8")) if config_file else make_preset(preset)
    except (OSError, ValueError) as exc:  # ConfigError and UnicodeDecodeError are ValueErrors
        raise GpnetError(f"cannot use config: {exc}") from None
    changes = {k: v for k, v in {"scenes_per_object": scenes, "views_per_scene": views, "protocol": protocol,
                                 "engine": engine, "seed": seed}.items() if v is not None}
    sampling = {k: v for k, v in {"n_pairs": pairs, "pitches": pitches}.items() if v is not None}
    if sampling:
        changes["sampling"] = config.sampling.replace(**sampling)
    if renderer is not None:
        from gpnet.render.backends import renderer_spec

        changes["render"] = config.render.replace(backend=renderer_spec(renderer).config_name)
    config = config.replace(**changes)
    if config.render.backend != "tiny":
        from gpnet.render.backends import check_renderer

        check_renderer(config.render.backend)  # e.g. Blender not set up: one line now, not one per object
    ExecutionOptions(jobs=jobs, backend=backend, ray_address=ray_address)  # a bad --jobs/--backend fails now
    if not objects:
        from gpnet.objects.run import check_object_count

        check_object_count(bundled_count, "--bundled-count")
    else:
        from gpnet.data.factory import find_meshes

        find_meshes(objects)  # a missing or empty input fails before --out is looked at
    check_dataset_output(out, overwrite, hint=OVERWRITE_HINT)
    _generate(generate_dataset, out, objects or None, config, jobs=jobs, backend=backend, ray_address=ray_address,
              bundled_count=bundled_count, overwrite=overwrite)


def _generate(call, out: Path, objects, config, **options) -> None:
    """``call`` (:func:`gpnet.data.generate.generate`) with a progress bar; the summary; exit 1 on failed objects."""
    import time

    from rich.markup import escape
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from gpnet.errors import BatchError

    trials = {"n": 0}
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[rate]}"),
                  TimeElapsedColumn(), TimeRemainingColumn()) as progress:
        task = progress.add_task("objects", total=None, rate="")
        start = time.perf_counter()

        def on_done(done, finished, total):
            if done.ok:  # a retried task that found its object already written has no stats
                trials["n"] += (done.stats or {}).get("candidates", 0)
            else:
                progress.console.print(f"[red]failed[/red] {escape(str(done.object_id))}: {escape(str(done.error))}")
            elapsed = time.perf_counter() - start
            progress.update(task, completed=finished, total=total, rate=f"{trials['n'] / max(elapsed, 1e-9):.0f} kept candidates/s")

        try:
            manifest = call(out, objects, config, on_done=on_done, **options)
        except BatchError as exc:
            manifest = exc.result
    totals = manifest["totals"]
    typer.echo(f"{out}: {totals['objects']} objects, {totals['scenes']} scenes, {totals['views']} views, "
               f"{totals['candidates']} candidates, success rate {100 * totals['success_rate']:.1f} % "
               f"({manifest['run']['generated']} generated, {manifest['run']['skipped']} already done)")
    if manifest["failed"]:
        for object_id, reason in manifest["failed"].items():
            typer.echo(f"failed: {object_id}: {reason}", err=True)
        raise typer.Exit(1)


@dataset_app.command("info")
def info(dataset: Path = typer.Argument(..., help="Dataset folder."),
         as_json: bool = typer.Option(False, "--json", help="Print JSON instead of a table.")) -> None:
    """Objects, scenes, views, candidates, success rate, outcomes, analytic-vs-physics agreement."""
    from rich.console import Console
    from rich.table import Table

    from gpnet.data.info import dataset_info

    report = dataset_info(dataset)
    if as_json:
        typer.echo(json.dumps(report, indent=2, sort_keys=True))
        return
    console = Console()
    t = report["totals"]
    console.print(f"[bold]{dataset}[/bold]: {t['objects']} objects, {t['scenes']} scenes, {t['views']} views, "
                  f"{t['candidates']} candidates, success rate {100 * t['success_rate']:.1f} %")
    table = Table("outcome", "count", "share %")
    for name, count in report["outcomes"].items():
        table.add_row(name, str(count), f"{100 * count / max(t['candidates'], 1):.1f}")
    console.print(table)
    a = report["analytic_vs_physics"]
    console.print(f"Ferrari–Canny vs physics: agreement {100 * a['agreement']:.1f} %, success if force closure "
                  f"{100 * a['success_rate_if_force_closure']:.1f} %, otherwise {100 * a['success_rate_if_not_force_closure']:.1f} %, "
                  f"ε AUC {a['epsilon_auc']:.3f}")


@dataset_app.command("export")
def export(dataset: Path = typer.Argument(..., help="Dataset folder."),
           out: Path = typer.Option(..., "--out", help="Output folder."),
           fmt: str = typer.Option("acronym", "--format", help="acronym (one HDF5 per object) or gpnet (annotations/ layout)."),
           overwrite: bool = typer.Option(False, "--overwrite", help="Replace --out even when it is a non-empty folder "
                                          "that is not an export.")) -> None:
    """Export grasps and success labels to an ACRONYM-style or GPNet annotation layout.

    The folder is written atomically; an earlier export there is replaced."""
    from gpnet.data.interop import export_acronym, export_gpnet_annotations
    from gpnet.io import atomic_directory
    from gpnet.io.outputs import check_output_folder, made_of

    exporters = {"acronym": (export_acronym, made_of("*.h5")),
                 "gpnet": (export_gpnet_annotations, made_of("candidate", "simulateResult"))}
    if fmt not in exporters:
        raise GpnetError(f"unknown format {fmt!r} (acronym, gpnet)")
    exporter, own = exporters[fmt]
    if not (dataset / "objects").is_dir():
        raise GpnetError(f"{dataset}: no objects/ folder (not a gpnet dataset?)")
    check_output_folder(out, overwrite=overwrite, own=own, what=f"a {fmt} export",
                        hint="pass --overwrite to replace it")
    with atomic_directory(out) as tmp:
        written = exporter(dataset, tmp)
    typer.echo(f"exported {len(written)} objects to {out}")


@dataset_app.command("import")
def import_(source: list[Path] = typer.Argument(..., help="ACRONYM .h5 files, or a GPNet annotations/ folder."),
            out: Path = typer.Option(..., "--out", help="A grasp-set file (.h5) with success labels."),
            fmt: str = typer.Option("acronym", "--format", help="acronym or gpnet.")) -> None:
    """Import ground-truth grasps (with success labels) into a gpnet grasp-set file."""
    import numpy as np

    from gpnet.data.interop import import_acronym, import_gpnet_annotations
    from gpnet.grasp import write_grasp_sets
    from gpnet.io.outputs import check_output_file

    if out.suffix.lower() not in (".h5", ".hdf5", ".txt"):
        raise GpnetError(f"{out}: unknown grasp file extension {out.suffix!r} (use .h5, or .txt without labels)")
    check_output_file(out)
    if fmt == "acronym":
        loaded = import_acronym(source)
    elif fmt == "gpnet":
        if len(source) != 1:
            raise UsageError("--format gpnet takes one annotations/ folder")
        loaded = import_gpnet_annotations(source[0])
    else:
        raise GpnetError(f"unknown format {fmt!r} (acronym, gpnet)")
    write_grasp_sets(out, {k: g for k, (g, _) in loaded.items()},
                     {k: {"success": np.asarray(s, dtype=np.int64)} for k, (_, s) in loaded.items()})
    typer.echo(f"imported {len(loaded)} objects, {sum(len(g) for g, _ in loaded.values())} grasps into {out}")


def register(app: typer.Typer) -> None:
    """Add ``generate`` and the ``dataset`` group to ``app``."""
    app.command("generate")(generate)
    app.add_typer(dataset_app, name="dataset")
