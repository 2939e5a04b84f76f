"""How many grasps can survive inference's filters and NMS on a view, at most?

    python benchmarks/nms_ceiling.py DATASET [DATASET ...] [--fractions 0.25,0.5,1] [--seed 0] [--per-object]

For the first view of every object of datasets made by ``gpnet generate``, the *annotated
successful* grasps of that view's scene are put through what :func:`gpnet.predict` applies
after scoring: a contact must be observed (an observed point within the label radius, as in
training), then :func:`gpnet.model.inference.filter_grasps` with the default
:class:`~gpnet.model.inference.PredictConfig` (collision with the observed cloud, the view's
shadow, NMS at 4 cm AND 60°), the grasps ranked in a random order. What is left is what a
planner that proposed every annotated success, and nothing else, would show on that view:
a ceiling for the "grasps per view" a planner can reach on these objects at this label density.

``--fractions`` repeats it on random subsets of the annotations (the same subsets for every
object) to show how the ceiling grows with the number of candidates tried per object.
Printed per category (the object id's prefix): objects, median successes per scene, and per
fraction the median left by NMS alone (a contact observed) and after all the filters, then the
median and the share of views with at least 10 over all objects.
"""

from __future__ import annotations

import argparse
import collections
from pathlib import Path

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("datasets", type=Path, nargs="+")
    parser.add_argument("--fractions", default="0.25,0.5,1", help="comma-separated shares of the annotations")
    parser.add_argument("--seed", type=int, default=0, help="the ranking's and the subsets' seed")
    parser.add_argument("--per-object", action="store_true", help="also print each object's row")
    args = parser.parse_args()
    fractions = [float(f) for f in args.fractions.split(",")]

    from scipy.spatial import cKDTree

    from gpnet.data.labels import LabelConfig
    from gpnet.data.reader import GraspViewDataset
    from gpnet.model.inference import PredictConfig, decode_grasps, filter_grasps

    radius = LabelConfig().contact_tolerance
    nms_only = PredictConfig(collision_check=False, max_occluded=1.0)
    default = PredictConfig()
    # per category: rows of (successes, then per fraction: NMS only, all filters)
    rows = collections.defaultdict(list)
    for root in args.datasets:
        dataset = GraspViewDataset(root, split="all")
        first = {}
        for item, (object_id, _) in enumerate(dataset.index):
            first.setdefault(object_id, item)
        for object_id, item in first.items():
            points, _, camera = dataset.observed_view(*dataset.index[item], item)
            sample = dataset[item]
            success = sample["gt_success"]
            row = [int(success.sum())]
            contacts = sample["gt_contacts"][success].astype(np.float64)
            seen = np.zeros(len(contacts), dtype=bool)
            if len(contacts) and len(points):
                tree = cKDTree(points)
                seen = (tree.query(contacts[:, 0])[0] <= radius) | (tree.query(contacts[:, 1])[0] <= radius)
            rng = np.random.default_rng(args.seed)
            grasps = decode_grasps(contacts[:, 0], sample["gt_centres"][success].astype(np.float64),
                                   sample["gt_cos"][success].astype(np.float64), rng.random(len(contacts)))
            order = rng.permutation(len(contacts))
            for fraction in fractions:
                subset = np.sort(order[:int(round(fraction * len(order)))])
                subset = subset[seen[subset]]
                for config in (nms_only, default):
                    kept = filter_grasps(grasps[subset], points, config, camera_position=camera.position) \
                        if len(subset) else subset
                    row.append(len(kept))
            rows[object_id.split("-")[0]].append(row)
            if args.per_object:
                print(object_id, row[0], " ".join(f"{a}/{b}" for a, b in zip(row[1::2], row[2::2])))
    if not rows:
        parser.error("no objects in the datasets")
    header = "  ".join(f"{f:g}: NMS / filters" for f in fractions)
    print(f"{'category':14s} {'objects':>7s} {'successes':>9s}  {header}")
    for category, table in sorted(rows.items()):
        t = np.asarray(table)
        cells = "  ".join(f"{np.median(t[:, 1 + 2 * i]):>7.0f} / {np.median(t[:, 2 + 2 * i]):<7.0f}"
                          for i in range(len(fractions)))
        print(f"{category:14s} {len(t):7d} {np.median(t[:, 0]):9.0f}  {cells}")
    t = np.concatenate([np.asarray(v) for v in rows.values()])
    for i, fraction in enumerate(fractions):
        after = t[:, 2 + 2 * i]
        print(f"all, {fraction:g} of the annotations: median {np.median(after):.0f} grasps per view after the "
              f"filters and NMS (NMS alone {np.median(t[:, 1 + 2 * i]):.0f}), {100 * np.mean(after >= 10):.1f} % of "
              f"the {len(t)} views with >= 10")


if __name__ == "__main__":
    main()
