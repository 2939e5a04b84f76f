"""A/B of a training-recipe change: two short runs warm-started from the shipped checkpoint
on the same views of a dataset's train split, compared on the validation objects that
``gpnet.train`` holds out (whole objects no step saw), on the inference distribution
(pair precision, grasps per view, rule success@10 %).

    python scripts/dense/ab_recipe.py DATASET OUT --views 240 --arm base --arm "yaw_augmentation=True" ...

Each ``--arm`` is a comma-separated list of TrainConfig overrides (``base``: none).
"""
import argparse
import json
from pathlib import Path

import numpy as np

from gpnet.data import GraspViewDataset
from gpnet.model.checkpoint import DEFAULT_CHECKPOINT
from gpnet.model.train import TrainConfig, train


class Subset:
    def __init__(self, source, indices):
        self.source, self.indices = source, list(indices)
        self.index = [source.index[i] for i in self.indices]

    def __len__(self):
        return len(self.indices)

    def __getitem__(self, i):
        return self.source[self.indices[i]]


def parse_arm(text: str) -> dict:
    if text == "base":
        return {}
    out = {}
    for item in text.split(","):
        key, value = item.split("=")
        out[key.strip()] = json.loads(value.strip().lower() if value.strip() in ("True", "False") else value.strip()) \
            if value.strip() not in ("mean", "original", "cosine", "constant") else value.strip()
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("data")
    ap.add_argument("out", type=Path)
    ap.add_argument("--views", type=int, default=240)
    ap.add_argument("--arm", action="append", default=[])
    ap.add_argument("--shipped", action="store_true", help="also evaluate the shipped checkpoint itself")
    ap.add_argument("--lr", type=float, default=3e-4)
    args = ap.parse_args()
    source = GraspViewDataset(args.data, split="train")
    pick = np.linspace(0, len(source) - 1, args.views).astype(int)
    data = Subset(source, pick)
    base = TrainConfig(epochs=1, lr=args.lr, angle_weight=1.0, decoded_grasps_per_view=256, max_val_views=60,
                       inference_val_views=40, checkpoint_every=1000, seed=0)
    results = {}
    if args.shipped:  # the starting point, on the same held-out views
        import torch

        from gpnet.model.batch import object_ids_of
        from gpnet.model.inference import load_model
        from gpnet.model.train import evaluate_inference, inference_metrics, split_objects

        ids = object_ids_of(data)
        _, val_objects = split_objects(ids, base.val_fraction, base.seed)
        val_idx = np.array([i for i, o in enumerate(ids) if o in set(val_objects)])
        val_idx = np.sort(val_idx[np.random.default_rng([base.seed, 11]).permutation(len(val_idx))[:base.max_val_views]])
        torch.set_num_threads(1)
        m = inference_metrics(evaluate_inference(load_model(), data, val_idx[:base.inference_val_views], "cpu", base.seed))
        results["shipped"] = m
        print("shipped", json.dumps(m), flush=True)
    for arm in args.arm:
        config = base.replace(**parse_arm(arm))
        row = train(data, args.out / arm.replace("=", "-").replace(",", "_"), config, init=DEFAULT_CHECKPOINT)
        results[arm] = {k: row.get(k) for k in ("train_total", "val_total", "val_pairs_precision", "val_pairs_recall",
                                                 "val_grasps_mean", "val_rule_success10", "seconds")}
        print(arm, json.dumps(results[arm]), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "ab.json").write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
