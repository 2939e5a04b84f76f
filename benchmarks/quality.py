"""Benchmark: Ferrari–Canny grasps/s on one core, and antipodal pairs/s (embree and numpy).

    python benchmarks/quality.py [--grasps 3000] [--pairs 50000] [--mesh PATH]

Targets (issue 3): >= 2,500 Ferrari–Canny grasps/s on one core; >= 50,000 sampled pairs/s
with embree.  Both wall-clock and process CPU time are printed: on a machine shared with
other jobs the CPU-time rate is the better estimate of one core's throughput.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core

import argparse  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import trimesh  # noqa: E402

from gpnet.quality import ferrari_canny, ferrari_canny_naive  # noqa: E402
from gpnet.sampling import has_embree, sample_contact_pairs  # noqa: E402

SHARED_MESH = Path(__file__).resolve().parents[2] / "shared/objects/gpnet-train/10d3d5961e00b2133ff038bc77759685.obj"


def _timed(fn, *args, **kwargs):
    wall, cpu = time.perf_counter(), time.process_time()
    result = fn(*args, **kwargs)
    return result, time.perf_counter() - wall, time.process_time() - cpu


def _meshes(path: str | None) -> dict[str, trimesh.Trimesh]:
    ring = trimesh.creation.annulus(0.02, 0.04, 0.05)
    meshes = {"ring (256 faces)": ring, "icosphere r=4 cm (5120 faces)": trimesh.creation.icosphere(4, radius=0.04)}
    candidate = Path(path) if path else SHARED_MESH
    if candidate.is_file():
        mesh = trimesh.load(candidate, force="mesh")
        meshes[f"{candidate.stem[:12]} ({len(mesh.faces)} faces)"] = mesh
    return meshes


def _qhull_floor(pairs, com) -> float:
    """CPU seconds of one bare Qhull call per grasp (no checks, no Python around it)."""
    from scipy.spatial import ConvexHull

    from gpnet.quality import contact_wrenches

    wrenches = np.ascontiguousarray(contact_wrenches(pairs.contacts, pairs.normals, 0.5, com))
    start = time.process_time()
    for points in wrenches:
        ConvexHull(points, qhull_options="Q0")
    return time.process_time() - start


def bench_ferrari_canny(mesh: trimesh.Trimesh, n: int, rng: np.random.Generator) -> None:
    pairs = sample_contact_pairs(mesh, n, 0.5, 0.085, rng)
    com = mesh.center_mass if mesh.is_watertight else mesh.centroid
    ferrari_canny(pairs.contacts[:20], pairs.normals[:20], 0.5, com)  # warm-up
    eps, wall, cpu = _timed(ferrari_canny, pairs.contacts, pairs.normals, 0.5, com)
    floor_cpu = _qhull_floor(pairs, com)
    m = min(n, 500)
    _, naive_wall, naive_cpu = _timed(ferrari_canny_naive, pairs.contacts[:m], pairs.normals[:m], 0.5, com)
    print(f"  Ferrari–Canny, {n} sampled antipodal grasps ({np.mean(eps > 0):.0%} force closure):")
    print(f"    vectorised: {n / wall:8.0f} grasps/s wall, {n / cpu:8.0f} grasps/s CPU   (target >= 2500)")
    print(f"    naive twin: {m / naive_wall:8.0f} grasps/s wall, {m / naive_cpu:8.0f} grasps/s CPU   "
          f"(vectorised is x{(n / cpu) / (m / naive_cpu):.1f})")
    print(f"    bare scipy ConvexHull(Q0), one per grasp: {n / floor_cpu:8.0f} /s CPU "
          f"(vectorised ε runs at x{floor_cpu / cpu:.2f} that rate)")


def bench_pairs(mesh: trimesh.Trimesh, n: int, rng: np.random.Generator, engine: str) -> None:
    sample_contact_pairs(mesh, 200, 0.5, 0.085, rng, engine=engine)  # builds the BVH / caches
    pairs, wall, cpu = _timed(sample_contact_pairs, mesh, n, 0.5, 0.085, rng, engine=engine)
    print(f"    {engine:6s}: {len(pairs) / wall:9.0f} pairs/s wall, {len(pairs) / cpu:9.0f} pairs/s CPU "
          f"({len(pairs)} pairs from {pairs.n_tried} draws, {len(pairs) / pairs.n_tried:.0%} kept)")


def bench_union(path: Path, n: int, rng: np.random.Generator) -> None:
    """Pairs/s on a GPNet convex decomposition, as the exact union of its parts (numpy)."""
    from gpnet.objects.loading import load_obj_groups
    from gpnet.sampling import ConvexUnion

    parts = [trimesh.Trimesh(g.vertices, g.faces) for g in load_obj_groups(path)]
    union = ConvexUnion.from_parts(parts)
    pairs, wall, cpu = _timed(sample_contact_pairs, None, n, 0.5, 0.085, rng, parts=union)
    print(f"\n{path.stem[:12]}: union of {len(parts)} convex parts ({len(union.offsets)} planes)")
    print(f"  antipodal pairs, exact union exits (numpy): {len(pairs) / wall:8.0f} pairs/s wall, "
          f"{len(pairs) / cpu:8.0f} pairs/s CPU ({len(pairs)} pairs from {pairs.n_tried} draws)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grasps", type=int, default=3000)
    parser.add_argument("--pairs", type=int, default=50000)
    parser.add_argument("--mesh", default=None, help="an extra mesh file (default: a shared GPNet object if present)")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(f"cores visible: {os.cpu_count()}, load average: {os.getloadavg()[0]:.2f}, embree: {has_embree()}")
    for name, mesh in _meshes(args.mesh).items():
        print(f"\n{name}")
        bench_ferrari_canny(mesh, args.grasps, rng)
        print(f"  antipodal pairs (γ = 0.5, width <= 85 mm), {args.pairs} wanted:")
        if has_embree():
            bench_pairs(mesh, args.pairs, rng, "embree")
        bench_pairs(mesh, max(200, args.pairs // 50), rng, "numpy")
    decomposition = SHARED_MESH.parent / "162201dfe14b73f0281365259d1cf342.obj"
    if decomposition.is_file():
        bench_union(decomposition, max(1000, args.pairs // 10), rng)


if __name__ == "__main__":
    main()
