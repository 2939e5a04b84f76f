"""Mesh repair for object preparation: a closed solid from what the strict clean-up refuses.

:func:`gpnet.objects.loading.repair_mesh` (the strict clean-up) merges, drops degenerate
faces, fixes winding and fills small holes, and refuses the rest.  ShapeNet-style meshes
are routinely non-manifold, open, self-intersecting or triangle soup, so
:func:`repair_solid` tries repairs in a fixed order and keeps the first one that is
*faithful* to the input (below), refusing the mesh only when none is:

====================  ===========================================================  ===============
method                what it does                                                  repairs
====================  ===========================================================  ===============
``none``              the strict clean-up was enough (one body, or bodies that do  --
                      not overlap)
``union``             the clean-up gave closed bodies that overlap: their boolean  self-intersecting
                      union (manifold3d), so no volume is counted twice            bodies
``bodies``            the bodies as stored (2 to ``MAX_BODIES``), each cleaned     touching or
                      alone (welded and hole-filled if need be), then united       open parts
``weld``              vertices within ``WELD_TOLERANCE`` x the bbox diagonal are   unwelded soup,
                      merged, then the strict clean-up                             cracks
``fill-holes``        weld, then every hole is closed with a fan (any size)        open surfaces
``coincident-faces``  weld, then faces lying on another face (a face stored twice  duplicated faces
                      with another triangulation) are dropped, then fill-holes     (non-manifold)
``voxel``             the surface is voxelised (``voxels`` cells along the         anything else
                      longest side), filled, and re-meshed by manifold3d's level
                      set (half a voxel inside the filled cells' boundary)
====================  ===========================================================  ===============

Every result is closed, consistently wound, outward and a valid manifold3d solid; several
bodies are united.

**Fidelity** of a repair, against the input after welding and clean-up (its *reference*):

* ``iou``: volume IoU between the repaired solid and the reference's implied solid, the
  points whose generalised winding number is >= 0.5 (Jacobson et al. 2013: well defined for
  open, non-manifold and overlapping surfaces), estimated on one seeded uniform point per
  cell of a grid over the bounding box padded by 2 % of its diagonal (1,000 to 4,096
  points; fewer for meshes with many faces, the cost being points x faces);
* ``hausdorff``: symmetric Hausdorff distance between surface samples of the reference
  (those on the implied solid's boundary: internal walls and dangling fins are left out)
  and of the repaired mesh, to the other surface;
* ``hausdorff_from_input``: its directed half, reference -> repaired (no input boundary
  lies farther than this from the result).

A repair is faithful when ``iou >= min_iou`` (default ``MIN_IOU`` = 0.9) and
``hausdorff_from_input <= max_hausdorff x diagonal`` (default ``MAX_HAUSDORFF`` = 2 % of the
input's bounding-box diagonal).  The other direction is recorded, not gated: closing a
hole adds a cap far from every input sample (a cube's missing side: half its side length),
and the IoU bounds what such caps add.  All distances are in source units.

Not detected: a single body that passes through itself (its edges are manifold; only
separate overlapping bodies are united).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from gpnet.errors import MeshError
from gpnet.objects.loading import boundary_edges, check_mesh_arrays, clean_mesh, repair_mesh

REPAIR_METHODS = ("none", "union", "bodies", "weld", "fill-holes", "coincident-faces", "voxel")
MAX_HAUSDORFF = 0.02   # fraction of the bounding-box diagonal
MIN_IOU = 0.9
VOXELS = 64            # voxel remesh: cells along the longest bounding-box side
MAX_BODIES = 256       # most bodies repaired one by one
VOXEL_CLOSING = 2      # voxel remesh: gaps up to about twice this many cells are bridged
WELD_TOLERANCE = 1e-5  # fraction of the bounding-box diagonal
SURFACE_SAMPLES = 1000             # per surface for the Hausdorff distances (fewer input samples for big meshes)
_VOLUME_POINTS = (1000, 4096)      # IoU points: fewest, most
_VOLUME_POINT_BUDGET = 8_000_000   # points x faces of the IoU winding numbers
_CHUNK = 400_000                   # points x faces per vectorised block


@dataclass(frozen=True)
class Fidelity:
    """How close a repair is to its input (see the module docstring); distances in source units."""

    hausdorff: float
    hausdorff_from_input: float
    iou: float
    diagonal: float

    def faithful(self, max_hausdorff: float = MAX_HAUSDORFF, min_iou: float = MIN_IOU) -> bool:
        return self.iou >= min_iou and self.hausdorff_from_input <= max_hausdorff * self.diagonal

    def as_dict(self, scale: float = 1.0) -> dict[str, float]:
        """JSON-ready; distances multiplied by ``scale`` (e.g. source -> object frame)."""
        return {"hausdorff": self.hausdorff * scale, "hausdorff_from_input": self.hausdorff_from_input * scale,
                "iou": self.iou}


@dataclass(frozen=True)
class RepairResult:
    """Outcome of :func:`repair_solid`.

    mesh: closed, outward solid (source units); method: one of ``REPAIR_METHODS``;
    problem: why the strict clean-up refused the input ("" when it did not, or when only
    an overlap was united); fidelity: None for ``none``; rejected: ``"method: reason"`` of
    the repairs tried before, in order; bodies: the closed bodies of ``bodies`` (else None);
    united: how those were joined (``"union"``, or ``"concatenation"`` when manifold3d failed).
    """

    mesh: trimesh.Trimesh
    method: str
    problem: str = ""
    fidelity: Fidelity | None = None
    rejected: tuple[str, ...] = ()
    bodies: list[trimesh.Trimesh] | None = field(default=None, repr=False)
    united: str = ""

    def as_dict(self, scale: float = 1.0, max_hausdorff: float = MAX_HAUSDORFF, min_iou: float = MIN_IOU) -> dict:
        """The ``repair`` block of object.json (distances in metres after ``scale``)."""
        out: dict = {"method": self.method}
        if self.problem:
            out["problem"] = self.problem
        if self.fidelity is not None:
            out.update(self.fidelity.as_dict(scale))
            out["max_hausdorff"] = max_hausdorff * self.fidelity.diagonal * scale
            out["min_iou"] = min_iou
        if self.rejected:
            out["rejected"] = list(self.rejected)
        return out


# ------------------------------------------------------------------ geometry helpers
def winding_numbers(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Generalised winding number ``(P,)`` of triangles ``faces`` (F, 3) int over
    ``vertices`` (V, 3) at ``points`` (P, 3) (same units): the signed solid angle they
    subtend over 4 pi (van Oosterom and Strackee). 1 inside a closed outward surface, 0
    outside, and a smooth value in between for open or non-manifold surfaces.

    Every per-pair term is expanded into per-face constants and point-face dot products
    (matrix products), coordinates taken about the triangles' bounding-box centre.
    """
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    centre = 0.5 * (tri.reshape(-1, 3).min(0) + tri.reshape(-1, 3).max(0))
    v0, v1, v2 = (tri[:, k] - centre for k in range(3))
    det = np.einsum("fi,fi->f", v0, np.cross(v1, v2))
    normal = np.cross(v0, v1) + np.cross(v1, v2) + np.cross(v2, v0)
    sq = [np.einsum("fi,fi->f", v, v) for v in (v0, v1, v2)]
    d01, d12, d20 = (np.einsum("fi,fi->f", a, b) for a, b in ((v0, v1), (v1, v2), (v2, v0)))
    s01, s12, s20 = v0 + v1, v1 + v2, v2 + v0
    out = np.zeros(len(points))
    step = max(1, _CHUNK // max(len(tri), 1))
    for start in range(0, len(points), step):
        p = points[start:start + step] - centre
        pp = np.einsum("pi,pi->p", p, p)[:, None]
        la, lb, lc = (np.sqrt(np.maximum(q[None] - 2.0 * (p @ v.T) + pp, 0.0)) for q, v in zip(sq, (v0, v1, v2)))
        num = det[None] - p @ normal.T
        ab = d01[None] - p @ s01.T + pp
        bc = d12[None] - p @ s12.T + pp
        ca = d20[None] - p @ s20.T + pp
        den = la * lb * lc + ab * lc + bc * la + ca * lb
        out[start:start + step] = np.arctan2(num, den).sum(axis=1) / (2.0 * math.pi)
    return out


def weld_vertices(mesh: trimesh.Trimesh, tolerance: float) -> trimesh.Trimesh:
    """A copy of ``mesh`` whose vertices closer than ``tolerance`` (source units) are one
    (clusters by single linkage; each takes its lowest-index vertex's position)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    pairs = cKDTree(vertices).query_pairs(tolerance, output_type="ndarray")
    n = len(vertices)
    if len(pairs) == 0:
        return trimesh.Trimesh(vertices.copy(), np.asarray(mesh.faces).copy(), process=False)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    first = np.full(label.max() + 1, n)
    np.minimum.at(first, label, np.arange(n))
    faces = first[label][np.asarray(mesh.faces)]
    return trimesh.Trimesh(vertices, faces, process=False)


def boundary_loops(faces: np.ndarray) -> list[list[int]]:
    """The holes of a surface ``faces`` (F, 3) int as simple vertex cycles: each list
    follows directed boundary edges (u, v) in the order the faces list them. Two holes that
    touch at a vertex are two cycles; a boundary path that does not close is left out."""
    out: dict[int, list[int]] = {}
    for u, v in boundary_edges(np.asarray(faces)).tolist():
        out.setdefault(u, []).append(v)
    loops: list[list[int]] = []
    while out:
        start = min(out)
        stack, on_stack = [start], {start: 0}
        while stack:
            nxt = out.get(stack[-1])
            if not nxt:
                break  # closed (only the start is left) or a dead end: the partial path is dropped
            v = nxt.pop()
            if not nxt:
                del out[stack[-1]]
            if v in on_stack:  # a cycle: cut it off and walk on from v
                i = on_stack[v]
                loops.append(stack[i:])
                for w in stack[i + 1:]:
                    del on_stack[w]
                del stack[i + 1:]
            else:
                on_stack[v] = len(stack)
                stack.append(v)
    return loops


def fill_all_holes(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, int]:
    """Close every boundary cycle (:func:`boundary_loops`) with a fan around its centroid,
    wound to match the surrounding faces. Returns (mesh, holes filled)."""
    loops = boundary_loops(mesh.faces)
    if not loops:
        return mesh, 0
    vertices, faces = [np.asarray(mesh.vertices)], [np.asarray(mesh.faces)]
    n = len(mesh.vertices)
    for k, loop in enumerate(loops):
        ring = np.asarray(loop)
        vertices.append(mesh.vertices[ring].mean(axis=0, keepdims=True))
        faces.append(np.column_stack([np.roll(ring, -1), ring, np.full(len(ring), n + k)]))
    return trimesh.Trimesh(np.vstack(vertices), np.vstack(faces), process=False), len(loops)


def non_manifold_edges(faces: np.ndarray) -> np.ndarray:
    """Undirected edges ``(E, 2)`` int shared by more than two faces."""
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    return unique[counts > 2]


def drop_coincident_faces(mesh: trimesh.Trimesh, tolerance: float) -> tuple[trimesh.Trimesh, int]:
    """Drop faces on non-manifold edges whose centroid lies (within ``tolerance``) on
    another kept, parallel face: the second copy of a surface stored twice, e.g. with a
    different triangulation. Faces are visited in index order. Returns (mesh, dropped)."""
    faces = np.asarray(mesh.faces)
    bad = non_manifold_edges(faces)
    if len(bad) == 0:
        return mesh, 0
    edges = np.sort(np.stack([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], axis=1), axis=2)
    bad_keys = {tuple(e) for e in bad.tolist()}
    candidates = [f for f in range(len(faces)) if any(tuple(e) in bad_keys for e in edges[f].tolist())]
    centroids = mesh.triangles_center
    normals = mesh.face_normals
    tree = mesh.triangles_tree
    keep = np.ones(len(faces), bool)
    for f in candidates:
        box = np.r_[centroids[f] - tolerance, centroids[f] + tolerance]
        others = [g for g in tree.intersection(box) if g != f and keep[g]]
        if not others:
            continue
        others = np.asarray(others)
        parallel = others[np.abs(normals[others] @ normals[f]) > 1.0 - 1e-6]
        if len(parallel) == 0:
            continue
        closest = trimesh.triangles.closest_point(mesh.triangles[parallel], np.repeat(centroids[f][None], len(parallel), 0))
        if (np.linalg.norm(closest - centroids[f], axis=1) <= tolerance).any():
            keep[f] = False
    out = mesh.copy()
    out.update_faces(keep)
    out.remove_unreferenced_vertices()
    return out, int((~keep).sum())


def _manifold_module():
    import manifold3d

    return manifold3d


def to_manifold(mesh: trimesh.Trimesh):
    """A manifold3d ``Manifold`` of ``mesh``; raises :class:`MeshError` if it is not an
    oriented 2-manifold."""
    m3d = _manifold_module()
    vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    if hasattr(m3d, "Mesh64"):
        data = m3d.Mesh64(vert_properties=vertices, tri_verts=np.ascontiguousarray(mesh.faces, dtype=np.uint64))
    else:  # manifold3d < 3: single precision only
        data = m3d.Mesh(vert_properties=vertices.astype(np.float32), tri_verts=np.ascontiguousarray(mesh.faces, dtype=np.uint32))
    try:
        solid = m3d.Manifold(data)
    except Exception as exc:  # ManifoldError: not an oriented 2-manifold
        raise MeshError(f"not a manifold solid ({str(exc).strip()[:80] or type(exc).__name__})") from None
    if str(solid.status()).split(".")[-1].lower().replace(" ", "") not in ("noerror",):
        raise MeshError(f"not a manifold solid ({solid.status()})")
    return solid


def from_manifold(solid) -> trimesh.Trimesh:
    """A :class:`trimesh.Trimesh` of a manifold3d ``Manifold`` (positions only)."""
    data = solid.to_mesh64() if hasattr(solid, "to_mesh64") else solid.to_mesh()
    vertices = np.asarray(data.vert_properties, dtype=np.float64)[:, :3]
    return trimesh.Trimesh(vertices, np.asarray(data.tri_verts, dtype=np.int64), process=False)


def union_bodies(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, bool]:
    """``(mesh, False)`` for one body or bodies that do not overlap, else ``(their
    boolean union, True)``. The bodies must be closed; raises :class:`MeshError` if
    manifold3d cannot take them."""
    bodies = mesh.split(only_watertight=False)
    if len(bodies) < 2:
        return mesh, False
    m3d = _manifold_module()
    solids = [to_manifold(b) for b in bodies]
    union = m3d.Manifold.batch_boolean(solids, m3d.OpType.Add)
    total = sum(s.volume() for s in solids)
    if abs(union.volume() - total) <= 1e-9 * max(total, 1e-300):
        return mesh, False
    return from_manifold(union), True


def union_meshes(parts: list[trimesh.Trimesh]) -> tuple[trimesh.Trimesh, str]:
    """Boolean union of closed meshes (no double-counted overlaps) and ``"union"``, or
    their concatenation and ``"concatenation"`` when manifold3d fails (``"single"`` for one)."""
    if len(parts) == 1:
        return parts[0].copy(), "single"
    try:
        union = trimesh.boolean.union(parts, engine="manifold")
        if union.is_watertight and union.volume > 0:
            return union, "union"
    except Exception:  # manifold3d failing on these parts: fall back to overlapping bodies
        pass
    return trimesh.util.concatenate(parts), "concatenation"


def _orient_bodies(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Each face-connected body turned so its signed volume (about its bbox centre) is >= 0."""
    out = mesh.copy()
    faces = out.faces.copy()
    labels = trimesh.graph.connected_component_labels(out.face_adjacency, node_count=len(faces))
    for label in np.unique(labels):
        sel = labels == label
        tri = out.vertices[faces[sel]]
        centre = 0.5 * (tri.reshape(-1, 3).min(0) + tri.reshape(-1, 3).max(0))
        a, b, c = tri[:, 0] - centre, tri[:, 1] - centre, tri[:, 2] - centre
        if np.einsum("ij,ij->i", a, np.cross(b, c)).sum() < 0:
            faces[sel] = faces[sel][:, ::-1]
    out.faces = faces
    return out


def voxel_remesh(mesh: trimesh.Trimesh, voxels: int = VOXELS, closing: int = VOXEL_CLOSING) -> trimesh.Trimesh:
    """Closed manifold remesh of ``mesh``'s volume: the surface is voxelised at pitch =
    longest side / ``voxels``; the cells it encloses are filled, gaps up to about
    ``2 closing`` cells wide bridged first (the surface cells dilated ``closing`` times, the
    outside flood-filled, the solid eroded back); and the half-voxel-inset boundary of the
    solid (a smoothed signed distance, trilinear) is re-meshed by manifold3d's level set.
    Raises :class:`MeshError` when nothing is left."""
    from scipy import ndimage

    pitch = float(mesh.extents.max()) / voxels
    grid = mesh.voxelized(pitch)
    pad = closing + 3
    surface = np.pad(np.asarray(grid.matrix, bool), pad)
    origin = np.asarray(grid.transform)[:3, 3] - pad * pitch  # centre of cell (0, 0, 0)
    cross = ndimage.generate_binary_structure(3, 1)
    walls = ndimage.binary_dilation(surface, cross, iterations=closing) if closing else surface
    labels, _ = ndimage.label(~walls, cross)
    solid = labels != labels[0, 0, 0]                  # everything the outside cannot reach
    if closing:
        solid = ndimage.binary_erosion(solid, cross, iterations=closing, border_value=0) | surface
    occupied = solid
    inside = ndimage.distance_transform_edt(occupied)
    outside = ndimage.distance_transform_edt(~occupied)
    signed = np.where(occupied, inside - 0.5, -(outside - 0.5))  # zero on the cells' faces, voxel units
    signed = ndimage.gaussian_filter(signed, sigma=0.7) - 0.5      # half a voxel inside
    nx, ny, nz = signed.shape
    values = signed.ravel().tolist()
    sx, sy = ny * nz, nz
    x0, y0, z0 = (float(v) for v in origin)
    inv = 1.0 / pitch

    def sdf(x: float, y: float, z: float) -> float:
        fx, fy, fz = (x - x0) * inv, (y - y0) * inv, (z - z0) * inv
        i, j, k = int(fx), int(fy), int(fz)
        if i < 0 or j < 0 or k < 0 or i >= nx - 1 or j >= ny - 1 or k >= nz - 1:
            return -1.0
        tx, ty, tz = fx - i, fy - j, fz - k
        b = i * sx + j * sy + k
        c00 = values[b] + (values[b + 1] - values[b]) * tz
        c01 = values[b + sy] + (values[b + sy + 1] - values[b + sy]) * tz
        c10 = values[b + sx] + (values[b + sx + 1] - values[b + sx]) * tz
        c11 = values[b + sx + sy] + (values[b + sx + sy + 1] - values[b + sx + sy]) * tz
        c0 = c00 + (c01 - c00) * ty
        c1 = c10 + (c11 - c10) * ty
        return c0 + (c1 - c0) * tx

    m3d = _manifold_module()
    top = origin + (np.array(signed.shape) - 1) * pitch
    solid = m3d.Manifold.level_set(sdf, [x0, y0, z0, *top.tolist()], 1.5 * pitch)
    if solid.is_empty() or solid.volume() <= 0:
        raise MeshError("the voxel remesh is empty (features thinner than a voxel)")
    return from_manifold(solid)


# ------------------------------------------------------------------ fidelity
class _Reference:
    """The input after welding and clean-up, with the samples fidelity is measured on."""

    def __init__(self, mesh: trimesh.Trimesh, diagonal: float, seed: int = 0):
        self.mesh = _orient_bodies(mesh)
        self.diagonal = diagonal
        rng = np.random.default_rng(seed)
        v, f = self.mesh.vertices, self.mesh.faces
        lo, hi = self.mesh.bounds
        pad = 0.02 * diagonal
        count = int(np.clip(_VOLUME_POINT_BUDGET // max(len(f), 1), *_VOLUME_POINTS))
        self.points = _stratified_points(lo - pad, hi + pad, count, rng)
        self.inside = winding_numbers(v, f, self.points) >= 0.5
        n_samples = int(np.clip(_VOLUME_POINT_BUDGET // max(2 * len(f), 1), 250, SURFACE_SAMPLES))
        samples, face = trimesh.sample.sample_surface(self.mesh, n_samples, seed=int(rng.integers(2**31)))
        eps = 1e-3 * diagonal
        normals = self.mesh.face_normals[face]
        sides = winding_numbers(v, f, np.vstack([samples + eps * normals, samples - eps * normals])) >= 0.5
        boundary = sides[: len(samples)] != sides[len(samples):]
        self.samples = samples[boundary] if boundary.any() else samples
        self.seed = int(rng.integers(2**31))

    def fidelity(self, repaired: trimesh.Trimesh) -> Fidelity:
        inside = _contains(repaired, self.points)
        union = int((inside | self.inside).sum())
        iou = float((inside & self.inside).sum() / union) if union else 0.0
        forward = float(trimesh.proximity.closest_point(repaired, self.samples)[1].max())
        back_samples, _ = trimesh.sample.sample_surface(repaired, SURFACE_SAMPLES, seed=self.seed)
        backward = float(trimesh.proximity.closest_point(self.mesh, back_samples)[1].max())
        return Fidelity(hausdorff=max(forward, backward), hausdorff_from_input=forward, iou=iou, diagonal=self.diagonal)


def _stratified_points(lo: np.ndarray, hi: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """About ``count`` points ``(P, 3)`` in the box [lo, hi]: one uniform point in each cell
    of a grid whose cells are near-cubes (at least one cell along each axis)."""
    extents = np.maximum(hi - lo, 1e-12)
    cell = (np.prod(extents) / count) ** (1.0 / 3.0)
    shape = np.maximum(np.round(extents / cell), 1).astype(int)
    index = np.stack(np.meshgrid(*(np.arange(n) for n in shape), indexing="ij"), -1).reshape(-1, 3)
    return lo + (index + rng.random(index.shape)) * (extents / shape)


def _contains(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    solid = to_manifold(mesh)
    if hasattr(solid, "winding_number"):
        return np.asarray(solid.winding_number(points)) != 0
    return mesh.contains(points)


def _closed_solid(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Checks a candidate (closed, consistent, positive volume, manifold3d accepts it) and
    unites overlapping bodies."""
    if not (mesh.is_watertight and mesh.is_winding_consistent):
        raise MeshError("the result is not closed")
    if mesh.volume < 0:
        mesh = mesh.copy()
        mesh.invert()
    to_manifold(mesh)
    return union_bodies(mesh)[0]


# ------------------------------------------------------------------ the repair
def _split_bodies(mesh: trimesh.Trimesh, name, problem: str, max_hole_fraction: float, fill: bool = False):
    """(union, how, bodies) of the bodies of a mesh as stored (face-connected through
    shared vertex indices), each made closed alone and then united: bodies that touch or
    overlap make non-manifold edges once their vertices are merged. Without ``fill`` only
    for such non-manifold input and with the strict clean-up per body; with it, for 2 to
    ``MAX_BODIES`` bodies, a body the clean-up refuses is welded and its holes filled.
    Raises :class:`MeshError` ("not several bodies", or the first body's reason)."""
    if not fill and "non-manifold" not in problem:
        raise MeshError("not several bodies")
    pieces = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).split(only_watertight=False)
    if len(pieces) < 2 or (fill and len(pieces) > MAX_BODIES):
        raise MeshError("not several bodies")
    repaired = []
    for k, body in enumerate(pieces):
        label = f"{name} (body {k})"
        try:
            repaired.append(repair_mesh(body, label, max_hole_fraction))
        except MeshError:
            if not fill:
                raise
            diagonal = check_mesh_arrays(body, label)
            closed = fill_all_holes(clean_mesh(weld_vertices(body, WELD_TOLERANCE * diagonal), diagonal, label))[0]
            repaired.append(repair_mesh(closed, label, 0.0))
    return *union_meshes(repaired), repaired


def _bodies_only(mesh, name, problem, max_hole_fraction, error) -> RepairResult:
    """``enabled=False``: touching closed bodies are still united (no fidelity check), the rest refused."""
    try:
        united, how, bodies = _split_bodies(mesh, name, problem, max_hole_fraction)
    except MeshError:
        raise error from None
    return RepairResult(united, "bodies", problem, None, (), bodies, how)


def repair_solid(
    mesh: trimesh.Trimesh,
    name: str | Path = "mesh",
    *,
    max_hole_fraction: float = 0.5,
    max_hausdorff: float = MAX_HAUSDORFF,
    min_iou: float = MIN_IOU,
    voxels: int = VOXELS,
    enabled: bool = True,
) -> RepairResult:
    """Make ``mesh`` (source units, unprocessed) a closed solid; see the module docstring.

    ``max_hole_fraction`` is the strict clean-up's; ``max_hausdorff`` (fraction of the
    bbox diagonal) and ``min_iou`` decide faithfulness; ``voxels`` is the voxel remesh's
    resolution; ``enabled=False`` keeps the behaviour without repair: the strict clean-up,
    touching closed bodies united, overlapping bodies kept as they are. Raises
    :class:`MeshError` with one line naming ``name``: for input no repair can use (empty,
    non-finite, flat), or when no repair is faithful (the clean-up's reason and each
    repair's shortfall).
    """
    diagonal = check_mesh_arrays(mesh, name)
    try:
        cleaned = repair_mesh(mesh, name, max_hole_fraction)
    except MeshError as error:
        problem = str(error)[len(f"{name}: "):] if str(error).startswith(f"{name}: ") else str(error)
        if not enabled:
            return _bodies_only(mesh, name, problem, max_hole_fraction, error)
    else:
        if not enabled:
            return RepairResult(cleaned, "none")
        try:
            united, overlapped = union_bodies(cleaned)
        except MeshError:
            return RepairResult(cleaned, "none")
        if not overlapped:
            return RepairResult(cleaned, "none")
        reference = _Reference(clean_mesh(mesh, diagonal, name), diagonal)
        return RepairResult(united, "union", "", reference.fidelity(united))

    welded = weld_vertices(mesh, WELD_TOLERANCE * diagonal)
    try:
        base = clean_mesh(welded, diagonal, name)
    except MeshError:
        base = None
    if base is None:  # every face degenerate once welded: only the unwelded input is left
        base = clean_mesh(mesh, diagonal, name)
    try:
        reference = _Reference(base, diagonal)
    except Exception as exc:  # a geometry library failing on odd input
        raise MeshError(f"{name}: {problem}; its repair's fidelity cannot be measured ({type(exc).__name__})") from None
    rejected: list[str] = []

    def bodies():
        return _split_bodies(mesh, name, problem, max_hole_fraction, fill=True)

    def weld():
        return repair_mesh(welded, name, max_hole_fraction), "", None

    def fill_holes():
        filled, count = fill_all_holes(base)
        if count == 0:
            raise MeshError(problem)
        return repair_mesh(filled, name, 0.0), "", None

    def coincident_faces():
        dropped, count = drop_coincident_faces(base, 1e-6 * diagonal)
        if count == 0:
            raise MeshError("no face lies on another")
        return repair_mesh(fill_all_holes(dropped)[0], name, 0.0), "", None

    def voxel():
        return voxel_remesh(base, voxels), "", None

    for method, attempt in (("bodies", bodies), ("weld", weld), ("fill-holes", fill_holes),
                            ("coincident-faces", coincident_faces), ("voxel", voxel)):
        try:
            candidate, united, pieces = attempt()
            candidate = _closed_solid(candidate) if method != "bodies" else candidate
            fidelity = reference.fidelity(candidate)
        except MeshError as exc:
            reason = str(exc)
            if reason.startswith(f"{name}: "):
                reason = reason[len(f"{name}: "):]
            if method != "bodies" or reason != "not several bodies":
                rejected.append(f"{method}: {reason}")
            continue
        except Exception as exc:  # a geometry library failing on odd input: try the next repair
            rejected.append(f"{method}: {type(exc).__name__}")
            continue
        if fidelity.faithful(max_hausdorff, min_iou):
            return RepairResult(candidate, method, problem, fidelity, tuple(rejected), pieces, united)
        rejected.append(f"{method}: IoU {fidelity.iou:.3f}, Hausdorff {fidelity.hausdorff_from_input / diagonal:.2%} "
                        f"of the diagonal (need IoU >= {min_iou:g}, <= {max_hausdorff:.0%})")
    raise MeshError(f"{name}: {problem}; no faithful repair ({'; '.join(rejected)})")
