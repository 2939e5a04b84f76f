"""Rendering throughput on one core: views/s of both renderer backends (pybullet's
TinyRenderer and Blender Cycles), back-projection and FPS rates.

    python benchmarks/render.py [--views 20] [--blender-views 4] [--no-blender] [--mesh PATH]

Uses the first GPNet training mesh in ../shared/objects/gpnet-train when present (else a
trimesh capsule), resting on its bounding-box face, from seeded default views.  The
Blender backend (skipped, with the reason, where it is not set up) renders with one Cycles
thread and its default settings; its CPU time is the worker process's (from /proc) plus
this one's, so "per CPU-second" is views/s per core.  The load average is printed: on a
shared machine wall-clock rates fall, per-CPU-second rates much less.
"""

from __future__ import annotations

import argparse
import os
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


def _process_cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _blender_rates(scene: RenderScene, n_views: int) -> None:
    from gpnet.render import BlenderConfig, render_views
    from gpnet.render.blender_renderer import ENV_THREADS, blender_problem, blender_worker

    os.environ[ENV_THREADS] = "1"  # one Cycles thread: views/s per core
    problem = blender_problem()
    if problem is not None:
        print(f"blender: skipped ({problem})")
        return
    worker = blender_worker()
    config = RenderConfig(backend="blender")
    b = config.blender
    print(f"blender {worker.version} (Cycles, CPU, 1 thread, {b.samples} samples, {b.max_bounces} bounce(s)); "
          f"{n_views} views per size in one batch")
    for width, height in ((640, 480), (224, 224)):
        cams = sample_cameras(n_views + 1, np.random.default_rng(0), ViewConfig(width=width, height=height))
        render_views(scene, cams[:1], config)  # warm-up (loads the mesh into the worker)
        wall, cpu, worker_cpu = time.perf_counter(), time.process_time(), _process_cpu_seconds(worker.proc.pid)
        render_views(scene, cams[1:], config)
        wall = time.perf_counter() - wall
        cpu = time.process_time() - cpu + _process_cpu_seconds(worker.proc.pid) - worker_cpu
        print(f"blender {width}x{height}: {n_views / wall:7.2f} views/s wall, {n_views / cpu:7.2f} views/s per CPU-second "
              f"({cpu / n_views:.2f} CPU-s per view)")
    low = RenderConfig(backend="blender", blender=BlenderConfig(samples=1))
    cams = sample_cameras(n_views, np.random.default_rng(0), ViewConfig(width=224, height=224))
    start = time.perf_counter(), time.process_time(), _process_cpu_seconds(worker.proc.pid)
    render_views(scene, cams, low)
    cpu = time.process_time() - start[1] + _process_cpu_seconds(worker.proc.pid) - start[2]
    print(f"blender 224x224, 1 sample (depth and mask are the same at any sample count): {n_views / cpu:7.2f} views/s per CPU-second")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--views", type=int, default=20)
    parser.add_argument("--blender-views", type=int, default=4)
    parser.add_argument("--no-blender", action="store_true", help="Skip the Blender backend.")
    parser.add_argument("--mesh", default=None)
    args = parser.parse_args()
    print(f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at the start")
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
        if not args.no_blender:
            _blender_rates(scene, args.blender_views)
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
        print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
