"""Train the next shipped checkpoint on the dense dataset's train split, warm-started from
the shipped checkpoint (one sitting; run it under torchrun for several processes):

    OMP_NUM_THREADS=1 torchrun --standalone --nproc_per_node 2 scripts/dense/train_checkpoint.py DATASET RUN \\
        [--epochs 3] [--lr 3e-4] [--set yaw_augmentation=true ...]
    python scripts/dense/train_checkpoint.py DATASET RUN --also DATASET2   # train splits of both

With ``--also``, the train splits of several datasets are trained on together; an object id
already in an earlier dataset is skipped (:class:`gpnet.model.batch.ConcatViews`).

The recipe (every departure from the original A/B-tested on held-out objects, README
"The shipped checkpoint") is the TrainConfig below plus ``--set`` overrides.
"""
import argparse
import json

import torch

from gpnet.data import GraspViewDataset
from gpnet.model.batch import ConcatViews
from gpnet.model.checkpoint import DEFAULT_CHECKPOINT
from gpnet.model.train import TrainConfig, train


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("data")
    ap.add_argument("run")
    ap.add_argument("--epochs", type=int, default=3)
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--init", default=str(DEFAULT_CHECKPOINT))
    ap.add_argument("--set", action="append", default=[], help="TrainConfig field=JSON value")
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--also", action="append", default=[], help="another dataset whose train split is added")
    args = ap.parse_args()
    torch.set_num_threads(1)
    overrides = {}
    for item in args.set:
        key, value = item.split("=", 1)
        try:
            overrides[key] = json.loads(value)
        except json.JSONDecodeError:
            overrides[key] = value
    # half the original's rows per step (2,000 proposals, 1,000 annotated grasps): the same
    # held-out success in the A/B of sittings M1/M2 (README), for less CPU per step
    config = TrainConfig(epochs=args.epochs, lr=args.lr, angle_weight=1.0, decoded_grasps_per_view=256,
                         proposals_per_view=2000, grasps_per_view=1000,
                         max_val_views=200, inference_val_views=60, checkpoint_every=1, seed=0).replace(**overrides)
    source = GraspViewDataset(args.data, split="train")
    if args.also:
        source = ConcatViews([source] + [GraspViewDataset(d, split="train") for d in args.also])
    row = train(source, args.run, config, init=None if args.resume else args.init, resume=args.resume,
                progress=False, on_epoch=lambda r: print(json.dumps(r), flush=True))
    print("last epoch:", json.dumps(row))


if __name__ == "__main__":
    main()
