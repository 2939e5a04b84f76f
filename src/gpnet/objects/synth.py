"""Seeded, parametric GPNet-like objects: the embedded default object set.

Categories (``CATEGORIES``): box, cylinder, can, bottle, bowl, mug (with a handle),
glass.  Every generated mesh is closed (watertight), outward-oriented, stands upright on
z = 0 centred on the z axis, is in metres, and already meets the seed's size rule
(longest bounding-box side < 0.150, shortest > 0.060), so preparing it keeps scale 1.

Object ``k`` of ``synthesize(category, count, seed)`` depends only on
``(category, seed, k)`` -- asking for more objects never changes the first ones.  Lathe
shapes are revolved profiles (``trimesh.creation.revolve``); the mug handle is a swept
tube united with the body by manifold3d (a concatenation should that union fail).

Each generator also builds the object's convex decomposition from its construction
(:func:`synthesize_objects`), so preparing a synthetic object needs no V-HACD/CoACD run:
a lathe solid is cut into horizontal slabs at its profile's vertex heights (consecutive
slabs merged while the profile stays within ``PART_TOLERANCE`` of a straight line); a
solid slab is one frustum-like hull, a hollow slab (a wall) is cut into angular sectors,
as few as keep the hull's chord within ``PART_TOLERANCE`` of the inner wall; the mug
handle is cut into short tube segments.  Every part is a convex hull of points of the
object's surface, so the parts' union stays within ``PART_TOLERANCE`` of the mesh.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import trimesh

# Size window used by the generators: inside the seed rule with a safety margin.
_MIN, _MAX = 0.064, 0.145
_MAX_ASPECT = 2.2  # < 0.150 / 0.060 = 2.5, so every object can meet both rules
_SECTIONS = 48  # lathe resolution (facets around the axis)


def _span(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, max(lo, hi)))


def _revolve(profile: list[tuple[float, float]]) -> trimesh.Trimesh:
    """Revolve a closed (radius, z) profile whose ends lie on the axis; counter-clockwise
    in the (r, z) plane gives outward normals."""
    mesh = trimesh.creation.revolve(np.asarray(profile, dtype=np.float64), sections=_SECTIONS)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


PART_TOLERANCE = 0.00075  # metres a convex part may overfill the true shape (IoU >= ~0.95)


def _profile_slabs(profile: np.ndarray) -> list[tuple[float, float, list[tuple[float, float, float, float]]]]:
    """Cut a closed (r, z) profile polygon at its vertex heights.

    Returns ``(z0, z1, intervals)`` per slab; each interval is ``(r_in0, r_in1, r_out0,
    r_out1)``: the inner and outer radius at z0 and z1 (linear in between, because no
    profile vertex lies strictly inside the slab); ``r_in = 0`` on the axis (solid).
    """
    start, end = profile, np.roll(profile, -1, axis=0)
    levels = np.unique(profile[:, 1])
    slabs = []
    for z0, z1 in zip(levels[:-1], levels[1:]):
        if z1 - z0 < 1e-9:  # rounding twins of one height: no slab in between
            continue
        zm = 0.5 * (z0 + z1)
        lo, hi = np.minimum(start[:, 1], end[:, 1]), np.maximum(start[:, 1], end[:, 1])
        crossing = (lo < zm) & (hi > zm)
        a, b = start[crossing], end[crossing]
        t0, t1 = (z0 - a[:, 1]) / (b[:, 1] - a[:, 1]), (z1 - a[:, 1]) / (b[:, 1] - a[:, 1])
        r0, r1 = a[:, 0] + t0 * (b[:, 0] - a[:, 0]), a[:, 0] + t1 * (b[:, 0] - a[:, 0])
        order = np.argsort(0.5 * (r0 + r1))
        r0, r1 = r0[order], r1[order]
        intervals = [(r0[k], r1[k], r0[k + 1], r1[k + 1]) for k in range(0, len(r0) - 1, 2)]
        slabs.append((float(z0), float(z1), intervals))
    return slabs


def _merge_slabs(slabs, tolerance: float) -> list[tuple[list[float], list[tuple[float, float]]]]:
    """Runs of single-interval slabs whose radii stay within ``tolerance`` of the straight
    line between the run's ends; returns ``(levels, [(r_in, r_out) per level])``."""
    runs: list[tuple[list[float], list[tuple[float, float]]]] = []
    for z0, z1, intervals in slabs:
        if len(intervals) != 1:
            raise ValueError("lathe profiles with several intervals per height are not supported")
        ri0, ri1, ro0, ro1 = intervals[0]
        if runs:
            levels, radii = runs[-1]
            same_kind = (radii[0][0] <= 1e-12) == (ri0 <= 1e-12 and ri1 <= 1e-12)
            candidate_levels, candidate_radii = levels + [z1], radii + [(ri1, ro1)]
            z = np.asarray(candidate_levels)
            r = np.asarray(candidate_radii)
            t = (z - z[0]) / (z[-1] - z[0])
            straight = r[0] + t[:, None] * (r[-1] - r[0])
            if same_kind and np.abs(r - straight).max() <= tolerance:
                runs[-1] = (candidate_levels, candidate_radii)
                continue
        runs.append(([z0, z1], [(ri0, ro0), (ri1, ro1)]))
    return runs


