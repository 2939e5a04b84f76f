"""Antipodal contact pairs and grasp candidates (seed appendix B), vectorised.

Pipeline, all batched:

1. c1 area-uniformly on the surface, with its face's outward normal n1 (explicit Generator);
2. a direction v uniform by solid angle in the cone of half-angle ``arctan γ`` around the
   inward normal ``−n1`` (``cos`` of the polar angle uniform in ``[cos α, 1]``);
3. c2 where the ray ``c1 + t v`` leaves the object (:func:`gpnet.sampling.raycast.exit_points`),
   n2 the outward normal of that face;
4. keep the pair iff v lies in both (closed) friction cones — finger 1 pushes along v, finger
   2 along −v — and ``min_width <= |c2 − c1| <= max_width``.

Rounds of oversampling repeat steps 1–4 until ``n_pairs`` are kept or ``max_rounds`` is
spent.  :func:`sample_candidates` then maps pairs into the world, drops those too close to
the support plane and gives each kept pair K pitches.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from gpnet.errors import InputError, MeshError
from gpnet.grasp import Grasps
from gpnet.gripper import GripperSpec, as_gripper
from gpnet.quality.force_closure import inside_friction_cone
from gpnet.sampling.config import SamplingConfig
from gpnet.sampling.convex_union import ConvexUnion
from gpnet.sampling.raycast import depth_behind, exit_points

_MIN_BATCH = 256
_PILOT_BATCH = 8192
_MAX_BATCH = 200_000


@dataclasses.dataclass(frozen=True, eq=False)
class ContactPairs:
    """``N`` contact pairs (mesh/object frame, metres).

    Attributes:
        c1, c2: ``(N, 3)`` float64 contact points.
        n1, n2: ``(N, 3)`` float64 outward unit face normals at c1, c2.
        v: ``(N, 3)`` float64 unit direction from c1 into the object (c2 = c1 + width·v).
        width: ``(N,)`` float64 ``|c2 − c1|``.
        faces: ``(N, 2)`` int64 face indices of c1 and c2.
        n_tried: how many c1 were drawn to obtain these pairs (0 if unknown).
    """

    c1: np.ndarray
    c2: np.ndarray
    n1: np.ndarray
    n2: np.ndarray
    v: np.ndarray
    width: np.ndarray
    faces: np.ndarray
    n_tried: int = 0

    def __len__(self) -> int:
        return self.c1.shape[0]

    def __getitem__(self, index) -> "ContactPairs":
        return dataclasses.replace(self, **{f: getattr(self, f)[index] for f in self.array_fields()})

    @staticmethod
    def array_fields() -> tuple[str, ...]:
        return ("c1", "c2", "n1", "n2", "v", "width", "faces")

    @property
    def contacts(self) -> np.ndarray:
        """``(N, 2, 3)`` contacts ``[c1, c2]``."""
        return np.stack([self.c1, self.c2], axis=1)

    @property
    def normals(self) -> np.ndarray:
        """``(N, 2, 3)`` outward normals ``[n1, n2]``."""
        return np.stack([self.n1, self.n2], axis=1)

    @classmethod
    def concatenate(cls, items: list["ContactPairs"], n_tried: int = 0) -> "ContactPairs":
        return cls(**{f: np.concatenate([getattr(p, f) for p in items]) for f in cls.array_fields()},
                   n_tried=n_tried)

    def transformed(self, transform) -> "ContactPairs":
        """The pairs under a rigid ``(4, 4)`` transform (new ← old)."""
        t = np.asarray(transform, dtype=np.float64)
        r, p = t[:3, :3], t[:3, 3]
        return dataclasses.replace(self, c1=self.c1 @ r.T + p, c2=self.c2 @ r.T + p,
                                   n1=self.n1 @ r.T, n2=self.n2 @ r.T, v=self.v @ r.T)


# ----------------------------------------------------------------------------- primitives
def _check_mesh(mesh) -> None:
    faces = getattr(mesh, "faces", None)
    if faces is None or len(faces) == 0:
        raise MeshError("mesh has no faces")
    if not np.all(np.isfinite(mesh.vertices)):
        raise MeshError("mesh has non-finite vertices")
    if not float(mesh.area) > 0:
        raise MeshError("mesh has zero surface area")


def _has_internal_faces(mesh) -> bool:
    """Whether the mesh is several overlapping-capable closed shells (watertight, > 1 body)."""
    return bool(mesh.is_watertight and mesh.is_winding_consistent and mesh.body_count > 1)


def sample_surface_points(mesh, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` points uniform by area on the surface.

    Returns:
        points ``(n, 3)`` (m, mesh frame), face ids ``(n,)`` int64, outward face normals ``(n, 3)``.
    """
    areas = mesh.area_faces
    cdf = np.cumsum(areas)
    faces = np.minimum(np.searchsorted(cdf, rng.random(n) * cdf[-1], side="right"), len(areas) - 1)
    # uniform barycentrics by the square-root trick
    r1 = np.sqrt(rng.random(n))
    r2 = rng.random(n)
    tri = mesh.triangles[faces]
    points = ((1 - r1)[:, None] * tri[:, 0] + (r1 * (1 - r2))[:, None] * tri[:, 1]
              + (r1 * r2)[:, None] * tri[:, 2])
    return points, faces.astype(np.int64), mesh.face_normals[faces]


