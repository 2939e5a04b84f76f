"""Mesh loading, repair and rejection.

:func:`load_mesh` reads OBJ, STL, PLY, OFF and GLB/GLTF files with trimesh (a GLB scene is
flattened: every geometry, placed by its scene transform, is concatenated into one mesh),
repairs what can be repaired and raises :class:`gpnet.errors.MeshError` -- naming the file
and the reason -- for what cannot:

========================  ==================================================================
problem                   handling
========================  ==================================================================
missing / not a file      rejected
unknown suffix            rejected (supported: ``MESH_SUFFIXES``)
unreadable bytes          rejected ("cannot be read as <format> (...)"): an ``.stl`` must be
                          binary STL (size 84 + 50 x its triangle count) or ASCII STL text,
                          an ``.obj`` / ``.off`` text (UTF-8, or Latin-1 without control
                          bytes); other formats are checked by their readers
no faces                  rejected ("empty mesh")
NaN / inf coordinates     rejected ("non-finite vertex coordinates")
duplicate vertices        merged (exact coordinates)
degenerate faces          dropped (zero area or repeated vertex index)
duplicate faces           dropped
inconsistent winding      fixed (trimesh), normals point outwards (positive volume)
small holes               filled with a fan around the hole centroid, when the hole's
                          perimeter is at most ``max_hole_fraction`` x the bounding-box
                          diagonal
large holes / open sheet  rejected ("open surface ...")
non-manifold edges        rejected ("open surface: edges shared by more than two faces ...")
flat or zero volume       rejected ("zero volume ...")
========================  ==================================================================

This is the strict clean-up. Object preparation goes further: what it rejects for holes,
non-manifold edges, unwelded soup or overlapping bodies is repaired by
:func:`gpnet.objects.repair.repair_solid` when a faithful repair exists.

:func:`load_obj_groups` reads the ``o``/``g`` groups of an OBJ file as separate meshes: the
GPNet training meshes are convex decompositions stored that way (one closed, convex group
per part) and :mod:`gpnet.objects.prepare` keeps such groups as collision parts.

All coordinates are in the source file's units (normalisation happens later).
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
import trimesh

from gpnet.errors import MeshError

#: The mesh file suffixes gpnet reads (every stage that looks for meshes uses this list).
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".off", ".glb", ".gltf")

# Relative tolerances (fractions of the bounding-box diagonal).
_DEGENERATE_AREA = 1e-12  # a face whose area is below this x diagonal^2 is degenerate
_ZERO_VOLUME = 1e-9  # a mesh whose volume is below this x diagonal^3 has no volume


def _fail(path: Path | str, reason: str) -> MeshError:
    return MeshError(f"{path}: {reason}")


def read_raw_mesh(path: str | Path) -> trimesh.Trimesh:
    """Read ``path`` into one unprocessed :class:`trimesh.Trimesh` (no repair, no merging).

    Scenes (GLB, multi-object files) are flattened into one mesh in the scene's world
    frame. Raises :class:`MeshError` for a missing file, an unsupported suffix, bytes
    that trimesh cannot parse, or a file without triangles.
    """
    path = Path(path)
    if not path.exists():
        raise _fail(path, "file not found")
    if not path.is_file():
        raise _fail(path, "not a file")
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise _fail(path, f"unsupported mesh format {suffix or '(no suffix)'!r}; supported: {', '.join(MESH_SUFFIXES)}")
    data = path.read_bytes()
    if not data.strip():
        raise _fail(path, "empty mesh (the file is empty)")
    data = _parsable_bytes(path, suffix, data)
    try:
        # A .gltf may reference buffers next to it, so it is opened by path.
        source = str(path) if suffix == ".gltf" else io.BytesIO(data)
        loaded = trimesh.load(source, file_type=suffix[1:], process=False, maintain_order=True, force=None)
    except Exception as exc:  # trimesh raises many types for garbage bytes
        if isinstance(exc, ImportError):  # an optional decoder trimesh reaches for on odd bytes
            reason = "bytes that are not valid text"
        else:
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise _fail(path, f"cannot be read as {suffix[1:].upper()} ({reason[:120]})") from None
    mesh = _flatten(loaded)
    if mesh is None or len(mesh.faces) == 0:
        raise _fail(path, "empty mesh (no triangles)")
    return mesh


def _as_text(data: bytes) -> str | None:
    """``data`` decoded as text (UTF-8, else Latin-1 for legacy 8-bit comments and names),
    or None when it is binary (a NUL byte, or more than 1 % control characters)."""
    if b"\x00" in data:
        return None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        pass
    control = np.frombuffer(data, dtype=np.uint8)
    control = ((control < 0x09) | ((control > 0x0D) & (control < 0x20))).mean()
    return data.decode("latin-1") if control <= 0.01 else None


def _parsable_bytes(path: Path, suffix: str, data: bytes) -> bytes:
    """Refuse bytes that cannot be the format (one :class:`MeshError` line naming ``path``)
    before trimesh sees them; text formats are passed on as UTF-8.

    A binary STL is recognised by its size (84 + 50 x the header's triangle count);
    anything else named ``.stl`` must be ASCII STL text. OBJ and OFF must be text.
    Other formats are checked by their readers.
    """
    kind = suffix[1:].upper()
    if suffix == ".stl":
        count = int.from_bytes(data[80:84], "little") if len(data) >= 84 else -1
        if count >= 0 and 84 + 50 * count == len(data):
            return data
        text = _as_text(data)
        if text is None or not text.lstrip().lower().startswith("solid"):
            size = f"its header's {count} triangles need {84 + 50 * count} bytes" if count >= 0 else "shorter than an 84-byte header"
            raise _fail(path, f"cannot be read as STL (not binary STL: {len(data)} bytes, {size}; not ASCII STL text either)")
        return text.encode("utf-8")
    if suffix in (".obj", ".off"):
        text = _as_text(data)
        if text is None:
            raise _fail(path, f"cannot be read as {kind} (binary data, not {kind} text)")
        return text.encode("utf-8")
    return data


def _flatten(loaded) -> trimesh.Trimesh | None:
    """One Trimesh from a Trimesh or a Scene (geometries placed by their transforms)."""
    if isinstance(loaded, trimesh.Trimesh):
        return loaded
    if isinstance(loaded, trimesh.Scene):
        meshes = []
        for node in loaded.graph.nodes_geometry:
            transform, name = loaded.graph[node]
            geometry = loaded.geometry.get(name)
            if isinstance(geometry, trimesh.Trimesh) and len(geometry.faces):
                placed = trimesh.Trimesh(geometry.vertices.copy(), geometry.faces.copy(), process=False)
                placed.apply_transform(transform)
                meshes.append(placed)
        if not meshes:
            return None
        return trimesh.util.concatenate(meshes) if len(meshes) > 1 else meshes[0]
    return None


def boundary_edges(faces: np.ndarray) -> np.ndarray:
    """Directed edges (E, 2) int that belong to exactly one face (the mesh boundary).

    Each row is (u, v) in the order the owning face lists them, so a face (v, u, c)
    closing it has the opposite, matching winding.
    """
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    undirected = np.sort(directed, axis=1)
    _, inverse, counts = np.unique(undirected, axis=0, return_inverse=True, return_counts=True)
    return directed[counts[inverse.reshape(-1)] == 1]


def fill_small_holes(mesh: trimesh.Trimesh, max_perimeter: float) -> tuple[trimesh.Trimesh, int, float]:
    """Close every boundary loop whose perimeter is <= ``max_perimeter`` with a fan.

    Each loop (a connected component of the boundary edges) gets one new vertex at its
    centroid and one triangle per boundary edge, wound to match the surrounding faces.
    Returns ``(mesh, holes_filled, largest_unfilled_perimeter)`` (0.0 when all closed).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    edges = boundary_edges(mesh.faces)
    if len(edges) == 0:
        return mesh, 0, 0.0
    n = len(mesh.vertices)
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    _, vertex_label = connected_components(graph, directed=False)
    edge_label = vertex_label[edges[:, 0]]
    loops, edge_loop = np.unique(edge_label, return_inverse=True)
    lengths = np.linalg.norm(mesh.vertices[edges[:, 0]] - mesh.vertices[edges[:, 1]], axis=1)
    perimeter = np.bincount(edge_loop, weights=lengths, minlength=len(loops))
    fill = perimeter <= max_perimeter
    largest_unfilled = float(perimeter[~fill].max()) if (~fill).any() else 0.0
    if not fill.any():
        return mesh, 0, largest_unfilled
    # Loop centroid = mean of its distinct vertices.
    keep = fill[edge_loop]
    loop_index = np.cumsum(fill) - 1  # index of each filled loop among the new vertices
    sums = np.zeros((len(loops), 3))
    np.add.at(sums, edge_loop, mesh.vertices[edges[:, 0]])
    counts = np.bincount(edge_loop, minlength=len(loops))[:, None]
    centroids = (sums / counts)[fill]
    centre_index = n + loop_index[edge_loop[keep]]
    new_faces = np.column_stack([edges[keep, 1], edges[keep, 0], centre_index])
    filled = trimesh.Trimesh(
        np.vstack([mesh.vertices, centroids]), np.vstack([mesh.faces, new_faces]), process=False
    )
    return filled, int(fill.sum()), largest_unfilled


def check_mesh_arrays(mesh: trimesh.Trimesh, name: str | Path = "mesh") -> float:
    """Refuse input no repair can use; return the bounding-box diagonal (source units).

    Raises :class:`MeshError` for no faces, NaN/inf coordinates, face indices out of
    range, all vertices coinciding, or all vertices in one plane (a flat mesh has no
    volume to recover). The diagonal is over the vertices the faces use.
    """
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    if len(faces) == 0 or len(vertices) == 0:
        raise _fail(name, "empty mesh (no triangles)")
    if not np.isfinite(vertices).all():
        bad = int((~np.isfinite(vertices)).any(axis=1).sum())
        raise _fail(name, f"non-finite vertex coordinates (NaN or inf in {bad} of {len(vertices)} vertices)")
    if faces.min() < 0 or faces.max() >= len(vertices):
        raise _fail(name, "face indices out of range")
    used = vertices[np.unique(faces)]
    extents = used.max(axis=0) - used.min(axis=0)
    diagonal = float(np.linalg.norm(extents))
    if diagonal == 0.0:
        raise _fail(name, "zero volume (all vertices coincide)")
    if extents.min() <= 1e-9 * diagonal:
        raise _fail(name, "zero volume (the mesh is flat: all vertices lie in a plane)")
    return diagonal


def clean_mesh(mesh: trimesh.Trimesh, diagonal: float, name: str | Path = "mesh") -> trimesh.Trimesh:
    """Merge duplicate vertices (exact), drop degenerate and duplicate faces and unused
    vertices, make the winding consistent where the surface allows. No hole filling, no
    orientation: the result may still be open or non-manifold. ``diagonal`` (source
    units) scales the degenerate-area tolerance. Returns a new mesh."""
    work = trimesh.Trimesh(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64), process=False)
    work.merge_vertices(merge_tex=True, merge_norm=True)
    f = work.faces
    repeated = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])
    tiny = work.area_faces <= _DEGENERATE_AREA * diagonal**2
    work.update_faces(~(repeated | tiny))
    work.update_faces(work.unique_faces())
    work.remove_unreferenced_vertices()
    if len(work.faces) == 0:
        raise _fail(name, "empty mesh (every face is degenerate)")
    trimesh.repair.fix_winding(work)
    return work


