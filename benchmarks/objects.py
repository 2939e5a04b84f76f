"""Objects-stage benchmark (plain script: ``python benchmarks/objects.py``).

1. ``--compare``: V-HACD vs CoACD on concave meshes (synthetic glass, mug, bowl and
   pybullet's random_urdfs 000-001): seconds, parts and volume IoU of the part union
   with the mesh (50k uniform samples).  This is the measurement behind
   ``gpnet.objects.decompose.AUTO_METHOD``.
2. ``--synthetic N`` / ``--decompose N``: time preparing synthetic objects and
   decomposing GPNet meshes from scratch (their convex groups ignored).
3. Prepares all meshes of ``../shared/objects/gpnet-train/`` (196; skipped cleanly when
   absent) into a temporary folder with a fresh decomposition cache and reports the time
   per object, decomposition separately, and any failure.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("GPNET_SHARED", REPO.parent / "shared"))


def compare_decompositions(samples: int) -> None:
    from gpnet.objects.decompose import coacd_available, coacd_decompose, decomposition_iou, vhacd_decompose
    from gpnet.objects.loading import load_mesh
    from gpnet.objects.normalise import normalise_mesh
    from gpnet.objects.pybullet_data import pybullet_meshes
    from gpnet.objects.synth import synthesize

    meshes = {c: synthesize(c, 1, 0)[0] for c in ("glass", "mug", "bowl")}
    for oid, path in pybullet_meshes("random_urdfs", 2):
        meshes[oid] = normalise_mesh(load_mesh(path), 0.060, 0.150)[0]
    methods = [("vhacd", vhacd_decompose)] + ([("coacd", coacd_decompose)] if coacd_available() else [])
    totals = {m: [0.0, 0.0] for m, _ in methods}
    print(f"{'mesh':18s} {'method':6s} {'seconds':>8s} {'parts':>5s} {'IoU':>6s}")
    for name, mesh in meshes.items():
        for method, run in methods:
            start = time.perf_counter()
            parts = run(mesh)
            seconds = time.perf_counter() - start
            iou = decomposition_iou(mesh, parts, samples, np.random.default_rng(0))
            totals[method][0] += seconds
            totals[method][1] += iou
            print(f"{name:18s} {method:6s} {seconds:8.2f} {len(parts):5d} {iou:6.3f}", flush=True)
    for method, (seconds, iou) in totals.items():
        print(f"mean {method}: {seconds / len(meshes):.2f} s/mesh, IoU {iou / len(meshes):.3f}")


def prepare_synthetic(per_category: int) -> None:
    """Prepare ``per_category`` synthetic objects of each category twice: with their
    constructive convex parts (what ``gpnet objects synth`` does) and through the
    default decomposition of the bare mesh (CoACD / V-HACD), which times that step."""
    from gpnet.objects.decompose import decomposition_iou
    from gpnet.objects.prepare import ObjectConfig, prepare
    from gpnet.objects.synth import CATEGORIES, synthesize_objects

    def iou(result) -> float:
        obj = result.object
        return decomposition_iou(obj.mesh, obj.collision_parts, 20_000, np.random.default_rng(0))

    with tempfile.TemporaryDirectory(prefix="gpnet-bench-synth-") as tmp:
        print(f"{'category':9s} | {'constructive: s/obj':>19s} {'parts':>5s} {'IoU':>5s} | "
              f"{'decomposed: s/obj':>17s} {'decomp s':>8s} {'parts':>5s} {'IoU':>5s} method")
        for category in CATEGORIES:
            objects = synthesize_objects(category, per_category, 0)
            built = [prepare(o.mesh, Path(tmp) / "a", ObjectConfig(), o.object_id, parts=o.parts, cache_dir=Path(tmp) / "c")
                     for o in objects]
            decomposed = [prepare(o.mesh, Path(tmp) / "b", ObjectConfig(), o.object_id, cache_dir=Path(tmp) / "c")
                          for o in objects]
            mean = statistics.mean
            print(f"{category:9s} | {mean(r.seconds for r in built):19.2f} "
                  f"{mean(r.object.metadata['collision']['parts'] for r in built):5.1f} {mean(iou(r) for r in built):5.3f} | "
                  f"{mean(r.seconds for r in decomposed):17.2f} {mean(r.decomposition_seconds for r in decomposed):8.2f} "
                  f"{mean(r.object.metadata['collision']['parts'] for r in decomposed):5.1f} {mean(iou(r) for r in decomposed):5.3f} "
                  f"{decomposed[0].object.metadata['collision']['method']}", flush=True)


def decompose_shared(count: int) -> None:
    """Decompose the first ``count`` multi-part GPNet meshes from scratch
    (``keep_convex_groups=False``: the union of their groups is decomposed), to time
    the decomposition on real shapes."""
    from gpnet.objects.prepare import ObjectConfig, prepare

    folder = SHARED / "objects" / "gpnet-train"
    if not folder.is_dir():
        print(f"skipped: {folder} is absent")
        return
    multi = [p for p in sorted(folder.glob("*.obj")) if p.read_text().count("\no ") >= 3][:count]
    config = ObjectConfig(keep_convex_groups=False)
    with tempfile.TemporaryDirectory(prefix="gpnet-bench-decomp-") as tmp:
        rows = []
        for path in multi:
            groups = path.read_text().count("\no ") + 1
            result = prepare(path, Path(tmp) / "out", config, cache_dir=Path(tmp) / "cache")
            meta = result.object.metadata["collision"]
            rows.append(result.decomposition_seconds)
            print(f"{path.stem[:12]:12s} groups {groups:3d} -> {meta['parts']:3d} {meta['method']} parts, "
                  f"{result.decomposition_seconds:6.2f} s decomposition, {result.seconds:6.2f} s total", flush=True)
        if rows:
            print(f"decomposition from scratch: mean {statistics.mean(rows):.2f} s, max {max(rows):.2f} s over {len(rows)} meshes")


def prepare_shared(jobs: int, limit: int | None) -> int:
    from gpnet.objects.prepare import ObjectConfig, prepare_batch

    folder = SHARED / "objects" / "gpnet-train"
    if not folder.is_dir():
        print(f"skipped: {folder} is absent")
        return 0
    sources = sorted(folder.glob("*.obj"))[:limit]
    with tempfile.TemporaryDirectory(prefix="gpnet-bench-objects-") as tmp:
        os.environ["GPNET_CACHE_DIR"] = str(Path(tmp) / "cache")
        start = time.perf_counter()
        items = list(prepare_batch(sources, Path(tmp) / "out", ObjectConfig(), jobs=jobs, cache_dir=Path(tmp) / "cache"))
        wall = time.perf_counter() - start
    failed = [i for i in items if i.status == "failed"]
    done = [i for i in items if i.status == "prepared"]
    for item in failed:
        print(f"failed: {item.message}")
    per = [i.seconds for i in done]
    dec = [i.decomposition_seconds for i in done]
    print(f"prepared {len(done)}/{len(sources)} GPNet training meshes in {wall:.1f} s wall ({jobs} job(s))")
    if per:
        print(f"per object: mean {statistics.mean(per):.3f} s, median {statistics.median(per):.3f} s, max {max(per):.3f} s")
        print(f"decomposition: mean {statistics.mean(dec):.3f} s, max {max(dec):.3f} s "
              f"({sum(1 for d in dec if d > 0)} objects needed one; the rest kept their convex groups)")
        slowest = sorted(done, key=lambda i: -i.seconds)[:3]
        print("slowest: " + ", ".join(f"{i.object_id} {i.seconds:.2f} s ({i.parts} parts)" for i in slowest))
    return 1 if failed else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--compare", action="store_true", help="also compare V-HACD and CoACD")
    parser.add_argument("--samples", type=int, default=50_000, help="IoU sample points")
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--limit", type=int, default=None, help="only the first N shared meshes")
    parser.add_argument("--synthetic", type=int, default=0, metavar="N", help="also prepare N objects per synthetic category")
    parser.add_argument("--decompose", type=int, default=0, metavar="N",
                        help="also decompose N multi-part GPNet meshes from scratch (ignoring their groups)")
    args = parser.parse_args(argv)
    if args.compare:
        compare_decompositions(args.samples)
    if args.synthetic:
        prepare_synthetic(args.synthetic)
    if args.decompose:
        decompose_shared(args.decompose)
    return prepare_shared(args.jobs, args.limit)


if __name__ == "__main__":
    sys.exit(main())
