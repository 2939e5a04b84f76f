"""Ray casting on triangle meshes: the nearest hit, and where a ray leaves the object.

Two engines give the same answers:

* ``"embree"`` — Intel Embree through trimesh's ``embreex`` intersector (float32 inside);
* ``"numpy"`` — a pure, chunked Möller–Trumbore in float64.

Either engine only picks the **face**; the hit distance is then recomputed in float64 as
the intersection of the ray with that face's plane, so the two engines agree to rounding
(they can differ only in which of two faces sharing an edge a ray exactly through that
edge reports, with the same point).  Embree reports front and back faces alike.

Frames: origins, directions and hits are in the mesh's own frame, metres.

For a convex decomposition (overlapping convex pieces, e.g. GPNet's training meshes) use
:class:`gpnet.sampling.convex_union.ConvexUnion`, which computes exits from the union exactly.
"""

from __future__ import annotations

import numpy as np

from gpnet.errors import InputError

#: Rays in flight per chunk of the numpy engine, times faces (bounds its memory).
_NUMPY_CHUNK = 2_000_000
#: Step past the previous hit, relative to the mesh scale (above float32 resolution).
_OFFSET_FACTOR = 1e-6


def has_embree() -> bool:
    """Whether the embree engine (``embreex``) is installed."""
    try:
        from trimesh.ray import has_embree as trimesh_has_embree
    except ImportError:  # pragma: no cover
        return False
    return bool(trimesh_has_embree)


def _resolve_engine(engine: str) -> str:
    if engine == "auto":
        return "embree" if has_embree() else "numpy"
    if engine == "embree" and not has_embree():
        raise InputError("ray engine 'embree' requested but embreex is not installed")
    if engine not in ("embree", "numpy"):
        raise InputError(f"unknown ray engine {engine!r} (use auto, embree or numpy)")
    return engine


def _embree_intersector(mesh):
    from trimesh.ray.ray_pyembree import RayMeshIntersector

    intersector = getattr(mesh, "ray", None)
    if isinstance(intersector, RayMeshIntersector):
        return intersector  # trimesh caches it (and its embree scene) on the mesh
    cached = mesh._cache["gpnet_embree"] if hasattr(mesh, "_cache") else None
    if cached is None:
        cached = RayMeshIntersector(mesh)
        if hasattr(mesh, "_cache"):
            mesh._cache["gpnet_embree"] = cached
    return cached


def _face_planes(mesh) -> tuple[np.ndarray, np.ndarray]:
    """Outward unit face normals ``(F, 3)`` and plane offsets ``(F,)`` (``n·x = offset``)."""
    cache = getattr(mesh, "_cache", None)
    planes = cache["gpnet_face_planes"] if cache is not None else None
    if planes is None:
        normals = np.asarray(mesh.face_normals, dtype=np.float64)
        offsets = np.einsum("ij,ij->i", normals, np.asarray(mesh.triangles[:, 0], dtype=np.float64))
        planes = (normals, offsets)
        if cache is not None:
            cache["gpnet_face_planes"] = planes  # trimesh clears its cache when the mesh changes
    return planes


