"""Rendering throughput on one core: TinyRenderer views/s, back-projection and FPS rates.

    python benchmarks/render.py [--views 20] [--mesh PATH]

Uses the first GPNet training mesh in ../shared/objects/gpnet-train when present (else a
trimesh capsule), resting on its bounding-box face, from seeded default views.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from gpnet.render import (
    CloudConfig,
    RenderConfig,
    RenderScene,
    SceneBody,
    ViewConfig,
    backproject,
    farthest_point_sampling,
    object_points,
    preprocess_cloud,
    render_view,
    sample_cameras,
)
from gpnet.render.run import resting_on_bbox_face

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "objects" / "gpnet-train"


def _mesh(path_arg: str | None, tmp: Path) -> Path:
    import trimesh

    if path_arg:
        return Path(path_arg)
    if SHARED.is_dir():
        found = sorted(SHARED.glob("*.obj"))
        if found:
            return found[0]
    path = tmp / "capsule.obj"
    trimesh.creation.capsule(height=0.08, radius=0.03, count=(32, 32)).export(path)
    return path


def _rate(fn, n: int) -> tuple[float, float]:
    """Calls per second of wall time and of this process's CPU time (the latter is less
    sensitive to other jobs on a shared machine)."""
    fn()  # warm-up (loads the mesh into the renderer world)
    wall, cpu = time.perf_counter(), time.process_time()
    for _ in range(n):
        fn()
    return n / (time.perf_counter() - wall), n / (time.process_time() - cpu)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--views", type=int, default=20)
    parser.add_argument("--mesh", default=None)
    args = parser.parse_args()
    import trimesh

    with tempfile.TemporaryDirectory() as tmp:
        mesh_path = _mesh(args.mesh, Path(tmp))
        mesh = trimesh.load(mesh_path, force="mesh")
        scene = RenderScene((SceneBody(mesh_path, resting_on_bbox_face(mesh.vertices)),))
        print(f"mesh: {mesh_path.name} ({len(mesh.faces)} faces); {args.views} views per size, one process")
        results = {}
        for width, height in ((640, 480), (224, 224)):
            cams = sample_cameras(args.views, np.random.default_rng(0), ViewConfig(width=width, height=height))
            it = iter(cams * 2)
            rate, cpu_rate = _rate(lambda: render_view(scene, next(it)), args.views)
            results[(width, height)] = cpu_rate
            print(f"render {width}x{height}: {rate:7.1f} views/s wall, {cpu_rate:7.1f} views/s per CPU-second")
        print(f"ratio 224x224 / 640x480 (CPU): {results[(224, 224)] / results[(640, 480)]:.2f}x")
        cams = sample_cameras(args.views, np.random.default_rng(0), ViewConfig())
        it = iter(cams * 2)
        mesh_table = RenderConfig(table_mode="mesh")
        rate, cpu_rate = _rate(lambda: render_view(scene, next(it), mesh_table), args.views)
        print(f"render 640x480, rasterised table (table_mode='mesh'): {rate:7.1f} views/s wall, "
              f"{cpu_rate:7.1f} per CPU-second; the analytic table is {results[(640, 480)] / cpu_rate:.1f}x faster")
        cam = sample_cameras(1, np.random.default_rng(1), ViewConfig())[0]
        view = render_view(scene, cam, RenderConfig())
        n_valid = int((view.depth > 0).sum())
        reps = 20
        start = time.perf_counter()
        for _ in range(reps):
            backproject(view.depth, view.camera, "world")
        dt = (time.perf_counter() - start) / reps
        print(f"backproject 640x480 ({n_valid} valid px) to world: {n_valid / dt / 1e6:6.1f} M points/s ({dt * 1000:.1f} ms)")
        obj = object_points(view, 0)
        start = time.perf_counter()
        for _ in range(reps):
            cloud = preprocess_cloud(obj)
        dt = (time.perf_counter() - start) / reps
        print(f"preprocess (crop + normalise) {obj.shape[0]} object points: {dt * 1000:.2f} ms -> {cloud.shape[0]} points")
        for k in (1024, 4096):
            pts = np.random.default_rng(0).uniform(-0.1, 0.1, (20000, 3))
            start = time.perf_counter()
            farthest_point_sampling(pts, k, np.random.default_rng(0))
            dt = time.perf_counter() - start
            print(f"FPS 20000 -> {k}: {dt * 1000:7.1f} ms")
        start = time.perf_counter()
        preprocess_cloud(obj, CloudConfig(n_points=1024), np.random.default_rng(0))
        print(f"preprocess + FPS {obj.shape[0]} -> 1024: {(time.perf_counter() - start) * 1000:.1f} ms")


if __name__ == "__main__":
    main()
