"""The embedded default object set: synthetic objects written as GPNet-style meshes.

:func:`bundled_objects` writes ``count`` objects of :mod:`gpnet.objects.synth`, cycling
through the categories (box, cylinder, can, bottle, bowl, mug, glass, box, ...), as OBJ
files whose ``o`` groups are the objects' constructive convex parts -- the layout of the
GPNet training meshes.  Preparing them (``gpnet objects prepare`` or
:func:`gpnet.objects.prepare_object`) therefore keeps those parts as the collision shapes
(no V-HACD/CoACD run) and takes their union, within ``synth.PART_TOLERANCE`` of the
generated shape, as the visual mesh.  Nothing is stored in the package: the files are
generated on the fly, reproducibly from ``seed``.
"""

from __future__ import annotations

from pathlib import Path

from gpnet.errors import ConfigError
from gpnet.io.atomic import atomic_write_text
from gpnet.objects.synth import CATEGORIES, synthesize_objects
from gpnet.objects.urdf import obj_text


def bundled_plan(count: int) -> list[tuple[str, int]]:
    """``(category, index within the category)`` of bundled object ``k`` for k < count."""
    names = list(CATEGORIES)
    return [(names[k % len(names)], k // len(names)) for k in range(count)]


def bundled_objects(folder: str | Path, count: int = 20, seed: int = 0) -> Path:
    """Write the first ``count`` bundled objects as ``folder/<id>.obj``; return ``folder``.

    Files whose content is already right are left untouched (so their hashes, and the
    prepared objects made from them, stay valid).
    """
    if not isinstance(count, int) or isinstance(count, bool) or count < 1:
        raise ConfigError(f"bundled objects: count must be an integer >= 1, got {count!r}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    per_category: dict[str, int] = {}
    for category, index in bundled_plan(count):
        per_category[category] = max(per_category.get(category, 0), index + 1)
    for category, n in per_category.items():
        for obj in synthesize_objects(category, n, seed):
            path = folder / f"{obj.object_id}.obj"
            text = obj_text(obj.parts, "convex")
            if not path.is_file() or path.read_text() != text:
                atomic_write_text(path, text)
    return folder
