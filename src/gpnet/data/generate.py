"""``gpnet.generate(...)``: meshes in, a complete grasp dataset out (``gpnet generate``).

:func:`generate` runs the factory (:func:`gpnet.data.factory.generate_dataset`: prepare,
stable poses, candidates, Ferrari–Canny, physics trials, clean-up, views; resume, workers)
into a dataset folder under the output rule of :mod:`gpnet.io.outputs`, then writes its
``splits.json`` (object-level train/test, :func:`gpnet.data.splits.make_splits` seeded by
the config's master seed).  Without meshes it uses the bundled procedural objects
(:func:`gpnet.objects.bundled.bundled_objects`, written to ``out/sources/``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable, Sequence

from gpnet.errors import BatchError
from gpnet.io.outputs import OVERWRITE_HINT

#: What a dataset folder holds (:mod:`gpnet.data.schema`): such a folder is resumed.
DATASET_ENTRIES = ("config.json", "manifest.json", "splits.json", "objects", "prepared", "sources")
#: Bundled procedural objects used when no meshes are given.
DEFAULT_BUNDLED_COUNT = 20


def dataset_is_own(folder: Path) -> bool:
    """A (possibly interrupted) gpnet dataset: only a dataset's entries, files and folders as they should be."""
    from gpnet.io.outputs import made_of

    folders = {"objects", "prepared", "sources"}
    return made_of(*DATASET_ENTRIES)(folder) and all(
        (folder / name).is_dir() if name in folders else (folder / name).is_file()
        for name in DATASET_ENTRIES if (folder / name).exists())


def _has_object_files(folder: Path) -> bool:
    return any(not p.name.startswith(".") for p in (folder / "objects").glob("*.h5"))


def check_dataset_output(out: str | os.PathLike, overwrite: bool = False, hint: str = OVERWRITE_HINT) -> None:
    """The output rule for a dataset folder, checked up front (nothing written): a dataset
    is resumed, any other non-empty folder refused unless ``overwrite``."""
    from gpnet.io.outputs import check_output_folder

    check_output_folder(out, overwrite=overwrite, own=dataset_is_own, what="a gpnet dataset", hint=hint)


def generate(out: str | os.PathLike, objects: Sequence[str | os.PathLike] | str | os.PathLike | None = None,
             config=None, *, jobs: int = 1, backend: str = "local", ray_address: str | None = None,
             bundled_count: int = DEFAULT_BUNDLED_COUNT, overwrite: bool = False,
             on_done: Callable | None = None) -> dict:
    """Generate (or resume) a grasp dataset in ``out`` and write its train/test splits.

    Args:
        out: the dataset folder (created, or resumed when it holds a dataset of the same
            config: objects already done are kept).
        objects: mesh files and/or folders of meshes (default: ``bundled_count`` bundled
            procedural objects, seed 0, written to ``out/sources/``).
        config: :class:`gpnet.data.config.GenerateConfig`, everything that defines the
            content (default: the ``default`` preset, :func:`gpnet.data.config.preset`).
        jobs, backend, ray_address: how to run (:class:`gpnet.data.config.ExecutionOptions`;
            never changes the content): worker processes (or Ray CPUs), ``local`` or
            ``ray``, the address of a running Ray cluster.
        overwrite: start afresh: replace a dataset (or any other non-empty folder) at ``out``.
        on_done: called as ``on_done(done, finished, total)`` after each object
            (:class:`gpnet.data.factory.ObjectDone`: ``ok``, ``object_id``, ``stats``, ``error``).
    Returns:
        The manifest (``dict``, as in ``out/manifest.json``): ``objects`` (per-object
        statistics), ``totals`` (objects, scenes, views, candidates, success_rate),
        ``failed`` (``{object_id: reason}``, empty) and ``run`` (requested, generated, skipped).
    Raises:
        :class:`gpnet.errors.BatchError` when some objects failed (after the others were
        written, with the splits of those; its ``result`` is the manifest): the dataset
        keeps the objects done and resumes; without any, no folder is left behind.
    Writes:
        ``out/config.json``, ``out/manifest.json``, ``out/objects/<id>.h5`` (schema:
        :mod:`gpnet.data.schema`), ``out/prepared/``, ``out/sources/`` (bundled objects) and
        ``out/splits.json`` (``{"train": [...], "test": [...]}`` object ids).  A run that
        fails before any object is written leaves no folder behind.
    """
    from gpnet.data.config import ExecutionOptions, GenerateConfig
    from gpnet.io.outputs import output_folder

    config = config if config is not None else GenerateConfig()
    if not isinstance(config, GenerateConfig):
        from gpnet.errors import ConfigError

        raise ConfigError(f"generate: config must be a GenerateConfig, got {type(config).__name__}")
    if config.render.backend != "tiny":  # pybullet's TinyRenderer always runs
        from gpnet.render.backends import check_renderer

        check_renderer(config.render.backend)  # e.g. Blender not set up: one line now, not one per object
    options = ExecutionOptions(jobs=jobs, backend=backend, ray_address=ray_address)
    if objects is not None and isinstance(objects, (str, os.PathLike)):
        objects = [objects]
    if not objects:
        from gpnet.objects.run import check_object_count

        check_object_count(bundled_count, "bundled_count")
    else:
        from gpnet.data.factory import find_meshes

        find_meshes(objects)  # a missing or empty input fails before out is touched
    with output_folder(out, overwrite=overwrite, own=dataset_is_own, what="a gpnet dataset", hint=OVERWRITE_HINT,
                       keep=_has_object_files):
        from gpnet.data import factory
        from gpnet.data.splits import make_splits, write_splits

        if not objects:
            from gpnet.objects.bundled import bundled_objects

            objects = [bundled_objects(Path(out) / "sources", count=bundled_count)]
        manifest = factory.generate_dataset(objects, out, config, options, on_done)
        write_splits(out, make_splits(list(manifest["objects"]), seed=config.seed))
        if manifest["failed"]:
            raise BatchError("objects", manifest["failed"], manifest["run"]["requested"], manifest)
    return manifest
