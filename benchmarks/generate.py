"""Dataset-factory throughput: objects/hour per core end to end, time share per stage, and
the speed-up from 1 to 2 workers.

    python benchmarks/generate.py [--objects 6] [--workers 1 2] [--preset default]

Uses the bundled synthetic objects (seed 0) in a temporary folder; each worker count gets a
fresh dataset folder (prepared objects are rebuilt too, so every stage is counted).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from gpnet.data.config import ExecutionOptions, preset
from gpnet.data.factory import generate_dataset
from gpnet.data.pipeline import STAGES
from gpnet.objects.bundled import bundled_objects


def run(objects: int, workers: int, config, root: Path) -> tuple[float, dict]:
    sources = bundled_objects(root / "sources", count=objects)
    start = time.perf_counter()
    manifest = generate_dataset([sources], root / f"ds-{workers}", config, ExecutionOptions(jobs=workers))
    return time.perf_counter() - start, manifest


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", type=int, default=6)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--preset", default="default")
    args = parser.parse_args()
    config = preset(args.preset)
    os.environ.setdefault("GPNET_CACHE_DIR", tempfile.mkdtemp(prefix="gpnet-bench-cache-"))
    walls = {}
    with tempfile.TemporaryDirectory(prefix="gpnet-bench-generate-") as tmp:
        for workers in args.workers:
            wall, manifest = run(args.objects, workers, config, Path(tmp))
            walls[workers] = wall
            totals = manifest["totals"]
            stage_sum = {s: sum(t.get(s, 0.0) for t in manifest["timings"].values()) for s in STAGES}
            busy = sum(stage_sum.values())
            print(f"\n{workers} worker(s): {totals['objects']} objects, {totals['candidates']} candidates, "
                  f"{totals['views']} views in {wall:.1f} s wall")
            print(f"  objects/hour: {3600 * totals['objects'] / wall:.1f} total, "
                  f"{3600 * totals['objects'] / wall / workers:.1f} per core")
            print("  time share per stage: " + ", ".join(f"{s} {100 * v / busy:.1f} %" for s, v in stage_sum.items()))
            if manifest["failed"]:
                print(f"  failed: {manifest['failed']}")
    if 1 in walls and 2 in walls:
        print(f"\nspeed-up 1 -> 2 workers: {walls[1] / walls[2]:.2f}x")


if __name__ == "__main__":
    main()
