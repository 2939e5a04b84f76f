"""``gpnet objects ...``: prepare meshes, synthesise the default objects, import pybullet's."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from gpnet.errors import ConfigError

#: Most objects `gpnet objects synth` makes per category, and its cost per object (2 cores).
MAX_SYNTH_COUNT = 10_000
SYNTH_SECONDS_PER_OBJECT = 0.3
SYNTH_BYTES_PER_OBJECT = 300_000
_MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb")


def check_object_count(count: int, what: str = "--count") -> None:
    """Refuse more than :data:`MAX_SYNTH_COUNT` synthetic objects, with the cost estimate."""
    if count > MAX_SYNTH_COUNT:
        from gpnet.config import duration_text, size_text

        raise ConfigError(f"{what} {count:,} would take ~{duration_text(count * SYNTH_SECONDS_PER_OBJECT)} "
                          f"(~{SYNTH_SECONDS_PER_OBJECT} s per object) and ~{size_text(count * SYNTH_BYTES_PER_OBJECT)} "
                          f"of disk; the limit is {MAX_SYNTH_COUNT:,} objects per category")


def objects_folder_is_own(folder: Path) -> bool:
    """A folder of prepared objects (and/or meshes): what `gpnet objects ...` writes and resumes."""
    from gpnet.io.outputs import visible_entries

    return all((e.is_dir() and (e / "object.json").is_file()) or (e.is_file() and e.suffix.lower() in _MESH_SUFFIXES)
               for e in visible_entries(folder))


def _has_objects(folder: Path) -> bool:
    from gpnet.io.outputs import visible_entries

    return any(e.is_dir() or e.suffix.lower() in _MESH_SUFFIXES for e in visible_entries(folder))


def objects_output(out: Path, overwrite: bool):
    """The `gpnet objects ...` output folder: an objects folder is resumed (prepared objects
    are skipped), any other non-empty folder refused unless --overwrite; a failed run that
    prepared nothing leaves nothing (:func:`gpnet.io.outputs.output_folder`)."""
    from gpnet.io.outputs import output_folder

    return output_folder(out, overwrite=overwrite, own=objects_folder_is_own, what="a folder of prepared objects",
                         hint="pass --overwrite to replace it", keep=_has_objects)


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
_OVERWRITE = typer.Option(False, "--overwrite", help="Replace --out when it is a non-empty folder that is not a "
                          "folder of prepared objects (a folder of them is added to).")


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
        overwrite: bool = _OVERWRITE,
    ) -> None:
        """Prepare meshes: repair, normalise, mass properties, convex parts, URDF.

        Objects already prepared with the same input hash and config are skipped; each
        failure prints one line and the batch goes on; exit code 1 if any failed.
        """
        from gpnet.errors import MeshError
        from gpnet.objects.prepare import find_mesh_files

        config = _config(density, friction, decomposition, scale_policy)
        missing = [str(p) for p in inputs if not p.exists()]
        if missing:
            raise MeshError(f"no such file or folder: {', '.join(missing[:3])}{' ...' if len(missing) > 3 else ''}")
        sources = find_mesh_files(inputs)
        if not sources:
            raise MeshError(f"no mesh files found in {', '.join(map(str, inputs))}")
        with objects_output(out, overwrite):
            _run_batch(sources, out, config, jobs, cache_dir, force)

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
        from rich.progress import track

        from gpnet.objects.prepare import prepare
        from gpnet.objects.synth import CATEGORIES, synthesize_objects, write_synthesized

        categories = list(CATEGORIES) if category == "all" else [category]
        if any(c not in CATEGORIES for c in categories):
            raise ConfigError(f"synth: unknown category {category!r}; expected one of {', '.join(CATEGORIES)} or all")
        check_object_count(count)
        config = _config(density, friction, None, None)
        with objects_output(out, overwrite):
            if meshes_only:
                paths = [p for c in categories for p in write_synthesized(c, count, seed, out)]
                typer.echo(f"{len(paths)} meshes written -> {out}")
                return
            counts = {"prepared": 0, "skipped": 0}
            console = Console(stderr=True)
            for c in categories:  # one category's objects in memory at a time
                objects = synthesize_objects(c, count, seed)
                for obj in track(objects, description=f"synth {c}", console=console, transient=True):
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
        overwrite: bool = _OVERWRITE,
    ) -> None:
        """Prepare meshes shipped with pybullet (pybullet_data); nothing is downloaded."""
        from gpnet.objects.pybullet_data import pybullet_meshes

        items = pybullet_meshes(set_name, count)
        config = _config(density, friction, decomposition, None)
        with objects_output(out, overwrite):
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