def repair_mesh(mesh: trimesh.Trimesh, name: str | Path = "mesh", max_hole_fraction: float = 0.5) -> trimesh.Trimesh:
    """Repair ``mesh`` into a closed, outward-oriented volume, or raise :class:`MeshError`.

    Steps: reject non-finite coordinates; merge duplicate vertices; drop degenerate and
    duplicate faces and unreferenced vertices; reject flat meshes; fix winding; fill holes
    whose perimeter is <= ``max_hole_fraction`` x bounding-box diagonal; reject what is
    still open; orient outwards; reject zero volume. ``name`` only labels error messages.
    Returns a new mesh (same units as the input). This is the strict clean-up:
    :func:`gpnet.objects.repair.repair_solid` goes further for what it refuses.
    """
    diagonal = check_mesh_arrays(mesh, name)
    work = clean_mesh(mesh, diagonal, name)
    if not work.is_watertight:
        work, _, largest = fill_small_holes(work, max_hole_fraction * diagonal)
        work.merge_vertices()
        trimesh.repair.fix_winding(work)
        if not work.is_watertight:
            if largest > 0:
                reason = (
                    f"open surface: a hole with perimeter {largest:.4g} exceeds "
                    f"{max_hole_fraction:g} x the bounding-box diagonal ({diagonal:.4g}) and was not filled"
                )
            else:
                reason = "open surface: edges shared by more than two faces (non-manifold) cannot be closed"
            raise _fail(name, reason)
    if not work.is_winding_consistent:
        raise _fail(name, "inconsistent face winding that could not be fixed")
    volume = float(work.volume)
    if volume < 0:
        work.invert()
        volume = -volume
    if not math.isfinite(volume) or volume <= _ZERO_VOLUME * diagonal**3:
        raise _fail(name, f"zero volume (enclosed volume {volume:.3g} for bounding-box diagonal {diagonal:.3g})")
    work.fix_normals()
    if work.volume < 0:  # fix_normals may flip a body; keep the whole mesh outward
        work.invert()
    return work


