"""``gpnet objects ...``: prepare meshes, synthesise the default objects, import pybullet's."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from gpnet.cli.common import OVERWRITE_HINT
from gpnet.errors import BatchError

#: :data:`gpnet.objects.run.MAX_SYNTH_COUNT`, for the help text (importing gpnet.objects here
#: would load trimesh on every command; tests/test_api.py checks that the two agree).
MAX_SYNTH_COUNT = 10_000


def _check_out(out: Path, overwrite: bool) -> None:
    from gpnet.objects.run import check_objects_output

    check_objects_output(out, overwrite, hint=OVERWRITE_HINT)


def _report(batch) -> None:
    """One line per failure (already printed while running), the summary; exit 1 on failure."""
    counts = batch.counts
    done = [i for i in batch.items if i.status == "prepared"]
    seconds = sum(i.seconds for i in done)
    decomposition = sum(i.decomposition_seconds for i in done)
    mean = f", {seconds / len(done):.2f} s/object ({decomposition / len(done):.2f} s decomposition)" if done else ""
    typer.echo(f"{counts['prepared']} prepared, {counts['skipped']} skipped (already prepared), {counts['failed']} failed "
               f"-> {batch.out}{mean}")
    if counts["failed"]:
        raise typer.Exit(code=1)


def _run_batch(call, total: int | None, **kwargs) -> None:
    """Run a library batch ``call(**kwargs, on_item=...)`` with a progress bar and one line per failure."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    console = Console(stderr=True)
    columns = (TextColumn("[bold]objects"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn())
    with Progress(*columns, console=console, transient=True) as progress:
        task = progress.add_task("prepare", total=total)

        def on_item(item):
            if item.status == "failed":
                progress.console.print(f"failed: {item.message}", markup=False, highlight=False, soft_wrap=True)
            elif item.status == "prepared" and item.message:  # e.g. the size rule could not be met in full
                progress.console.print(f"warning: {item.source}: {item.message}", markup=False, highlight=False,
                                       soft_wrap=True)
            progress.advance(task)

        try:
            batch = call(**kwargs, on_item=on_item)
        except BatchError as exc:  # the failures were printed as they came
            batch = exc.result
    _report(batch)


def _config(density: Optional[float], friction: Optional[float], decomposition: Optional[str], scale_policy: Optional[str]):
    from gpnet.objects.prepare import ObjectConfig

    changes = {k: v for k, v in dict(density=density, friction=friction, decomposition=decomposition, scale_policy=scale_policy).items() if v is not None}
    return ObjectConfig(**changes)


_DENSITY = typer.Option(None, "--density", help="Density in kg/m^3 (default 2000).")
_FRICTION = typer.Option(None, "--friction", help="Static (lateral) friction coefficient (default 0.5).")
_DECOMP = typer.Option(None, "--decomposition", help="auto | vhacd | coacd | none (default auto).")
_POLICY = typer.Option(None, "--scale-policy", help="clamp | fit | none (default clamp); see gpnet.objects.normalise.")
_JOBS = typer.Option(1, "--jobs", "-j", min=1, help="Parallel worker processes.")
_CACHE = typer.Option(None, "--cache-dir", help="Decomposition cache (default $GPNET_CACHE_DIR/decomposition or ~/.cache/gpnet/decomposition).")
_FORCE = typer.Option(False, "--force", help="Rebuild objects that are already prepared.")
_OVERWRITE = typer.Option(False, "--overwrite", help="Replace --out when it is a non-empty folder that is not a "
                          "folder of prepared objects (a folder of them is added to).")


def register(app: typer.Typer) -> None:
    """Add the ``objects`` command group to ``app``."""
    objects = typer.Typer(help="Turn meshes into simulation-ready objects (mesh, convex parts, URDF, metadata).", no_args_is_help=True)
    app.add_typer(objects, name="objects")

    @objects.command("prepare")
    def prepare_cmd(
        inputs: List[Path] = typer.Argument(..., help="Mesh files (OBJ, STL, PLY, OFF, GLB, glTF) or folders searched recursively."),
        out: Path = typer.Option(..., "--out", "-o", help="Output folder; one sub-folder per object."),
        density: Optional[float] = _DENSITY,
        friction: Optional[float] = _FRICTION,
        decomposition: Optional[str] = _DECOMP,
        scale_policy: Optional[str] = _POLICY,
        jobs: int = _JOBS,
        cache_dir: Optional[Path] = _CACHE,
        force: bool = _FORCE,
        overwrite: bool = _OVERWRITE,
    ) -> None:
        """Prepare meshes: repair, normalise, mass properties, convex parts, URDF.

        Objects already prepared with the same input hash and config are skipped; each
        failure prints one line and the batch goes on; exit code 1 if any failed.
        """
        from gpnet.objects.prepare import find_mesh_files
        from gpnet.objects.run import prepare_objects

        config = _config(density, friction, decomposition, scale_policy)
        _check_out(out, overwrite)
        total = len(find_mesh_files([p for p in inputs if p.exists()]))  # for the progress bar
        _run_batch(prepare_objects, total, inputs=inputs, out=out, config=config, jobs=jobs, cache_dir=cache_dir,
                   force=force, overwrite=overwrite)

    @objects.command("synth")
    def synth_cmd(
        category: str = typer.Option(..., "--category", "-c", help="box, cylinder, can, bottle, bowl, mug, glass (or 'all')."),
        count: int = typer.Option(10, "--count", "-n", min=0, help=f"Objects per category (at most {MAX_SYNTH_COUNT:,})."),
        seed: int = typer.Option(0, "--seed", min=0, help="Seed (>= 0); object k depends only on (category, seed, k)."),
        out: Path = typer.Option(..., "--out", "-o", help="Output folder."),
        meshes_only: bool = typer.Option(False, "--meshes-only", help="Write <id>.obj meshes instead of prepared objects."),
        density: Optional[float] = _DENSITY,
        friction: Optional[float] = _FRICTION,
        force: bool = _FORCE,
        overwrite: bool = _OVERWRITE,
    ) -> None:
        """Generate seeded parametric objects: prepared folders (with their constructive
        convex decomposition) unless --meshes-only."""
        from rich.console import Console
        from rich.progress import Progress

        from gpnet.objects.run import synth_objects
        from gpnet.objects.synth import CATEGORIES

        config = _config(density, friction, None, None)
        if category in CATEGORIES or category == "all":
            from gpnet.objects.run import check_object_count

            check_object_count(count, "--count")
            _check_out(out, overwrite)
        total = count * (len(CATEGORIES) if category == "all" else 1)
        with Progress(console=Console(stderr=True), transient=True) as progress:
            task = progress.add_task(f"synth {category}", total=total)
            batch = synth_objects(category, out, count, seed, config, meshes_only=meshes_only, force=force,
                                  overwrite=overwrite, on_object=lambda _id, _status: progress.advance(task))
        if meshes_only:
            typer.echo(f"{len(batch.items)} meshes written -> {out}")
        else:
            counts = batch.counts
            typer.echo(f"{counts['prepared']} prepared, {counts['skipped']} skipped (already prepared) -> {out}")

    @objects.command("import-pybullet")
    def import_pybullet_cmd(
        set_name: str = typer.Option("random_urdfs", "--set", help="random_urdfs | objects."),
        count: Optional[int] = typer.Option(None, "--count", "-n", min=0, help="First N meshes of the set (default: all)."),
        out: Path = typer.Option(..., "--out", "-o", help="Output folder."),
        density: Optional[float] = _DENSITY,
        friction: Optional[float] = _FRICTION,
        decomposition: Optional[str] = _DECOMP,
        jobs: int = _JOBS,
        cache_dir: Optional[Path] = _CACHE,
        force: bool = _FORCE,
        overwrite: bool = _OVERWRITE,
    ) -> None:
        """Prepare meshes shipped with pybullet (pybullet_data); nothing is downloaded."""
        from gpnet.objects.pybullet_data import pybullet_meshes
        from gpnet.objects.run import import_pybullet_objects

        total = len(pybullet_meshes(set_name, count))  # an unknown set fails here, before --out is looked at
        config = _config(density, friction, decomposition, None)
        _check_out(out, overwrite)
        _run_batch(import_pybullet_objects, total, out=out, set_name=set_name, count=count, config=config, jobs=jobs,
                   cache_dir=cache_dir, force=force, overwrite=overwrite)

    @objects.command("info")
    def info_cmd(folder: Path = typer.Argument(..., help="A prepared object folder.")) -> None:
        """Print a prepared object's metadata summary."""
        from gpnet.objects.prepare import load_prepared

        obj = load_prepared(folder)
        meta = obj.metadata
        typer.echo(
            f"{obj.object_id}: mass {obj.mass:.4g} kg, extents {[round(e, 4) for e in meta['extents']]} m, scale {obj.scale:.4g}, "
            f"{meta['collision']['parts']} parts ({meta['collision']['method']}), friction {obj.friction:g}"
        )
