"""Soak run of the seed protocol: many random trials on many objects, with memory watched.

    python benchmarks/soak.py [--engine pybullet|mujoco] [--trials 10000] [--objects 40]
                              [--per-object 250] [--work DIR] [--seed 0]

Objects: bundled procedural objects (all seven categories, seeds 11, 12, ...) and pybullet's
``random_urdfs`` meshes, half each, prepared with the factory's defaults and put at a
seeded stable pose.  Grasps: per object, half antipodal candidates built like the
reference set's (most reach the physics phases: close, lift, shake) and half random poses
(a centre uniform in the object's bounding box grown by 3 cm, a uniformly random rotation,
a random width: most collide, some close on air or on an edge), in rounds of
``--per-object`` trials per object until ``--trials`` trials ran.  Every round builds a
fresh world (PyBullet) or model (MuJoCo), as the dataset factory does per scene.

Printed: trials/s per core, outcome counts (``unstable`` trials are labelled, never a
crash), exceptions (must be 0), and the resident memory at every 10 % of the run: as the
process holds it, peak, and what is still in use once glibc's ``malloc_trim`` has returned
freed heap (a leak grows the last one; the allocator keeping freed blocks only the first).
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np


def current_rss_mb() -> float:
    """Resident set size now (MB; Linux ``/proc``, else the peak)."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
        return pages * resource.getpagesize() / 2**20
    except (OSError, ValueError, IndexError):
        return peak_rss_mb()


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def trimmed_rss_mb() -> float:
    """Resident memory (MB) after glibc's ``malloc_trim`` returned the freed heap to the
    system: the memory still in use, which tells a leak from the allocator keeping freed
    blocks (the same as :func:`current_rss_mb` where glibc is not there)."""
    import ctypes
    import gc

    gc.collect()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass
    return current_rss_mb()


def random_grasps(mesh, pose: np.ndarray, n: int, rng: np.random.Generator):
    """``n`` grasps with uniformly random rotations and centres in the posed mesh's
    bounding box grown by 3 cm (world frame, MIDPOINT centres, widths 5–85 mm, contacts unknown)."""
    from scipy.spatial.transform import Rotation

    from gpnet.grasp import Grasps

    vertices = np.asarray(mesh.vertices) @ pose[:3, :3].T + pose[:3, 3]
    low, high = vertices.min(0) - 0.03, vertices.max(0) + 0.03
    low[2] = max(low[2], 0.0)
    centres = rng.uniform(low, high, size=(n, 3))
    rotations = Rotation.random(n, random_state=int(rng.integers(2**31))).as_matrix()
    widths = rng.uniform(0.005, 0.085, n)
    half = 0.5 * widths[:, None] * rotations[:, :, 0]
    grasps = Grasps.from_contacts(centres - half, centres + half, np.full(n, np.pi / 2))
    # the contacts only defined the axis and width: the rotation is the random one
    return grasps.replace(rotations=rotations, contacts=np.full((n, 2, 3), np.nan))


def soak_objects(count: int, work: Path):
    """``(object_id, mesh path)``: half bundled objects, half pybullet ``random_urdfs``."""
    from gpnet.objects.bundled import bundled_objects
    from gpnet.objects.pybullet_data import pybullet_meshes

    n_bundled = count // 2
    items = []
    seed = 11
    while len(items) < n_bundled:
        folder = bundled_objects(work / f"bundled-{seed}", count=7, seed=seed)
        items += [(p.stem, p) for p in sorted(folder.glob("*.obj"))]
        seed += 1
    items = items[:n_bundled]
    items += pybullet_meshes("random_urdfs", count - n_bundled)
    return items


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--engine", default="pybullet", help="pybullet or mujoco")
    parser.add_argument("--trials", type=int, default=10_000)
    parser.add_argument("--objects", type=int, default=40)
    parser.add_argument("--per-object", type=int, default=250, help="trials per object per round")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--work", type=Path, help="keep prepared objects here (default: a temporary folder)")
    args = parser.parse_args()

    sys.path.insert(0, str(Path(__file__).parent))
    from sim import antipodal_grasps

    from gpnet.grasp import Grasps
    from gpnet.gripper import load_gripper
    from gpnet.objects import ObjectConfig, prepare_object
    from gpnet.objects.normalise import NormalisationWarning
    from gpnet.sim import Outcome, SimTarget, check_choice, find_stable_poses, simulate

    check_choice(args.engine, "seed")
    work = args.work or Path(tempfile.mkdtemp(prefix="gpnet-soak-"))
    gripper = load_gripper()
    scenes = []
    for object_id, mesh in soak_objects(args.objects, work):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NormalisationWarning)
            try:
                prepared = prepare_object(mesh, work / "prepared", ObjectConfig(), object_id=object_id)
            except Exception as exc:  # a soak run reports a bad mesh and goes on
                print(f"{object_id}: not prepared ({exc})")
                continue
        pose = find_stable_poses(prepared, 1, seed=args.seed)[0]
        scenes.append((prepared, pose))
    print(f"{len(scenes)} objects; {args.trials} {args.engine} trials in rounds of {args.per_object} per object")

    rng = np.random.default_rng(args.seed)
    counts = np.zeros(len(Outcome), np.int64)
    errors, done, rounds = 0, 0, 0
    marks = [int(args.trials * k / 10) for k in range(1, 11)]
    memory = []
    start_cpu, start_wall = time.process_time(), time.perf_counter()
    while done < args.trials:
        prepared, pose = scenes[rounds % len(scenes)]
        rounds += 1
        n = min(args.per_object, args.trials - done)
        half = n // 2
        parts = [antipodal_grasps(prepared.mesh, pose, half, rng), random_grasps(prepared.mesh, pose, n - half, rng)]
        grasps = Grasps.concatenate([g for g in parts if len(g)])
        try:
            result = simulate(SimTarget.scene(prepared, pose), grasps, "seed", args.engine, gripper=gripper,
                              seed=int(rng.integers(2**31)))
            counts += np.bincount(result.outcome.astype(np.int64), minlength=len(Outcome))
        except Exception as exc:  # counted: the soak's point is that there are none
            errors += 1
            print(f"round {rounds} ({prepared.object_id}): {type(exc).__name__}: {exc}")
        done += len(grasps)
        while marks and done >= marks[0]:
            rss = current_rss_mb()
            memory.append((marks.pop(0), rss, peak_rss_mb(), trimmed_rss_mb()))
            print(f"  {memory[-1][0]:>7d} trials: rss {rss:7.1f} MB (in use after malloc_trim {memory[-1][3]:7.1f}), "
                  f"peak {memory[-1][2]:7.1f} MB, {done / (time.process_time() - start_cpu):6.1f} trials/CPU-s",
                  flush=True)
    cpu, wall = time.process_time() - start_cpu, time.perf_counter() - start_wall
    print(f"\n{done} trials in {cpu:.1f} CPU-s ({wall:.1f} s wall): {done / cpu:.1f} trials/s per core; "
          f"exceptions {errors}")
    print("outcomes: " + ", ".join(f"{o.label} {int(counts[o])}" for o in Outcome))
    rss = np.array([m[1] for m in memory])
    used = np.array([m[3] for m in memory])
    print(f"resident memory over the run: {rss.min():.1f}-{rss.max():.1f} MB (first tenth {rss[0]:.1f}, "
          f"last {rss[-1]:.1f}); in use after malloc_trim {used.min():.1f}-{used.max():.1f} MB; "
          f"peak {memory[-1][2]:.1f} MB")


if __name__ == "__main__":
    main()