def _ring(radius: float, z: float, angles: np.ndarray) -> np.ndarray:
    return np.column_stack([radius * np.cos(angles), radius * np.sin(angles), np.full(len(angles), z)])


def lathe_parts(profile, tolerance: float = PART_TOLERANCE, sections: int = _SECTIONS) -> list[trimesh.Trimesh]:
    """Convex parts of the solid revolved from the closed (r, z) ``profile`` (see the
    module docstring); their union is within ``tolerance`` (metres) of the solid."""
    from gpnet.objects.decompose import convex_parts

    angles = 2 * np.pi * np.arange(sections) / sections
    pieces = []
    for levels, radii in _merge_slabs(_profile_slabs(np.asarray(profile, dtype=np.float64)), tolerance):
        inner = max(r_in for r_in, _ in radii)
        if inner <= 1e-12:  # solid: one hull of the rings at every level
            pieces.append(np.vstack([_ring(r_out, z, angles) for z, (_, r_out) in zip(levels, radii)]))
            continue
        # Hollow: the fewest sectors (a divisor of `sections`) whose chord stays within
        # `tolerance` of the inner wall.
        sectors = next((k for k in range(3, sections + 1) if sections % k == 0
                        and inner * (1 - np.cos(np.pi / k)) <= tolerance), sections)
        step = sections // sectors
        for k in range(sectors):
            arc = angles[np.arange(k * step, (k + 1) * step + 1) % sections]
            arc = np.where(np.arange(len(arc)) == len(arc) - 1, 2 * np.pi * (k + 1) / sectors, arc)
            pieces.append(np.vstack([np.vstack([_ring(r_in, z, arc), _ring(r_out, z, arc)])
                                     for z, (r_in, r_out) in zip(levels, radii)]))
    return convex_parts([(p, None) for p in pieces])


def _lathe(profile: list[tuple[float, float]]) -> tuple[trimesh.Trimesh, list[trimesh.Trimesh]]:
    return _revolve(profile), lathe_parts(profile)


def _diameter_height(rng: np.random.Generator, d_lo: float, d_hi: float, h_lo: float, h_hi: float) -> tuple[float, float]:
    """Diameter and height inside the size window with aspect <= _MAX_ASPECT."""
    d = _span(rng, max(d_lo, _MIN), min(d_hi, _MAX))
    h = _span(rng, max(h_lo, _MIN, d / _MAX_ASPECT), min(h_hi, _MAX, d * _MAX_ASPECT))
    return d, h


Generated = tuple[trimesh.Trimesh, list[trimesh.Trimesh]]  # (closed mesh, its convex parts)


def make_box(rng: np.random.Generator) -> Generated:
    sides = rng.uniform(_MIN, _MAX, size=3)
    while sides.max() / sides.min() > _MAX_ASPECT:
        sides = rng.uniform(_MIN, _MAX, size=3)
    mesh = trimesh.creation.box(extents=sides)
    mesh.apply_translation([0, 0, sides[2] / 2])
    return mesh, [mesh.copy()]


def make_cylinder(rng: np.random.Generator) -> Generated:
    d, h = _diameter_height(rng, 0.064, 0.11, 0.064, 0.145)
    r = d / 2
    return _lathe([(0, 0), (r, 0), (r, h), (0, h)])


def make_can(rng: np.random.Generator) -> Generated:
    d, h = _diameter_height(rng, 0.064, 0.10, 0.08, 0.145)
    r = d / 2
    c = 0.1 * r  # chamfers of the bottom and of the top rim
    return _lathe([(0, 0.3 * c), (r - c, 0), (r, c), (r, h - 1.5 * c), (r - 0.5 * c, h - 0.5 * c), (r - 0.6 * c, h), (0, h)])


