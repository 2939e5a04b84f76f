"""A solid given as the union of closed convex parts (a convex decomposition), by face planes.

GPNet's training meshes are convex decompositions: overlapping closed convex pieces whose
concatenation has internal faces, often coplanar where two pieces were cut apart.  Ray
casting on such a surface needs the *union*: here every part is the intersection of its
face half-spaces ``n·x <= offset``, a ray meets a part in one interval ``[t_in, t_out]``
(exact, from the planes), and the ray leaves the union where the chain of overlapping
intervals that starts at the ray's origin ends.  Decompositions leave tiny gaps between
pieces (GPNet's: a few µm), so intervals less than ``gap = 1e-3 × scale`` apart are chained
(0.15 mm on a 15 cm object; a physically meaningless slit).

Frames: the parts' own (object) frame, metres.  Planes are outward unit normals.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gpnet.errors import InputError, MeshError

_CHUNK = 4_000_000  # rays × planes per chunk
_TOLERANCE = 1e-7   # relative to the union's bounding-box diagonal: rounding
_GAP = 1e-3         # relative: the widest slit between parts that still counts as solid


@dataclasses.dataclass(frozen=True, eq=False)
class ConvexUnion:
    """Union of ``P`` convex parts as ``K`` half-spaces ``n·x <= offset`` grouped by part.

    Attributes:
        normals: ``(K, 3)`` outward unit plane normals.
        offsets: ``(K,)`` plane offsets (m).
        starts: ``(P,)`` index of each part's first plane (planes are sorted by part).
        part_of_plane: ``(K,)`` part index of each plane.
        face_of_plane: ``(K,)`` one face of :attr:`surface` lying on each plane.
        surface: the parts concatenated (``trimesh.Trimesh``), for surface sampling.
        scale: bounding-box diagonal (m).
    """

    normals: np.ndarray
    offsets: np.ndarray
    starts: np.ndarray
    part_of_plane: np.ndarray
    face_of_plane: np.ndarray
    surface: object
    scale: float

    @classmethod
    def from_parts(cls, parts) -> "ConvexUnion":
        """Build from closed convex ``trimesh.Trimesh`` parts (coplanar faces share a plane)."""
        import trimesh

        parts = [p for p in parts if len(p.faces)]
        if not parts:
            raise MeshError("convex union: no parts with faces")
        normals, offsets, owners, faces = [], [], [], []
        face_base = 0
        for index, part in enumerate(parts):
            n = np.asarray(part.face_normals, dtype=np.float64)
            off = np.einsum("ij,ij->i", n, np.asarray(part.triangles[:, 0], dtype=np.float64))
            # one half-space per distinct plane (a triangulated facet repeats its plane)
            key = np.round(np.column_stack([n, off / max(float(part.scale), 1e-12)]), 9)
            _, first = np.unique(key, axis=0, return_index=True)
            first = np.sort(first)
            normals.append(n[first])
            offsets.append(off[first])
            owners.append(np.full(len(first), index))
            faces.append(first + face_base)
            face_base += len(part.faces)
        part_of_plane = np.concatenate(owners)
        starts = np.flatnonzero(np.r_[True, part_of_plane[1:] != part_of_plane[:-1]])
        surface = trimesh.util.concatenate(parts) if len(parts) > 1 else parts[0]
        if not np.all(np.isfinite(surface.vertices)):
            raise MeshError("convex union: non-finite vertices")
        return cls(np.concatenate(normals), np.concatenate(offsets), starts, part_of_plane,
                   np.concatenate(faces), surface, float(np.linalg.norm(np.ptp(surface.vertices, axis=0))))

    @property
    def n_parts(self) -> int:
        return len(self.starts)

    @property
    def tolerance(self) -> float:
        """Rounding tolerance (m)."""
        return _TOLERANCE * max(self.scale, 1e-9)

    @property
    def gap(self) -> float:
        """Slits narrower than this (m) between parts are bridged."""
        return _GAP * max(self.scale, 1e-9)

    def _chunk(self) -> int:
        return max(1, _CHUNK // max(1, len(self.offsets)))

    def contains(self, points, margin: float = 0.0) -> np.ndarray:
        """``(N,)`` bool: the point lies inside some part by more than ``margin`` (m)."""
        points = np.asarray(points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3:
            raise InputError(f"points: expected shape (N, 3), got {points.shape}")
        out = np.zeros(len(points), dtype=bool)
        for s in range(0, len(points), self._chunk()):
            signed = points[s:s + self._chunk()] @ self.normals.T - self.offsets
            out[s:s + self._chunk()] = np.any(np.maximum.reduceat(signed, self.starts, axis=1) < -margin, axis=1)
        return out

    def boundary_count(self, points) -> np.ndarray:
        """``(N,)`` int64: how many parts have the point on their boundary (within rounding).

        Where parts share a coplanar face region of the outer surface, a point drawn on the
        parts' faces lands there once per part; keeping it with probability 1/count makes the
        draw area-uniform on the union's surface.
        """
        points = np.asarray(points, dtype=np.float64)
        out = np.zeros(len(points), dtype=np.int64)
        for s in range(0, len(points), self._chunk()):
            signed = points[s:s + self._chunk()] @ self.normals.T - self.offsets
            depth = np.maximum.reduceat(signed, self.starts, axis=1)
            out[s:s + self._chunk()] = np.sum(np.abs(depth) <= self.tolerance, axis=1)
        return out

    def exits(self, origins, directions) -> tuple[np.ndarray, np.ndarray]:
        """Where rays starting on (or in) the union leave it.

        Args:
            origins: ``(N, 3)`` start points (m); directions ``(N, 3)`` unit vectors.
        Returns:
            ``t`` ``(N,)`` exit distance (inf when no part contains the start of the ray)
            and ``plane`` ``(N,)`` int64 index of the exit plane (-1 with inf).
        """
        origins = np.asarray(origins, dtype=np.float64)
        directions = np.asarray(directions, dtype=np.float64)
        if origins.shape != directions.shape or origins.ndim != 2 or origins.shape[1] != 3:
            raise InputError(f"origins {origins.shape} and directions {directions.shape} must both be (N, 3)")
        t_out = np.full(len(origins), np.inf)
        plane = np.full(len(origins), -1, dtype=np.int64)
        for s in range(0, len(origins), self._chunk()):
            t_out[s:s + self._chunk()], plane[s:s + self._chunk()] = self._exits(origins[s:s + self._chunk()],
                                                                                directions[s:s + self._chunk()])
        return t_out, plane

    def _exits(self, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        tol, gap = self.tolerance, self.gap
        denom = d @ self.normals.T                    # (N, K)
        num = self.offsets - o @ self.normals.T       # >= 0 where the origin is inside the plane
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = num / denom
        parallel = np.abs(denom) <= 1e-12
        lower = np.where(denom < -1e-12, ratio, -np.inf)
        upper = np.where(denom > 1e-12, ratio, np.inf)
        t_in = np.maximum.reduceat(lower, self.starts, axis=1)     # (N, P)
        t_part_out = np.minimum.reduceat(upper, self.starts, axis=1)
        empty = np.logical_or.reduceat(parallel & (num < -tol), self.starts, axis=1) | (t_in >= t_part_out)
        # walk the chain of overlapping intervals from t = 0
        current = np.zeros(len(o))
        found = np.zeros(len(o), dtype=bool)
        for _ in range(self.n_parts):
            live = ~empty & (t_in <= current[:, None] + gap) & (t_part_out > current[:, None] + tol)
            reach = np.where(live, t_part_out, -np.inf).max(axis=1)
            grew = reach > current + tol
            if not np.any(grew):
                break
            found |= grew
            current = np.where(grew, reach, current)
        # the exit plane: a plane of the last interval's part that bounds it at `current`
        last_part = np.argmax(np.where(~empty & (np.abs(t_part_out - current[:, None]) <= tol), t_part_out, -np.inf),
                              axis=1)
        on_plane = (self.part_of_plane[None, :] == last_part[:, None]) & (np.abs(upper - current[:, None]) <= tol)
        plane = np.where(found, np.argmax(on_plane, axis=1), -1)
        return np.where(found, current, np.inf), plane
