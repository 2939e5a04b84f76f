"""What to draw: bodies (a mesh or URDF file at a world pose) on the table plane ``z = 0``.

A :class:`RenderScene` is plain data; renderers turn it into images.  Body ``i`` of
``scene.bodies`` shows up as ``i`` in a :class:`~gpnet.render.View`'s instance mask.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from gpnet.errors import InputError, MeshError
from gpnet.render.camera import as_transform

#: The files a scene body may be: OBJ/STL meshes and URDFs (what the renderers draw; the mesh
#: formats gpnet ingests are :data:`gpnet.objects.loading.MESH_SUFFIXES`).
BODY_MESH_SUFFIXES = (".obj", ".stl")
URDF_SUFFIXES = (".urdf",)


def read_mesh_arrays(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(V, 3)`` float64 and faces ``(F, 3)`` int64 of a body's mesh file, as it is
    (no processing); a :class:`MeshError` when it cannot be read or has no faces (a
    renderer would silently draw nothing)."""
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for corrupt files
        raise MeshError(f"cannot read the mesh {path}: {exc}") from None
    if len(getattr(mesh, "faces", ())) == 0:
        raise MeshError(f"the mesh {path} has no faces")
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)


@dataclasses.dataclass(frozen=True, eq=False)
class SceneBody:
    """One body: ``path`` to an OBJ/STL mesh (drawn as is, in its own frame) or a URDF
    (its base link frame is placed at ``pose``); ``pose`` world ← body ``(4, 4)`` (m);
    ``rgba`` overrides the colour (``None``: the renderer's ``object_rgba`` for meshes,
    the URDF's own materials for URDFs)."""

    path: Path
    pose: np.ndarray
    rgba: tuple[float, float, float, float] | None = None
    name: str = ""

    def __post_init__(self) -> None:
        path = Path(self.path)
        if path.suffix.lower() not in BODY_MESH_SUFFIXES + URDF_SUFFIXES:
            raise InputError(f"SceneBody: {path} is not an .obj, .stl or .urdf file")
        if not path.is_file():
            raise InputError(f"SceneBody: {path} does not exist")
        object.__setattr__(self, "path", path.resolve())
        object.__setattr__(self, "pose", as_transform(self.pose, f"SceneBody({path.name}).pose"))
        if self.rgba is not None:
            rgba = tuple(float(v) for v in self.rgba)
            if len(rgba) != 4 or not all(0 <= v <= 1 for v in rgba):
                raise InputError(f"SceneBody: rgba must be 4 numbers in [0, 1], got {self.rgba!r}")
            object.__setattr__(self, "rgba", rgba)

    @property
    def is_urdf(self) -> bool:
        return self.path.suffix.lower() in URDF_SUFFIXES


@dataclasses.dataclass(frozen=True)
class RenderScene:
    """Bodies on the table (the plane ``z = 0`` is added by the renderer's config)."""

    bodies: tuple[SceneBody, ...]

    def __post_init__(self) -> None:
        bodies = tuple(self.bodies)
        if not all(isinstance(b, SceneBody) for b in bodies):
            raise InputError("RenderScene: bodies must be SceneBody records")
        object.__setattr__(self, "bodies", bodies)


def scene_from_prepared(prepared, pose, rgba=None) -> RenderScene:
    """A one-body scene of a prepared object (``gpnet.objects.PreparedObject`` or anything
    with ``mesh_path`` and/or ``urdf_path``) at ``pose`` world ← object ``(4, 4)``.

    The visual mesh (``mesh_path``, in the object frame) is preferred: it is what the
    URDF's visual element points at, and loading it skips the collision shapes.
    """
    for attr in ("mesh_path", "urdf_path"):
        path = getattr(prepared, attr, None)
        if path is not None and Path(path).is_file():
            return RenderScene((SceneBody(Path(path), pose, rgba, name=str(getattr(prepared, "object_id", "") or "")),))
    raise InputError(f"scene_from_prepared: {type(prepared).__name__} has no existing mesh_path or urdf_path")