def load_mesh(path: str | Path, max_hole_fraction: float = 0.5) -> trimesh.Trimesh:
    """Load ``path`` (OBJ/STL/PLY/OFF/GLB/GLTF), repair it and return a closed mesh.

    Coordinates stay in the file's units; see the module docstring for what is
    repaired and what raises :class:`MeshError` (whose message names the file).
    """
    path = Path(path)
    return repair_mesh(read_raw_mesh(path), path, max_hole_fraction=max_hole_fraction)


def _obj_index(token: str, count: int) -> int:
    value = int(token.split("/")[0])
    return value - 1 if value > 0 else count + value


def load_obj_groups(path: str | Path) -> list[trimesh.Trimesh]:
    """The ``o``/``g`` groups of an OBJ file, each as its own unprocessed mesh.

    Polygons are fan-triangulated; negative (relative) indices are resolved. A file
    without group statements gives one group. Groups without faces are dropped.
    Raises :class:`MeshError` for unreadable text or bad indices.
    """
    path = Path(path)
    vertices: list[tuple[float, float, float]] = []
    groups: list[list[tuple[int, int, int]]] = [[]]
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except (OSError, UnicodeDecodeError) as exc:
        raise _fail(path, f"cannot be read as OBJ text ({type(exc).__name__})") from None
    try:
        for line in text.splitlines():
            parts = line.split()
            if not parts:
                continue
            key = parts[0]
            if key == "v":
                vertices.append((float(parts[1]), float(parts[2]), float(parts[3])))
            elif key == "f":
                idx = [_obj_index(t, len(vertices)) for t in parts[1:]]
                groups[-1].extend((idx[0], idx[k], idx[k + 1]) for k in range(1, len(idx) - 1))
            elif key in ("o", "g") and groups[-1]:
                groups.append([])
    except (ValueError, IndexError) as exc:
        raise _fail(path, f"malformed OBJ line ({exc})") from None
    vertex_array = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    meshes = []
    for faces in groups:
        if not faces:
            continue
        face_array = np.asarray(faces, dtype=np.int64)
        if face_array.min() < 0 or face_array.max() >= len(vertex_array):
            raise _fail(path, "OBJ face index out of range")
        used, local = np.unique(face_array, return_inverse=True)
        meshes.append(trimesh.Trimesh(vertex_array[used], local.reshape(-1, 3), process=False))
    return meshes
