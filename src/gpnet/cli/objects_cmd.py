"""``gpnet objects ...``: prepare meshes, synthesise the default objects, import pybullet's."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer


def _run_batch(sources: list, out: Path, config, jobs: int, cache_dir: Optional[Path], force: bool, object_ids=None) -> None:
    """Prepare ``sources`` with a progress bar; one line per failure; summary; exit 1 on failure."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from gpnet.objects.prepare import prepare_batch

    console = Console(stderr=True)
    counts = {"prepared": 0, "skipped": 0, "failed": 0}
    seconds = decomposition = 0.0
    columns = (TextColumn("[bold]objects"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn())
    with Progress(*columns, console=console, transient=True) as progress:
        task = progress.add_task("prepare", total=len(sources))
        for item in prepare_batch(sources, out, config, jobs=jobs, cache_dir=cache_dir, force=force, object_ids=object_ids):
            counts[item.status] += 1
            seconds += item.seconds
            decomposition += item.decomposition_seconds
            if item.status == "failed":
                progress.console.print(f"failed: {item.message}", markup=False, highlight=False, soft_wrap=True)
            elif item.status == "prepared" and item.message:  # e.g. the size rule could not be met in full
                progress.console.print(f"warning: {item.source}: {item.message}", markup=False, highlight=False, soft_wrap=True)
            progress.advance(task)
    done = counts["prepared"]
    mean = f", {seconds / done:.2f} s/object ({decomposition / done:.2f} s decomposition)" if done else ""
    typer.echo(f"{counts['prepared']} prepared, {counts['skipped']} skipped (already prepared), {counts['failed']} failed -> {out}{mean}")
    if counts["failed"]:
        raise typer.Exit(code=1)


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


def register(app: typer.Typer) -> None:
    """Add the ``objects`` command group to ``app``."""
    objects = typer.Typer(help="Turn meshes into simulation-ready objects (mesh, convex parts, URDF, metadata).", no_args_is_help=True)
    app.add_typer(objects, name="objects")

    @objects.command("prepare")
    def prepare_cmd(
        inputs: List[Path] = typer.Argument(..., help="Mesh files (OBJ, STL, PLY, OFF, GLB) or folders searched recursively."),
        out: Path = typer.Option(..., "--out", "-o", help="Output folder; one sub-folder per object."),
        density: Optional[float] = _DENSITY,
        friction: Optional[float] = _FRICTION,
        decomposition: Optional[str] = _DECOMP,
        scale_policy: Optional[str] = _POLICY,
        jobs: int = _JOBS,
        cache_dir: Optional[Path] = _CACHE,
        force: bool = _FORCE,
    ) -> None:
        """Prepare meshes: repair, normalise, mass properties, convex parts, URDF.

        Objects already prepared with the same input hash and config are skipped; each
        failure prints one line and the batch goes on; exit code 1 if any failed.
        """
        from gpnet.errors import MeshError
        from gpnet.objects.prepare import find_mesh_files

        config = _config(density, friction, decomposition, scale_policy)
        sources = find_mesh_files(inputs)
        if not sources:
            raise MeshError(f"no mesh files found in {', '.join(map(str, inputs))}")
        _run_batch(sources, out, config, jobs, cache_dir, force)

    @objects.command("synth")
    def synth_cmd(
        category: str = typer.Option(..., "--category", "-c", help="box, cylinder, can, bottle, bowl, mug, glass (or 'all')."),
        count: int = typer.Option(10, "--count", "-n", min=0, help="Objects per category."),
        seed: int = typer.Option(0, "--seed", help="Seed; object k depends only on (category, seed, k)."),
        out: Path = typer.Option(..., "--out", "-o", help="Output folder."),
        meshes_only: bool = typer.Option(False, "--meshes-only", help="Write <id>.obj meshes instead of prepared objects."),
        density: Optional[float] = _DENSITY,
        friction: Optional[float] = _FRICTION,
        force: bool = _FORCE,
    ) -> None:
        """Generate seeded parametric objects: prepared folders (with their constructive
        convex decomposition) unless --meshes-only."""
        from rich.console import Console
        from rich.progress import track

        from gpnet.errors import ConfigError
        from gpnet.objects.prepare import prepare
        from gpnet.objects.synth import CATEGORIES, synthesize_objects, write_synthesized

        categories = list(CATEGORIES) if category == "all" else [category]
        if any(c not in CATEGORIES for c in categories):
            raise ConfigError(f"synth: unknown category {category!r}; expected one of {', '.join(CATEGORIES)} or all")
        if meshes_only:
            paths = [p for c in categories for p in write_synthesized(c, count, seed, out)]
            typer.echo(f"{len(paths)} meshes written -> {out}")
            return
        config = _config(density, friction, None, None)
        objects = [o for c in categories for o in synthesize_objects(c, count, seed)]
        counts = {"prepared": 0, "skipped": 0}
        console = Console(stderr=True)
        for obj in track(objects, description="synth", console=console, transient=True):
            result = prepare(obj.mesh, out, config, obj.object_id, parts=obj.parts, force=force)
            counts["skipped" if result.skipped else "prepared"] += 1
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
    ) -> None:
        """Prepare meshes shipped with pybullet (pybullet_data); nothing is downloaded."""
        from gpnet.objects.pybullet_data import pybullet_meshes

        items = pybullet_meshes(set_name, count)
        config = _config(density, friction, decomposition, None)
        _run_batch([p for _, p in items], out, config, jobs, cache_dir, force, object_ids=[i for i, _ in items])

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