def make_bottle(rng: np.random.Generator) -> Generated:
    d, h = _diameter_height(rng, 0.064, 0.09, 0.12, 0.145)
    r = d / 2
    neck = r * _span(rng, 0.28, 0.42)
    body = h * _span(rng, 0.5, 0.65)
    shoulder = h * _span(rng, 0.15, 0.22)
    s = np.linspace(0, 1, 10)
    shoulder_r = neck + (r - neck) * 0.5 * (1 + np.cos(np.pi * s))  # smooth r -> neck
    shoulder_z = body + shoulder * s
    profile = [(0.0, 0.0), (r * 0.92, 0.0), (r, 0.006)]
    profile += list(zip(shoulder_r, shoulder_z))
    lip = h - 0.004
    profile += [(neck, lip), (neck * 1.12, lip), (neck * 1.12, h), (0.0, h)]
    return _lathe(profile)


def _cup_profile(r_bottom: float, r_top: float, h: float, wall: float, floor: float) -> list[tuple[float, float]]:
    """Open cup: outer wall up, rim, inner wall down to the floor (counter-clockwise)."""
    inner_bottom = r_bottom - wall * 1.2
    inner_top = r_top - wall
    return [(0.0, 0.0), (r_bottom, 0.0), (r_top, h), (inner_top, h), (inner_bottom, floor), (0.0, floor)]


def make_glass(rng: np.random.Generator) -> Generated:
    d, h = _diameter_height(rng, 0.064, 0.09, 0.08, 0.145)
    r_top = d / 2
    r_bottom = r_top * _span(rng, 0.75, 0.95)
    return _lathe(_cup_profile(r_bottom, r_top, h, wall=_span(rng, 0.003, 0.005), floor=_span(rng, 0.006, 0.012)))


def make_bowl(rng: np.random.Generator) -> Generated:
    h = _span(rng, _MIN, 0.08)
    d = _span(rng, max(0.10, 1.3 * h), min(_MAX, _MAX_ASPECT * h))
    R = d / 2
    foot_r, foot_h = R * _span(rng, 0.35, 0.5), 0.005
    wall = _span(rng, 0.003, 0.005)
    s = np.linspace(0, 1, 12)[1:]
    bulge = np.sqrt(1 - (1 - s) ** 2)  # quarter-ellipse side wall
    outer = [(foot_r + (R - foot_r) * b, foot_h + (h - foot_h) * t) for b, t in zip(bulge, s)]
    floor = foot_h + wall
    inner_r = R - wall
    inner = [(inner_r * b, floor + (h - floor) * t) for b, t in zip(bulge, s)][::-1]
    profile = [(0.0, 0.0), (foot_r, 0.0), (foot_r, foot_h)] + outer + inner + [(0.0, floor)]
    return _lathe(profile)


def _tube(path: np.ndarray, radius: float, sides: int = 16) -> trimesh.Trimesh:
    """Closed tube of ``radius`` around a planar (x-z plane) polyline ``path`` (M, 3)."""
    tangent = np.gradient(path, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    binormal = np.tile([0.0, 1.0, 0.0], (len(path), 1))
    normal = np.cross(binormal, tangent)
    angles = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    ring = np.cos(angles)[None, :, None] * normal[:, None, :] + np.sin(angles)[None, :, None] * binormal[:, None, :]
    vertices = (path[:, None, :] + radius * ring).reshape(-1, 3)
    m = len(path)
    i, j = np.meshgrid(np.arange(m - 1), np.arange(sides), indexing="ij")
    a, b = i * sides + j, i * sides + (j + 1) % sides
    c, d = a + sides, b + sides
    faces = np.concatenate([np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)])
    start, end = len(vertices), len(vertices) + 1
    vertices = np.vstack([vertices, path[0], path[-1]])
    ring0, ring1 = np.arange(sides), (m - 1) * sides + np.arange(sides)
    cap0 = np.column_stack([np.full(sides, start), np.roll(ring0, -1), ring0])
    cap1 = np.column_stack([np.full(sides, end), ring1, np.roll(ring1, -1)])
    mesh = trimesh.Trimesh(vertices, np.vstack([faces, cap0, cap1]), process=False)
    if mesh.volume < 0:  # keep the vertex order (rings first): _tube_parts relies on it
        mesh.invert()
    return mesh


def _tube_parts(tube: trimesh.Trimesh, rings: int, rings_per_part: int, sides: int = 16) -> list[trimesh.Trimesh]:
    """Hulls of runs of ``rings_per_part`` consecutive rings of a :func:`_tube` (whose first
    ``rings * sides`` vertices are its rings, in order)."""
    from gpnet.objects.decompose import convex_parts

    ring_vertices = tube.vertices[: rings * sides].reshape(rings, sides, 3)
    step = rings_per_part - 1
    return convex_parts([(ring_vertices[i : i + rings_per_part].reshape(-1, 3), None) for i in range(0, rings - 1, step)])


