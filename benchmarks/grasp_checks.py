"""Speed of the kinematic grasp checks inference runs on every kept grasp, fast vs naive.

    python benchmarks/grasp_checks.py [--grasps 2000] [--naive-grasps 100] [--object mug-s0-000]

One rendered view (320x240, view 0, seed 0) of a bundled object gives the observed cloud
and the camera; ``--grasps`` random grasps (seeded) are placed around the cloud.  For each
check it prints grasps/s of the fast op and of its naive twin (on the first
``--naive-grasps`` grasps, which must agree with the fast op there) and their ratio:

* ``gripper_hits_points`` (:mod:`gpnet.grasp.collision`): the open gripper, swept over the
  5 cm approach, against the observed points;
* ``occluded_fraction`` (:mod:`gpnet.grasp.occlusion`): the share of each gripper box in the
  cloud's shadow (125 grid points per box; the naive twin checks each against every point).
"""

from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np


def _view(object_id: str, folder: Path):
    from gpnet.objects import prepare_object
    from gpnet.objects.bundled import bundled_objects
    from gpnet.objects.normalise import NormalisationWarning
    from gpnet.render import ViewConfig
    from gpnet.render.run import render_view_cloud

    sources = bundled_objects(folder / "sources", count=14, seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NormalisationWarning)
        prepared = prepare_object(sources / f"{object_id}.obj", folder / "objects", object_id=object_id)
    observed = render_view_cloud(prepared, 0, 0, ViewConfig(width=320, height=240))
    return observed.points, observed.view.camera.position


def _rate(fn, n: int) -> tuple[float, object]:
    start = time.process_time()
    out = fn()
    return n / max(time.process_time() - start, 1e-9), out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grasps", type=int, default=2000)
    parser.add_argument("--naive-grasps", type=int, default=100)
    parser.add_argument("--object", default="mug-s0-000", help="a bundled object id (seed 0, first 14)")
    args = parser.parse_args()

    from scipy.spatial.transform import Rotation

    from gpnet.grasp import Grasps
    from gpnet.grasp.collision import gripper_hits_points, gripper_hits_points_naive
    from gpnet.grasp.occlusion import gripper_sample_points, occluded_fraction, occluded_points_naive
    from gpnet.gripper import load_gripper

    with tempfile.TemporaryDirectory() as tmp:
        points, camera = _view(args.object, Path(tmp))
    rng = np.random.default_rng(0)
    centres = points[rng.integers(0, len(points), args.grasps)] + rng.normal(0.0, 0.02, (args.grasps, 3))
    grasps = Grasps(centres, Rotation.random(args.grasps, random_state=1).as_matrix())
    few = grasps[: args.naive_grasps]
    spec = load_gripper()
    print(f"{args.object}: {len(points)} observed points, {args.grasps} grasps (naive twins: {len(few)}), CPU time")

    gripper_hits_points(few[:8], spec, points, approach=0.05)   # warm-up (torch's first products)
    fast, hits = _rate(lambda: gripper_hits_points(grasps, spec, points, approach=0.05), len(grasps))
    slow, naive_hits = _rate(lambda: gripper_hits_points_naive(few, spec, points, approach=0.05), len(few))
    assert np.array_equal(hits[: len(few)], naive_hits), "collision check disagrees with its naive twin"
    print(f"collision (5 cm sweep)  {fast:10.0f} grasps/s   naive {slow:8.0f} grasps/s   {fast / slow:6.1f}x"
          f"   ({hits.mean() * 100:.0f} % hit)")

    fast, hidden = _rate(lambda: occluded_fraction(grasps, spec, points, camera), len(grasps))

    def naive_fraction():
        samples = gripper_sample_points(few, spec)
        flags = occluded_points_naive(samples.reshape(-1, 3), points, camera)
        return flags.reshape(samples.shape[:3]).mean(axis=2)

    slow, naive_hidden = _rate(naive_fraction, len(few))
    assert np.array_equal(hidden[: len(few)], naive_hidden), "occlusion check disagrees with its naive twin"
    print(f"occlusion (375 samples) {fast:10.0f} grasps/s   naive {slow:8.0f} grasps/s   {fast / slow:6.1f}x"
          f"   (mean hidden share of the most hidden box {hidden.max(axis=1).mean():.2f})")


if __name__ == "__main__":
    main()
