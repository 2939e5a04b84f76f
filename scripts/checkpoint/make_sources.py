"""Training objects for the shipped checkpoint: bundled synthetic objects (seed 1, disjoint
from the seed-0 bundled set used for evaluation) and pybullet_data's random_urdfs meshes.

    python scripts/checkpoint/make_sources.py OUT N_SYNTHETIC N_RANDOM_URDFS
"""

import argparse
import shutil
from pathlib import Path

from gpnet.objects.bundled import bundled_objects
from gpnet.objects.pybullet_data import pybullet_meshes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="folder the source meshes are written to")
    parser.add_argument("n_synthetic", type=int, help="bundled synthetic objects (seed 1)")
    parser.add_argument("n_random_urdfs", type=int, help="pybullet_data random_urdfs meshes")
    args = parser.parse_args()
    if args.n_synthetic < 1 or args.n_random_urdfs < 0:
        parser.error("need n_synthetic >= 1 and n_random_urdfs >= 0")
    bundled_objects(args.out, count=args.n_synthetic, seed=1)
    for object_id, path in pybullet_meshes("random_urdfs", args.n_random_urdfs):
        shutil.copyfile(path, args.out / f"{object_id}.obj")
    print(len(list(args.out.glob("*.obj"))), "sources in", args.out)


if __name__ == "__main__":
    main()