def _union(meshes: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    try:
        return trimesh.boolean.union(meshes, engine="manifold")
    except Exception:  # the union failing (not on the shapes made here): closed but overlapping bodies
        return trimesh.util.concatenate(meshes)


def make_mug(rng: np.random.Generator) -> Generated:
    h = _span(rng, 0.075, 0.11)
    r = _span(rng, 0.064, 0.09) / 2
    r_bottom = r * _span(rng, 0.9, 1.0)
    wall = _span(rng, 0.004, 0.006)
    body, parts = _lathe(_cup_profile(r_bottom, r, h, wall=wall, floor=_span(rng, 0.006, 0.01)))
    tube_r = _span(rng, 0.004, 0.006)
    reach = _span(rng, 0.018, 0.028)  # how far the handle stands off the wall
    z_low, z_high = h * _span(rng, 0.2, 0.3), h * _span(rng, 0.7, 0.8)

    def stub(z: float) -> np.ndarray:
        # From the middle of the (tapered) wall at height z out to the arc: the handle
        # ends are buried in the wall, never in the cavity.
        inside = r_bottom + (r - r_bottom) * z / h - wall / 2
        x = np.linspace(inside, r + 0.004, 4)
        return np.column_stack([x, np.zeros(4), np.full(4, z)])

    arc = np.linspace(np.pi / 2, -np.pi / 2, 25)[1:-1]
    zc, hz = (z_low + z_high) / 2, (z_high - z_low) / 2
    bend = np.column_stack([r + 0.004 + reach * np.cos(arc), np.zeros(len(arc)), zc + hz * np.sin(arc)])
    path = np.concatenate([stub(z_high), bend, stub(z_low)[::-1]])
    tube = _tube(path, tube_r)
    mesh = _union([body, tube])
    parts = parts + _tube_parts(tube, len(path), rings_per_part=3)
    # Centre the bounding box on the z axis (the handle makes it asymmetric in x).
    shift = [-mesh.bounds[:, 0].mean(), -mesh.bounds[:, 1].mean(), -mesh.bounds[0, 2]]
    mesh.apply_translation(shift)
    for part in parts:
        part.apply_translation(shift)
    return mesh, parts


CATEGORIES: dict[str, Callable[[np.random.Generator], Generated]] = {
    "box": make_box,
    "cylinder": make_cylinder,
    "can": make_can,
    "bottle": make_bottle,
    "bowl": make_bowl,
    "mug": make_mug,
    "glass": make_glass,
}


def object_rng(category: str, seed: int, index: int) -> np.random.Generator:
    """The generator of object ``index``: independent of how many objects are asked for."""
    code = zlib.crc32(category.encode("utf-8"))
    return np.random.default_rng(np.random.SeedSequence([int(seed), code, int(index)]))


@dataclass(frozen=True)
class SynthObject:
    """A generated object: its id, closed mesh and convex parts (metres, z up)."""

    object_id: str
    mesh: trimesh.Trimesh
    parts: list


def synthesize_objects(category: str, count: int, seed: int) -> list[SynthObject]:
    """``count`` objects of ``category`` with their convex decompositions (see module doc)."""
    from gpnet.errors import ConfigError

    if category not in CATEGORIES:
        raise ConfigError(f"synth: unknown category {category!r}; expected one of {', '.join(CATEGORIES)}")
    if not isinstance(count, int) or isinstance(count, bool) or count < 0:
        raise ConfigError(f"synth: count must be an integer >= 0, got {count!r}")
    make = CATEGORIES[category]
    objects = []
    for k in range(count):
        mesh, parts = make(object_rng(category, seed, k))
        mesh.merge_vertices()
        objects.append(SynthObject(synth_object_id(category, seed, k), mesh, parts))
    return objects


def synthesize(category: str, count: int, seed: int) -> list[trimesh.Trimesh]:
    """``count`` meshes of ``category`` (metres, upright on z = 0), reproducible from ``seed``."""
    return [o.mesh for o in synthesize_objects(category, count, seed)]


def synth_object_id(category: str, seed: int, index: int) -> str:
    return f"{category}-s{int(seed)}-{int(index):03d}"


def write_synthesized(category: str, count: int, seed: int, out: str | Path) -> list[Path]:
    """Write the meshes of :func:`synthesize` as ``out/<category>-s<seed>-<k>.obj`` (atomic)."""
    from gpnet.io.atomic import atomic_path

    out = Path(out)
    paths = []
    for k, mesh in enumerate(synthesize(category, count, seed)):
        path = out / f"{synth_object_id(category, seed, k)}.obj"
        with atomic_path(path) as tmp:
            mesh.export(tmp, file_type="obj")
        paths.append(path)
    return paths