def _orthonormal_basis(axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors ``(N, 3)`` completing each unit axis to a right-handed frame."""
    helper = np.where((np.abs(axes[:, 0]) < 0.9)[:, None], np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    b1 = np.cross(axes, helper)
    b1 /= np.linalg.norm(b1, axis=1, keepdims=True)
    return b1, np.cross(axes, b1)


def sample_cone_directions(axes, half_angle: float, rng: np.random.Generator) -> np.ndarray:
    """Unit directions ``(N, 3)`` uniform by solid angle in the cones ``angle(d, axis) <= half_angle``.

    The polar angle's cosine is uniform in ``[cos half_angle, 1]`` (the solid-angle measure
    of a spherical cap) and the azimuth is uniform in ``[0, 2π)``.
    """
    axes = np.asarray(axes, dtype=np.float64)
    if axes.ndim != 2 or axes.shape[1] != 3:
        raise InputError(f"axes: expected shape (N, 3), got {axes.shape}")
    if not 0 <= half_angle <= math.pi:
        raise InputError(f"half_angle must be in [0, π], got {half_angle}")
    n = len(axes)
    cos_theta = 1.0 - rng.random(n) * (1.0 - math.cos(half_angle))
    sin_theta = np.sqrt(np.maximum(1.0 - cos_theta ** 2, 0.0))
    phi = rng.random(n) * (2.0 * math.pi)
    b1, b2 = _orthonormal_basis(axes)
    return (cos_theta[:, None] * axes + (sin_theta * np.cos(phi))[:, None] * b1
            + (sin_theta * np.sin(phi))[:, None] * b2)


def _as_union(parts) -> ConvexUnion | None:
    if parts is None or isinstance(parts, ConvexUnion):
        return parts
    return ConvexUnion.from_parts(list(parts))


def propose_contact_pairs(mesh, n: int, friction: float, max_width: float, rng: np.random.Generator,
                          min_width: float = 0.0, engine: str = "auto",
                          parts=None) -> tuple[ContactPairs, np.ndarray]:
    """One round of steps 1–4: ``n`` draws of c1, with the keep decision for each.

    The solid is ``mesh``, or — when ``parts`` (closed convex meshes, or a
    :class:`~gpnet.sampling.convex_union.ConvexUnion`) is given — the union of the parts:
    c1 is then drawn area-uniformly on the union's outer surface (on the parts' faces; where
    k parts share a coplanar face region a draw there is kept with probability 1/k), and c2 is
    the exact exit from the union.  Draws of c1 on a face inside another part or shell (an
    internal face) are dropped like misses.

    Returns:
        the pairs whose ray left the object (misses are dropped; ``n_tried = n``) and a
        ``(len(pairs),)`` bool mask: True for the pairs passing the antipodal and width tests.
        Face indices refer to ``mesh`` (or to the parts concatenated in order).
    """
    union = _as_union(parts)
    surface = mesh if union is None else union.surface
    points, faces1, normals1 = sample_surface_points(surface, n, rng)
    v = sample_cone_directions(-normals1, math.atan(friction), rng)
    if union is None:
        faces2, points2, t = exit_points(mesh, points, v, engine)
        hit = faces2 >= 0
        if _has_internal_faces(mesh):
            # several closed shells: a c1 on a face inside another shell is not on the object's surface
            hit &= depth_behind(mesh, points, normals1, engine) <= 0
        normals2 = mesh.face_normals[np.maximum(faces2, 0)]
    else:
        t, planes = union.exits(points, v)
        hit = planes >= 0
        # c1 on a cut face: just outside its own part (beyond any slit) lies inside another
        step = union.gap
        hit &= ~union.contains(points + step * normals1, margin=union.tolerance)
        # a coplanar face region shared by k parts is drawn k times as often: keep 1 in k
        hit &= rng.random(n) * np.maximum(union.boundary_count(points), 1) < 1.0
        points2 = points + np.where(hit, t, 0.0)[:, None] * v
        faces2 = np.where(hit, union.face_of_plane[np.maximum(planes, 0)], -1)
        normals2 = union.normals[np.maximum(planes, 0)]
    pairs = ContactPairs(c1=points[hit], c2=points2[hit], n1=normals1[hit], n2=normals2[hit],
                         v=v[hit], width=t[hit], faces=np.stack([faces1[hit], faces2[hit]], axis=1), n_tried=n)
    keep = (inside_friction_cone(pairs.v, pairs.n1, friction) & inside_friction_cone(-pairs.v, pairs.n2, friction)
            & (pairs.width >= min_width) & (pairs.width <= max_width))
    return pairs, keep


def sample_contact_pairs(mesh, n_pairs: int, friction: float, max_width: float, rng: np.random.Generator,
                         min_width: float = 0.0, max_rounds: int = 30, engine: str = "auto",
                         pair_filter=None, parts=None) -> ContactPairs:
    """Up to ``n_pairs`` antipodal contact pairs on ``mesh`` (its frame, metres).

    Args:
        mesh: ``trimesh.Trimesh`` (outward face normals; watertight meshes are ray-cast with
            crossing counts, see :func:`gpnet.sampling.raycast.exit_points`).
        n_pairs: pairs wanted; fewer are returned when ``max_rounds`` rounds do not find them.
        friction: γ >= 0 (cone half-angle ``arctan γ``).
        max_width, min_width: accepted contact distance (m).
        rng: the only source of randomness.
        engine: ray engine, ``"auto"``, ``"embree"`` or ``"numpy"``.
        pair_filter: optional ``ContactPairs -> (N,) bool``, a further keep test applied
            inside the rounds (so ``n_pairs`` counts pairs that pass it too).
        parts: closed convex parts whose union is the solid (see :func:`propose_contact_pairs`);
            ``mesh`` may then be None.
    Returns:
        :class:`ContactPairs` in draw order, ``n_tried`` the c1 draws spent.
    """
    union = _as_union(parts)
    _check_mesh(mesh if union is None else union.surface)
    if not (isinstance(n_pairs, (int, np.integer)) and n_pairs >= 0):
        raise InputError(f"n_pairs must be an integer >= 0, got {n_pairs!r}")
    if not (math.isfinite(friction) and friction >= 0):
        raise InputError(f"friction must be finite and >= 0, got {friction!r}")
    if not (math.isfinite(max_width) and max_width > min_width >= 0):
        raise InputError(f"need 0 <= min_width < max_width, got {min_width!r}, {max_width!r}")
    found: list[ContactPairs] = []
    kept = tried = accepted = 0
    for _ in range(max_rounds):
        remaining = n_pairs - kept
        if remaining <= 0:
            break
        if tried == 0:  # a pilot round measures the acceptance rate of this mesh
            batch = min(2 * remaining, _PILOT_BATCH)
        else:
            rate = max(accepted / tried, 1e-3)
            batch = math.ceil(1.1 * remaining / rate) + 16
        batch = int(min(_MAX_BATCH, max(_MIN_BATCH, batch)))
        pairs, keep = propose_contact_pairs(mesh, batch, friction, max_width, rng, min_width, engine, union)
        tried += batch
        if pair_filter is not None and np.any(keep):
            candidates = np.flatnonzero(keep)
            keep[candidates] = np.asarray(pair_filter(pairs[candidates]), dtype=bool)
        accepted += int(keep.sum())
        selected = pairs[np.flatnonzero(keep)[:remaining]]
        kept += len(selected)
        found.append(selected)
    if not found:
        empty = np.zeros((0, 3))
        return ContactPairs(empty, empty, empty, empty, empty, np.zeros(0), np.zeros((0, 2), dtype=np.int64), tried)
    return ContactPairs.concatenate(found, n_tried=tried)


# ----------------------------------------------------------------------------- candidates
def pad_ground_clearance(c1, c2, gripper: GripperSpec, opening: float | None = None) -> np.ndarray:
    """Height (m) above z = 0 of the lowest finger-pad point at each pair's best pitch.

    The gripper is taken open to ``opening`` (default ``gripper.max_opening``: it arrives
    open) with its closing axis along ``c2 − c1`` and centred on the contact midpoint.  A pad
    is a box of ``pad_size`` centred at ``±(opening/2 + pad_x/2)`` on X and at
    ``centre_offset`` on Z; its lowest point at pitch θ is
    ``min(c1_z, c2_z) − (opening − w)/2·|X_z| − pad_x·|X_z| + s·g(θ)`` with
    ``s = sqrt(1 − X_z²)`` and ``g(θ) = (centre_offset − pad_z/2)·sin θ − pad_y/2·|cos θ|``;
    the best pitch maximises g (a property of the gripper alone).

    Args:
        c1, c2: ``(N, 3)`` contacts in the world frame (support plane z = 0, +z up).
    Returns:
        ``(N,)`` clearance (negative: every pitch puts a pad below the plane).
    """
    c1 = np.asarray(c1, dtype=np.float64)
    c2 = np.asarray(c2, dtype=np.float64)
    opening = gripper.max_opening if opening is None else float(opening)
    axis = c2 - c1
    width = np.linalg.norm(axis, axis=1)
    xz = np.abs(axis[:, 2]) / np.maximum(width, 1e-12)
    pad_x, pad_y, pad_z = gripper.pad_size
    theta = np.linspace(0.0, math.pi, 721)
    best = float(np.max((gripper.centre_offset - pad_z / 2) * np.sin(theta) - pad_y / 2 * np.abs(np.cos(theta))))
    extra = np.maximum(opening - width, 0.0) / 2.0
    return (np.minimum(c1[:, 2], c2[:, 2]) - (extra + pad_x) * xz + np.sqrt(np.maximum(1 - xz ** 2, 0)) * best)


def sample_pitches(n_pairs: int, k: int, mode: str, rng: np.random.Generator) -> np.ndarray:
    """``(n_pairs, k)`` pitches θ in ``[0, π]`` (see :class:`SamplingConfig.pitch_mode`)."""
    if mode == "uniform":
        return rng.random((n_pairs, k)) * math.pi
    if mode == "stratified":
        return (np.arange(k)[None, :] + rng.random((n_pairs, k))) * (math.pi / k)
    raise InputError(f"unknown pitch mode {mode!r}")


def sample_candidates(mesh, config: SamplingConfig, rng: np.random.Generator, object_pose=None,
                      gripper: GripperSpec | None = None, friction: float | None = None, parts=None) -> Grasps:
    """Grasp candidates on an object standing in the world.

    Args:
        mesh: ``trimesh.Trimesh`` in the object frame.
        config: the stage config (pairs, pitches, widths, ground margin, engine); up to
            ``config.n_pairs`` pairs that are clear of the ground are returned.
        rng: the only source of randomness.
        object_pose: ``(4, 4)`` world ← object (identity when None); the support plane is
            the world's z = 0.
        gripper: gripper description (default: the bundled ``gpnet_box``).
        friction: γ when ``config.friction`` is None (the object's; default 0.5).
        parts: closed convex parts whose union is the object (``mesh`` may then be None).
    Returns:
        world-frame :class:`gpnet.grasp.Grasps` (MIDPOINT centres), ``K = config.pitches``
        consecutive candidates per kept pair, with ``contacts``, ``normals`` (outward),
        ``widths`` and ``groups`` (the pair's index among the kept pairs) set.
    """
    gripper = as_gripper(gripper)
    gamma = config.friction if config.friction is not None else (0.5 if friction is None else float(friction))
    max_width = gripper.max_opening if config.max_width is None else min(config.max_width, gripper.max_opening)
    pose = np.eye(4) if object_pose is None else np.asarray(object_pose, dtype=np.float64)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise InputError(f"object_pose: expected a finite (4, 4) matrix, got shape {pose.shape}")
    rotation = pose[:3, :3]
    if np.abs(rotation.T @ rotation - np.eye(3)).max() > 1e-6 or np.linalg.det(rotation) < 0:
        raise InputError("object_pose: the rotation block is not a proper rotation")

    def clear_of_ground(candidates: ContactPairs) -> np.ndarray:
        world = candidates.transformed(pose)
        return pad_ground_clearance(world.c1, world.c2, gripper) >= config.ground_margin

    pairs = sample_contact_pairs(mesh, config.n_pairs, gamma, max_width, rng, config.min_width,
                                 config.max_rounds, config.ray_engine, pair_filter=clear_of_ground,
                                 parts=parts).transformed(pose)
    k = config.pitches
    pitches = sample_pitches(len(pairs), k, config.pitch_mode, rng).reshape(-1)
    repeat = np.repeat(np.arange(len(pairs)), k)
    return Grasps.from_contacts(pairs.c1[repeat], pairs.c2[repeat], pitches,
                                normals=pairs.normals[repeat], groups=repeat)