def _plane_distance(mesh, faces: np.ndarray, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """float64 distance along each ray to the plane of its face (inf where no face)."""
    normals, offsets = _face_planes(mesh)
    safe = np.maximum(faces, 0)
    n = normals[safe]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (offsets[safe] - np.einsum("ij,ij->i", n, origins)) / np.einsum("ij,ij->i", n, directions)
    return np.where(faces >= 0, t, np.inf)


def _numpy_first_faces(mesh, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Nearest face hit at t > 0 by each ray (Möller–Trumbore, both face sides), -1 if none."""
    triangles = mesh.triangles  # (F, 3, 3)
    v0 = triangles[:, 0]
    e1 = triangles[:, 1] - v0
    e2 = triangles[:, 2] - v0
    out = np.full(len(origins), -1, dtype=np.int64)
    chunk = max(1, _NUMPY_CHUNK // max(1, len(triangles)))
    for start in range(0, len(origins), chunk):
        o = origins[start:start + chunk, None, :]
        d = directions[start:start + chunk, None, :]
        p = np.cross(d, e2[None])
        det = np.einsum("rfi,fi->rf", p, e1)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / det
            s = o - v0[None]
            u = np.einsum("rfi,rfi->rf", s, p) * inv
            q = np.cross(s, e1[None])
            v = np.einsum("rfi,rfi->rf", d, q) * inv
            t = np.einsum("fi,rfi->rf", e2, q) * inv
            # a small tolerance on the barycentrics closes the cracks between neighbouring faces
            tol = 1e-12
            valid = (np.abs(det) > 1e-300) & (u >= -tol) & (v >= -tol) & (u + v <= 1 + tol) & (t > 0)
        t = np.where(valid, t, np.inf)
        best = np.argmin(t, axis=1)
        found = np.isfinite(t[np.arange(len(best)), best])
        out[start:start + chunk] = np.where(found, best, -1)
    return out


def first_hits(mesh, origins, directions, engine: str = "auto") -> tuple[np.ndarray, np.ndarray]:
    """The nearest face each ray meets at a positive distance.

    Args:
        mesh: ``trimesh.Trimesh``.
        origins: ``(N, 3)`` ray origins (m, mesh frame).
        directions: ``(N, 3)`` unit directions.
        engine: ``"auto"``, ``"embree"`` or ``"numpy"``.
    Returns:
        ``faces`` ``(N,)`` int64 (-1 for a miss) and ``t`` ``(N,)`` float64 distances along
        the rays (inf for a miss), recomputed in float64 on the face's plane.
    """
    origins = np.ascontiguousarray(origins, dtype=np.float64)
    directions = np.ascontiguousarray(directions, dtype=np.float64)
    if origins.shape != directions.shape or origins.ndim != 2 or origins.shape[1] != 3:
        raise InputError(f"origins {origins.shape} and directions {directions.shape} must both be (N, 3)")
    faces = _first_faces(mesh, origins, directions, _resolve_engine(engine))
    return faces, _plane_distance(mesh, faces, origins, directions)


def _first_faces(mesh, origins: np.ndarray, directions: np.ndarray, engine: str) -> np.ndarray:
    if len(origins) == 0:
        return np.zeros(0, dtype=np.int64)
    if engine == "embree":
        return np.asarray(_embree_intersector(mesh).intersects_first(origins, directions), dtype=np.int64)
    return _numpy_first_faces(mesh, origins, directions)


def exit_points(mesh, origins, directions, engine: str = "auto", max_crossings: int = 64,
                winding: bool | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where rays that start on the surface and point into the object leave it.

    The ray marches from hit to hit.  With ``winding`` (default: when the mesh is watertight
    with consistent winding) it counts crossings: it starts inside (winding number 1), each
    face whose outward normal faces the ray (``n·d < 0``) is an entry (+1), each other one an
    exit (−1), and it leaves the object where the count first reaches 0; so internal faces of
    overlapping shells and back faces are passed through correctly.  Without it (open
    meshes), the first exit face beyond the start is taken.  Hits closer than
    ``1e-6 · mesh.scale`` to the start are ignored (the ray's own face).

    Args:
        mesh: ``trimesh.Trimesh``.
        origins: ``(N, 3)`` start points on the surface (m, mesh frame).
        directions: ``(N, 3)`` unit directions pointing into the object.
        engine: see :func:`first_hits`.
        max_crossings: give up (miss) after this many hits along one ray.
        winding: force the crossing count on/off; None decides from the mesh.
    Returns:
        ``faces`` ``(N,)`` int64 exit face (-1: the ray never left the object: a miss),
        ``points`` ``(N, 3)`` exit points (NaN for misses), ``t`` ``(N,)`` distances (inf).
    """
    origins = np.ascontiguousarray(origins, dtype=np.float64)
    directions = np.ascontiguousarray(directions, dtype=np.float64)
    if origins.shape != directions.shape or origins.ndim != 2 or origins.shape[1] != 3:
        raise InputError(f"origins {origins.shape} and directions {directions.shape} must both be (N, 3)")
    if winding is None:
        winding = bool(mesh.is_watertight and mesh.is_winding_consistent)
    engine = _resolve_engine(engine)
    normals, _ = _face_planes(mesh)
    n = len(origins)
    offset = max(float(mesh.scale) * _OFFSET_FACTOR, 1e-9)
    out_faces = np.full(n, -1, dtype=np.int64)
    out_t = np.full(n, np.inf)
    depth = np.ones(n, dtype=np.int64)        # winding number just past the current point
    travelled = np.zeros(n)                   # float64 distance of the last hit from the origin
    active = np.arange(n)
    for _ in range(max_crossings):
        if active.size == 0:
            break
        faces, hit, t, facing = _next_crossing(mesh, normals, origins[active], directions[active], travelled[active],
                                               offset, engine)
        exiting = hit & (facing > 0)
        entering = hit & (facing < 0)
        if winding:
            depth[active] += entering.astype(np.int64) - exiting.astype(np.int64)
            done = exiting & (depth[active] <= 0)
        else:
            done = exiting
        finished = active[done]
        out_faces[finished] = faces[done]
        out_t[finished] = t[done]
        travelled[active] = np.where(hit, t, travelled[active])
        active = active[hit & ~done]
    points = np.where(np.isfinite(out_t)[:, None], origins + np.where(np.isfinite(out_t), out_t, 0.0)[:, None] * directions, np.nan)
    return out_faces, points, out_t


def _next_crossing(mesh, normals, o, d, travelled, offset: float, engine: str):
    """One marching step of rays ``o + t·d`` already ``travelled`` along: the next face hit
    past ``travelled + offset`` (``faces``, -1: none; ``hit``), its float64 distance ``t``
    from the true origin and ``facing`` = ``n·d`` of that face (> 0: an exit)."""
    start = travelled + offset
    faces = _first_faces(mesh, o + start[:, None] * d, d, engine)
    hit = faces >= 0
    # the distance from the true origin, in float64, on the hit face's plane; grazing
    # faces (n·d = 0) or rounding at the previous hit: step on from where we are
    t = _plane_distance(mesh, faces, o, d)
    t = np.where(hit & np.isfinite(t) & (t > travelled), t, start)
    facing = np.einsum("ij,ij->i", normals[np.maximum(faces, 0)], d)
    return faces, hit, t, facing


def depth_behind(mesh, points, directions, engine: str = "auto", max_crossings: int = 64) -> np.ndarray:
    """How many closed shells contain each point, counted along a ray to infinity.

    March from ``points`` along ``directions``: every exit face (``n·d > 0``) means the point
    was inside that shell (+1), every entry face (−1).  Hits closer than ``1e-6 · mesh.scale``
    are ignored, so a surface point cast along its outward normal gets the number of *other*
    shells it lies in: 0 on the object's exterior surface, > 0 on an internal face.

    Returns:
        ``(N,)`` int64 (meaningful for watertight, consistently wound meshes).
    """
    origins = np.ascontiguousarray(points, dtype=np.float64)
    directions = np.ascontiguousarray(directions, dtype=np.float64)
    if origins.shape != directions.shape or origins.ndim != 2 or origins.shape[1] != 3:
        raise InputError(f"points {origins.shape} and directions {directions.shape} must both be (N, 3)")
    engine = _resolve_engine(engine)
    normals, _ = _face_planes(mesh)
    offset = max(float(mesh.scale) * _OFFSET_FACTOR, 1e-9)
    depth = np.zeros(len(origins), dtype=np.int64)
    travelled = np.zeros(len(origins))
    active = np.arange(len(origins))
    for _ in range(max_crossings):
        if active.size == 0:
            break
        _, hit, t, facing = _next_crossing(mesh, normals, origins[active], directions[active], travelled[active],
                                           offset, engine)
        depth[active] += (hit & (facing > 0)).astype(np.int64) - (hit & (facing < 0)).astype(np.int64)
        travelled[active] = t
        active = active[hit]
    return depth
