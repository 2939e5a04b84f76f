"""Benchmark: rule-based matching throughput, and planner times per observation (seed table 1).

    python benchmarks/evaluate.py [--predictions 10000] [--positives 10000] [--mesh PATH] [--views 2]

1. Rule matching of N ranked predictions against M positives (blocked all-pairs distance
   matrices) — wall-clock seconds and pairs/s, and the speed-up over a per-pair Python loop
   (measured on a subset, the results compared).
2. Each planner (antipodal GPD-like baseline, random; GPNet when a checkpoint is given) on
   rendered views of one mesh, asked for 10k grasps: seconds per view and grasps produced.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from gpnet.evaluate.config import RuleConfig
from gpnet.evaluate.rule import match_predictions
from gpnet.grasp import Grasps, rotation_distance

SHARED_MESH = Path(__file__).resolve().parents[2] / "shared/objects/gpnet-train/10d3d5961e00b2133ff038bc77759685.obj"


def random_grasps(n: int, rng: np.random.Generator) -> Grasps:
    return Grasps(rng.normal(0.0, 0.03, (n, 3)), Rotation.random(n, random_state=rng).as_matrix(),
                  scores=rng.uniform(0, 1, n))


def naive(pred: Grasps, pos: Grasps, cfg: RuleConfig) -> np.ndarray:
    matched = np.zeros(len(pred), bool)
    for i in range(len(pred)):
        for j in range(len(pos)):
            if (np.linalg.norm(pred.centres[i] - pos.centres[j]) <= cfg.centre_threshold and
                    rotation_distance(pred.rotations[i:i + 1], pos.rotations[j:j + 1])[0] <= math.radians(cfg.angle_threshold_deg)):
                matched[i] = True
                break
    return matched


def bench_rule(n: int, m: int) -> None:
    rng = np.random.default_rng(0)
    pred, pos, cfg = random_grasps(n, rng), random_grasps(m, rng), RuleConfig()
    t = time.perf_counter()
    result = match_predictions(pred, pos, cfg)
    fast = time.perf_counter() - t
    print(f"rule matching {n} x {m}: {fast:.2f} s ({n * m / fast / 1e6:.1f} M pairs/s), "
          f"{result.prediction_matched.mean() * 100:.1f} % of predictions match")
    k = 200
    t = time.perf_counter()
    slow_matched = naive(pred[:k], pos[:k], cfg)
    slow = time.perf_counter() - t
    t = time.perf_counter()
    sub = match_predictions(pred[:k], pos[:k], cfg)
    sub_fast = time.perf_counter() - t
    assert np.array_equal(slow_matched, sub.prediction_matched), "fast and naive disagree"
    print(f"naive loop {k} x {k}: {slow:.2f} s; blocked: {sub_fast * 1e3:.1f} ms; speed-up {slow / sub_fast:.0f}x (same matches)")


def bench_planners(mesh: Path, views: int, checkpoint: str | None) -> None:
    from gpnet.evaluate.benchmark import render_observations
    from gpnet.evaluate.planners import make_planner

    if not mesh.is_file():
        print(f"{mesh}: not found; planner timings skipped")
        return
    obs = render_observations(mesh.parent, [mesh.stem], views, seed=0)
    names = ["antipodal", "random"] + (["gpnet"] if checkpoint else [])
    print(f"planners on {len(obs)} rendered view(s) of {mesh.stem} ({[len(o.points) for o in obs]} points), 10k grasps asked")
    for name in names:
        planner = make_planner(name, 10_000, 0, checkpoint)
        for o in obs:
            grasps, timing = planner.plan(o)
            stages = ", ".join(f"{k} {v:.2f}" for k, v in timing.items() if k.endswith("_s") and k != "total_s")
            print(f"  {name:9s} view {o.view}: {timing['total_s']:.2f} s, {len(grasps)} grasps ({stages})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--predictions", type=int, default=10_000)
    parser.add_argument("--positives", type=int, default=10_000)
    parser.add_argument("--mesh", type=Path, default=SHARED_MESH)
    parser.add_argument("--views", type=int, default=2)
    parser.add_argument("--checkpoint", default=None)
    args = parser.parse_args()
    bench_rule(args.predictions, args.positives)
    bench_planners(args.mesh, args.views, args.checkpoint)


if __name__ == "__main__":
    main()
