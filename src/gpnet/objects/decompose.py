"""Convex decomposition of a closed mesh into collision parts, cached by content hash.

Methods (``ObjectConfig.decomposition``):

``"vhacd"``  pybullet's V-HACD (``pybullet.vhacd``, voxel based; file in, file out).
``"coacd"``  CoACD (``coacd.run_coacd``, collision-aware, cuts the mesh itself; the
             optional ``coacd`` dependency).
``"auto"``   ``AUTO_METHOD`` = CoACD, falling back to V-HACD when coacd is not
             installed.  CoACD follows the mesh more closely (volume IoU), clearly so
             on thin walls, which V-HACD fills, at several times the time
             (``benchmarks/objects.py --compare`` measures both); decompositions are
             cached, so quality wins.
``"none"``   one part: the mesh itself (pybullet then collides with its convex hull).

A mesh that is already convex -- no fold between adjacent faces deeper than
``convex_tolerance`` and the hull's excess volume over its area below the same
tolerance (see :func:`concavity`) -- stays one part whatever the method.  Every part returned is a closed convex hull.

Results are cached in ``cache_dir`` (default :func:`default_cache_dir`) under a key that
hashes the vertex and face arrays, the method, its parameters and the library version,
so a repeated ``prepare`` skips the slow step.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from gpnet.errors import MeshError
from gpnet.io.atomic import atomic_path

DECOMPOSITION_METHODS = ("auto", "vhacd", "coacd", "none")
AUTO_METHOD = "coacd"
CACHE_ENV = "GPNET_CACHE_DIR"


def default_cache_dir() -> Path:
    """``$GPNET_CACHE_DIR/decomposition`` if set, else ``~/.cache/gpnet/decomposition``."""
    root = os.environ.get(CACHE_ENV)
    base = Path(root).expanduser() if root else Path.home() / ".cache" / "gpnet"
    return base / "decomposition"


@dataclass(frozen=True)
class Decomposition:
    """``parts``: closed convex meshes (same frame/units as the input); ``method`` that
    produced them ("convex" when the input was kept whole); ``seconds`` of computation
    (as first measured, also when read from the cache); ``cached``: read from cache."""

    parts: list
    method: str
    seconds: float
    cached: bool


def coacd_available() -> bool:
    """Whether coacd is installed (checked without importing it: see vhacd_decompose)."""
    import importlib.util

    return importlib.util.find_spec("coacd") is not None


def resolve_method(method: str) -> str:
    """Map "auto" to a concrete method available here."""
    if method not in DECOMPOSITION_METHODS:
        raise ValueError(f"unknown decomposition method {method!r}")
    if method == "auto":
        return AUTO_METHOD if AUTO_METHOD != "coacd" or coacd_available() else "vhacd"
    if method == "coacd" and not coacd_available():
        raise MeshError("decomposition='coacd' needs the coacd package (pip install coacd)")
    return method


def hull_depths(points: np.ndarray, hull: trimesh.Trimesh, chunk: int = 4096) -> np.ndarray:
    """Depth (N,) metres of each point below the surface of the convex ``hull``.

    Depth = min over hull planes of the distance to the plane, positive inside; 0 for a
    hull vertex. Chunked so memory stays at ``chunk x faces`` floats.
    """
    normals = hull.face_normals
    offsets = np.einsum("ij,ij->i", normals, hull.triangles[:, 0])
    out = np.empty(len(points))
    for start in range(0, len(points), chunk):
        block = points[start : start + chunk]
        out[start : start + chunk] = (offsets[None, :] - block @ normals.T).min(axis=1)
    return out


def concavity(mesh: trimesh.Trimesh) -> float:
    """Convexity defect of a closed mesh in its units (0 for a convex mesh).

    The larger of (a) the worst local fold: over all pairs of adjacent faces, how far the
    unshared vertex of one lies outside the plane of the other (a closed, connected
    surface that is locally convex everywhere is convex), and (b) the hull's excess
    volume divided by its area (the mean gap between hull and mesh). A mesh of several
    disconnected bodies is never convex (``inf``).
    """
    if mesh.body_count > 1:
        return float("inf")
    projections = mesh.face_adjacency_projections
    fold = float(projections.max(initial=0.0)) if len(projections) else 0.0
    hull = mesh.convex_hull
    excess = max(float(hull.volume) - float(mesh.volume), 0.0) / max(float(hull.area), 1e-300)
    return max(fold, excess, 0.0)


def is_convex(mesh: trimesh.Trimesh, tolerance: float) -> bool:
    """True when :func:`concavity` <= ``tolerance`` (same units as the mesh)."""
    return concavity(mesh) <= tolerance


def convex_parts(pieces: list[tuple[np.ndarray, np.ndarray]] | list[trimesh.Trimesh]) -> list[trimesh.Trimesh]:
    """Convex hulls of the pieces, dropping those without volume."""
    parts = []
    for piece in pieces:
        vertices = piece.vertices if isinstance(piece, trimesh.Trimesh) else np.asarray(piece[0], dtype=np.float64)
        if len(vertices) < 4:
            continue
        try:
            hull = trimesh.convex.convex_hull(vertices)
        except Exception:  # qhull fails on flat point sets: no volume, no collision part
            continue
        if hull.volume > 0 and hull.is_watertight:
            parts.append(hull)
    return parts


@contextlib.contextmanager
def _silenced_stdout():
    """Redirect the C-level stdout (V-HACD prints progress) to /dev/null."""
    try:
        fd = os.dup(1)
    except OSError:
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(fd, 1)
        os.close(fd)


def _run_vhacd(source: str, target: str, log: str, resolution: int) -> None:
    from gpnet.sim.world import import_pybullet

    pybullet = import_pybullet()

    with _silenced_stdout():
        pybullet.vhacd(source, target, log, resolution=int(resolution))


def vhacd_decompose(mesh: trimesh.Trimesh, resolution: int = 100_000) -> list[trimesh.Trimesh]:
    """Convex parts of ``mesh`` by pybullet's V-HACD (runs in a temporary folder).

    Once coacd is imported, ``pybullet.vhacd`` in the same process silently returns no
    hulls (the two libraries clash; measured with pybullet 3.2.7 and coacd 1.0.14), so it
    then runs in a fresh interpreter.
    """
    import subprocess
    import sys

    from gpnet.objects.loading import load_obj_groups

    with tempfile.TemporaryDirectory(prefix="gpnet-vhacd-") as tmp:
        source, target, log = (os.path.join(tmp, n) for n in ("in.obj", "out.obj", "log.txt"))
        mesh.export(source)
        if "coacd" in sys.modules:
            code = "import sys; from gpnet.objects.decompose import _run_vhacd as r; r(*sys.argv[1:4], int(sys.argv[4]))"
            subprocess.run([sys.executable, "-c", code, source, target, log, str(int(resolution))],
                           check=False, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        else:
            _run_vhacd(source, target, log, resolution)
        if not os.path.exists(target):
            raise MeshError("V-HACD produced no output")
        return convex_parts(load_obj_groups(target))


# CoACD search settings: its defaults (resolution 2000, 150 MCTS iterations, 20 nodes)
# took 12x longer (45 s vs 3.8 s on a loaded 2-core box) for 0.06 more IoU (0.89 vs 0.83)
# on the synthetic glass; see benchmarks/objects.py --compare for CoACD vs V-HACD.
COACD_SEARCH = {"preprocess_resolution": 30, "resolution": 1000, "mcts_iterations": 60, "mcts_nodes": 10}


def coacd_decompose(mesh: trimesh.Trimesh, threshold: float = 0.05, max_parts: int = 32, seed: int = 0) -> list[trimesh.Trimesh]:
    """Convex parts of ``mesh`` by CoACD (concavity ``threshold`` relative to its size,
    at most ``max_parts`` hulls). Seeded, yet CoACD results were seen to differ between
    runs here; the cache keeps one result per mesh."""
    import coacd

    coacd.set_log_level("error")
    pieces = coacd.run_coacd(
        coacd.Mesh(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int32)),
        threshold=float(threshold), max_convex_hull=int(max_parts), seed=int(seed), **COACD_SEARCH,
    )
    return convex_parts(pieces)


def _library_version(method: str) -> str:
    if method == "coacd":
        from importlib.metadata import version

        return f"coacd-{version('coacd')}"
    if method == "vhacd":
        from importlib.metadata import version

        return f"pybullet-{version('pybullet')}"
    return method


def cache_key(mesh: trimesh.Trimesh, method: str, params: dict) -> str:
    """sha256 over the vertex/face arrays, the method, its parameters and library version."""
    digest = hashlib.sha256()
    digest.update(json.dumps({"method": method, "params": params, "lib": _library_version(method)}, sort_keys=True).encode())
    digest.update(np.ascontiguousarray(mesh.vertices, dtype="<f8").tobytes())
    digest.update(np.ascontiguousarray(mesh.faces, dtype="<i8").tobytes())
    return digest.hexdigest()


def _save_parts(path: Path, parts: list[trimesh.Trimesh], seconds: float) -> None:
    vertices = np.concatenate([p.vertices for p in parts]) if parts else np.zeros((0, 3))
    faces = np.concatenate([p.faces for p in parts]) if parts else np.zeros((0, 3), np.int64)
    vcount = np.array([len(p.vertices) for p in parts], dtype=np.int64)
    fcount = np.array([len(p.faces) for p in parts], dtype=np.int64)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as handle:
            np.savez(handle, vertices=vertices, faces=faces, vcount=vcount, fcount=fcount, seconds=np.float64(seconds))


def _load_parts(path: Path) -> tuple[list[trimesh.Trimesh], float] | None:
    try:
        with np.load(path) as data:
            vertices, faces = data["vertices"], data["faces"]
            vsplit = np.cumsum(data["vcount"])[:-1]
            fsplit = np.cumsum(data["fcount"])[:-1]
            seconds = float(data["seconds"])
    except Exception:  # a corrupt cache entry is recomputed, never trusted
        return None
    parts = [
        trimesh.Trimesh(v, f, process=False)
        for v, f in zip(np.split(vertices, vsplit), np.split(faces, fsplit))
    ]
    return parts, seconds


def decompose(
    mesh: trimesh.Trimesh,
    method: str = "auto",
    *,
    convex_tolerance: float = 1e-3,
    vhacd_resolution: int = 100_000,
    coacd_threshold: float = 0.05,
    max_parts: int = 32,
    cache_dir: str | Path | None = None,
    use_cache: bool = True,
) -> Decomposition:
    """Convex collision parts of the closed ``mesh`` (see the module docstring).

    ``convex_tolerance`` is in the mesh's units (metres for a normalised mesh).
    """
    if is_convex(mesh, convex_tolerance):
        return Decomposition(parts=[mesh.copy()], method="convex", seconds=0.0, cached=False)
    method = resolve_method(method)
    if method == "none":
        return Decomposition(parts=[mesh.copy()], method="none", seconds=0.0, cached=False)
    params = {"resolution": int(vhacd_resolution)} if method == "vhacd" else {"threshold": float(coacd_threshold), "max_parts": int(max_parts), **COACD_SEARCH}
    path = None
    if use_cache:
        folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
        path = folder / method / f"{cache_key(mesh, method, params)}.npz"
        if path.exists():
            hit = _load_parts(path)
            if hit is not None and hit[0]:
                return Decomposition(parts=hit[0], method=method, seconds=hit[1], cached=True)
    start = time.perf_counter()
    if method == "vhacd":
        parts = vhacd_decompose(mesh, vhacd_resolution)
    else:
        parts = coacd_decompose(mesh, coacd_threshold, max_parts)
    seconds = time.perf_counter() - start
    if not parts:
        raise MeshError(f"{method} decomposition produced no convex part with volume")
    if path is not None:
        with contextlib.suppress(OSError):  # an unwritable cache only costs time
            _save_parts(path, parts, seconds)
    return Decomposition(parts=parts, method=method, seconds=seconds, cached=False)


def inside_parts(points: np.ndarray, parts: list[trimesh.Trimesh]) -> np.ndarray:
    """(N,) bool: point inside at least one convex part."""
    inside = np.zeros(len(points), dtype=bool)
    for part in parts:
        inside |= hull_depths(points, part) >= 0.0
    return inside


def decomposition_iou(mesh: trimesh.Trimesh, parts: list[trimesh.Trimesh], samples: int, rng: np.random.Generator) -> float:
    """Volume IoU of the union of ``parts`` with ``mesh``, estimated from ``samples``
    uniform points in the joint bounding box (quality measure of a decomposition)."""
    bounds = np.vstack([mesh.bounds] + [p.bounds for p in parts])
    lo, hi = bounds.min(axis=0), bounds.max(axis=0)
    points = rng.uniform(lo, hi, size=(samples, 3))
    in_mesh = mesh.contains(points)
    in_parts = inside_parts(points, parts)
    union = np.count_nonzero(in_mesh | in_parts)
    return float(np.count_nonzero(in_mesh & in_parts) / union) if union else 0.0
