"""The objects stage's library calls: a batch of meshes (or the synthetic / pybullet sets)
into a folder of prepared objects, with the output rule of :mod:`gpnet.io.outputs`.

:func:`prepare_objects` is ``gpnet.objects.prepare(...)`` and ``gpnet objects prepare``;
:func:`synth_objects` is ``gpnet objects synth``; :func:`import_pybullet_objects` is
``gpnet objects import-pybullet``.  An objects folder is resumed: objects already prepared
with the same input hash and config are skipped.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Callable, Sequence

from gpnet.errors import BatchError, ConfigError, MeshError
from gpnet.io.outputs import OVERWRITE_HINT
from gpnet.objects.loading import MESH_SUFFIXES

#: Most objects one synthetic category may have, and the cost per object (2 cores).
MAX_SYNTH_COUNT = 10_000
SYNTH_SECONDS_PER_OBJECT = 0.3
SYNTH_BYTES_PER_OBJECT = 300_000


def check_object_count(count: int, what: str = "count") -> None:
    """Refuse more than :data:`MAX_SYNTH_COUNT` synthetic objects (``what`` names the
    setting in the message), with the cost estimate."""
    if count > MAX_SYNTH_COUNT:
        from gpnet.config import duration_text, size_text

        raise ConfigError(f"{what} {count:,} would take ~{duration_text(count * SYNTH_SECONDS_PER_OBJECT)} "
                          f"(~{SYNTH_SECONDS_PER_OBJECT} s per object) and ~{size_text(count * SYNTH_BYTES_PER_OBJECT)} "
                          f"of disk; the limit is {MAX_SYNTH_COUNT:,} objects per category")


def objects_folder_is_own(folder: Path) -> bool:
    """A folder of prepared objects (and/or meshes): what this stage writes and resumes."""
    from gpnet.io.outputs import visible_entries

    return all((e.is_dir() and (e / "object.json").is_file()) or (e.is_file() and e.suffix.lower() in MESH_SUFFIXES)
               for e in visible_entries(folder))


def _has_objects(folder: Path) -> bool:
    from gpnet.io.outputs import visible_entries

    return any(e.is_dir() or e.suffix.lower() in MESH_SUFFIXES for e in visible_entries(folder))


def check_objects_output(out: str | os.PathLike, overwrite: bool = False, hint: str = OVERWRITE_HINT) -> None:
    """The output rule for an objects folder, checked up front (no work, nothing written):
    a folder of prepared objects is resumed, any other non-empty folder refused unless
    ``overwrite`` (``hint`` says how to ask for it)."""
    from gpnet.io.outputs import check_output_folder

    check_output_folder(out, overwrite=overwrite, own=objects_folder_is_own, what="a folder of prepared objects",
                        hint=hint)


def objects_output(out: str | os.PathLike, overwrite: bool = False):
    """The objects output folder (:func:`gpnet.io.outputs.output_folder`): resumed when it
    is one, refused when it is another non-empty folder unless ``overwrite``; a failed run
    that prepared nothing leaves nothing."""
    from gpnet.io.outputs import output_folder

    return output_folder(out, overwrite=overwrite, own=objects_folder_is_own, what="a folder of prepared objects",
                         hint=OVERWRITE_HINT, keep=_has_objects)


@dataclasses.dataclass(frozen=True)
class PreparedBatch:
    """What a batch did: one :class:`gpnet.objects.prepare.BatchItem` per source, in the
    order they finished (status ``prepared``, ``skipped`` or ``failed`` with its reason).

    Attributes:
        out: the objects folder (one ``<object_id>/`` folder per prepared object).
        items: the batch's items.
    """

    out: Path
    items: tuple

    @property
    def counts(self) -> dict[str, int]:
        """``{"prepared": n, "skipped": n, "failed": n}``."""
        counts = {"prepared": 0, "skipped": 0, "failed": 0}
        for item in self.items:
            counts[item.status] += 1
        return counts

    @property
    def failed(self) -> list:
        """The failed items (their ``message`` says why)."""
        return [item for item in self.items if item.status == "failed"]


def prepare_objects(inputs: str | os.PathLike | Sequence[str | os.PathLike], out: str | os.PathLike, config=None, *,
                    jobs: int = 1, cache_dir: str | os.PathLike | None = None, force: bool = False,
                    overwrite: bool = False, object_ids: Sequence[str] | None = None,
                    on_item: Callable | None = None) -> PreparedBatch:
    """Prepare meshes into ``out``: repair, normalise, mass properties, convex parts, URDF.

    Args:
        inputs: mesh files (a suffix in :data:`gpnet.objects.loading.MESH_SUFFIXES`) and/or folders
            searched recursively.
        out: the objects folder; one ``out/<object_id>/`` per object (mesh, convex
            parts, URDF, ``object.json``; see :mod:`gpnet.objects.prepare`).
        config: :class:`gpnet.objects.ObjectConfig` (default: its defaults).
        jobs: worker processes.
        cache_dir: decomposition cache (default ``$GPNET_CACHE_DIR/decomposition`` or
            ``~/.cache/gpnet/decomposition``).
        force: rebuild objects already prepared (otherwise skipped by input hash and config).
        overwrite: replace ``out`` when it is a non-empty folder that is not a folder of
            prepared objects (a folder of them is added to).
        object_ids: one id per mesh file, in the order found (default: sanitised file stems).
        on_item: called with each :class:`~gpnet.objects.prepare.BatchItem` as it finishes.
    Returns:
        :class:`PreparedBatch` (every item ``prepared`` or ``skipped``).
    Raises:
        :class:`~gpnet.errors.MeshError` for a missing input or no mesh at all, before
        anything is written; :class:`~gpnet.errors.BatchError` when some meshes could not be
        prepared (the batch goes on; its ``result`` is the :class:`PreparedBatch` with the
        ``failed`` items): the objects prepared are kept, and without any, a folder this
        call created is removed again.
    """
    from gpnet.objects.prepare import ObjectConfig, find_mesh_files, prepare_batch

    inputs = [inputs] if isinstance(inputs, (str, os.PathLike)) else list(inputs)
    config = config or ObjectConfig()
    missing = [str(p) for p in inputs if not Path(p).exists()]
    if missing:
        raise MeshError(f"no such file or folder: {', '.join(missing[:3])}{' ...' if len(missing) > 3 else ''}")
    sources = find_mesh_files(inputs)
    if not sources:
        raise MeshError(f"no mesh files found in {', '.join(map(str, inputs))}")
    items = []
    with objects_output(out, overwrite):
        for item in prepare_batch(sources, out, config, jobs=jobs, cache_dir=cache_dir, force=force,
                                  object_ids=list(object_ids) if object_ids is not None else None):
            items.append(item)
            if on_item is not None:
                on_item(item)
        batch = PreparedBatch(out=Path(out), items=tuple(items))
        if batch.failed:
            raise BatchError("meshes", {i.object_id: i.message for i in batch.failed}, len(items), batch)
    return batch


def synth_objects(category: str, out: str | os.PathLike, count: int = 10, seed: int = 0, config=None, *,
                  meshes_only: bool = False, force: bool = False, overwrite: bool = False,
                  on_object: Callable[[str, str], None] | None = None) -> PreparedBatch:
    """Generate seeded parametric objects (:mod:`gpnet.objects.synth`) into ``out``.

    Args:
        category: one of :data:`gpnet.objects.synth.CATEGORIES`, or ``"all"``.
        count: objects per category (at most :data:`MAX_SYNTH_COUNT`); object ``k`` depends
            only on ``(category, seed, k)``.
        config: :class:`gpnet.objects.ObjectConfig` of the prepared objects.
        meshes_only: write ``out/<id>.obj`` meshes instead of prepared objects.
        force, overwrite: as :func:`prepare_objects`.
        on_object: called with ``(object_id, status)`` after each object.
    Returns:
        :class:`PreparedBatch` (items ``prepared``/``skipped``; ``meshes_only``: one
        ``prepared`` item per mesh written, its ``source`` the mesh path).
    """
    from gpnet.objects.prepare import BatchItem, ObjectConfig, prepare
    from gpnet.objects.synth import CATEGORIES, synthesize_objects, write_synthesized

    categories = list(CATEGORIES) if category == "all" else [category]
    if any(c not in CATEGORIES for c in categories):
        raise ConfigError(f"synth: unknown category {category!r}; expected one of {', '.join(CATEGORIES)} or all")
    check_object_count(count)
    config = config or ObjectConfig()
    items = []
    with objects_output(out, overwrite):
        if meshes_only:
            for c in categories:
                for path in write_synthesized(c, count, seed, out):
                    items.append(BatchItem(str(path), Path(path).stem, "prepared"))
            return PreparedBatch(out=Path(out), items=tuple(items))
        for c in categories:  # one category's objects in memory at a time
            for obj in synthesize_objects(c, count, seed):
                result = prepare(obj.mesh, out, config, obj.object_id, parts=obj.parts, force=force)
                status = "skipped" if result.skipped else "prepared"
                items.append(BatchItem(f"<synth {obj.object_id}>", obj.object_id, status, seconds=result.seconds))
                if on_object is not None:
                    on_object(obj.object_id, status)
    return PreparedBatch(out=Path(out), items=tuple(items))


def import_pybullet_objects(out: str | os.PathLike, set_name: str = "random_urdfs", count: int | None = None,
                            config=None, **batch) -> PreparedBatch:
    """Prepare meshes shipped with pybullet (:func:`gpnet.objects.pybullet_data.pybullet_meshes`:
    ``set_name`` ``random_urdfs`` or ``objects``, the first ``count`` or all; nothing is
    downloaded) into ``out``; ``batch``: the keywords of :func:`prepare_objects`."""
    from gpnet.objects.pybullet_data import pybullet_meshes

    items = pybullet_meshes(set_name, count)
    if not items:  # an empty set (count 0): the folder, and nothing in it
        with objects_output(out, batch.get("overwrite", False)):
            return PreparedBatch(out=Path(out), items=())
    return prepare_objects([p for _, p in items], out, config, object_ids=[i for i, _ in items], **batch)
