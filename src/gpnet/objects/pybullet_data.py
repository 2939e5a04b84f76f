"""Importer for the object meshes that ship with pybullet (``pybullet_data``).

Sets (``PYBULLET_SETS``):

``random_urdfs``  the 1000 procedurally generated blobs ``random_urdfs/<nnn>/<nnn>.obj``
                  (closed meshes; their URDFs scale them by 0.015 -- gpnet normalises
                  them by the size rule instead).
``objects``       single objects: ``duck_vhacd.obj``, ``teddy2_VHACD_CHs.obj`` (already
                  convex decompositions: their groups become the parts),
                  ``objects/mug.obj``, ``soccerball.obj``, ``cube.obj``; all five prepare.

Nothing is downloaded: the files come from the installed ``pybullet_data`` package.
"""

from __future__ import annotations

from pathlib import Path

from gpnet.errors import ConfigError

PYBULLET_SETS = ("random_urdfs", "objects")
_OBJECTS = ("duck_vhacd.obj", "teddy2_VHACD_CHs.obj", "objects/mug.obj", "soccerball.obj", "cube.obj")


def pybullet_data_root() -> Path:
    import pybullet_data

    return Path(pybullet_data.getDataPath())


def pybullet_meshes(set_name: str, count: int | None = None) -> list[tuple[str, Path]]:
    """``(object_id, mesh path)`` of the first ``count`` (all when ``None``) meshes of a
    set, in sorted order; ids are ``<set>-<name>``."""
    if set_name not in PYBULLET_SETS:
        raise ConfigError(f"import-pybullet: unknown set {set_name!r}; expected one of {', '.join(PYBULLET_SETS)}")
    if count is not None and count < 0:
        raise ConfigError(f"import-pybullet: count must be >= 0, got {count}")
    root = pybullet_data_root()
    if set_name == "random_urdfs":
        paths = sorted(p for p in (root / "random_urdfs").glob("*/*.obj") if p.stem == p.parent.name)
        items = [(f"random_urdfs-{p.stem}", p) for p in paths]
    else:
        items = [(f"objects-{Path(n).stem}", root / n) for n in _OBJECTS if (root / n).is_file()]
    return items if count is None else items[:count]
