#!/usr/bin/env bash
# Reproduce the shipped checkpoint src/gpnet/checkpoints/gpnet_compact.pt (see README).
# Two sittings, each warm-started from the one before (no ShapeNet mesh anywhere):
#  1. the previous checkpoint (git: scripts/checkpoint/reproduce.sh at commit 888d072): 120 bundled
#     objects of seed 1 + random_urdfs 000-079, sparse labels, 5 epochs from scratch;
#  2. this script: one epoch on the dense-label set (scripts/dense), as far as it was generated
#     for this sitting: the 140 bundled objects of seed 1 and random_urdfs 000-043 (184 objects;
#     the seed-0 bundled set of `gpnet demo` and random_urdfs 900-999 are held out), 2 scenes x
#     16 views, 375 pairs x 4 pitches per scene, MuJoCo engine.
# The checkpoint was trained with the code of commit 2c27efb; later code rounds a few training
# ops differently (the backbone's group max and ReLUs, candidate distances), so it reproduces the
# same recipe but not the same bits.
set -euo pipefail
WORK=${1:-gpnet-checkpoint-work}
INIT=${INIT:?set INIT to the previous checkpoint (step 1)}
mkdir -p "$WORK"
here=$(cd "$(dirname "$0")" && pwd)
python "$here/make_sources.py" "$WORK/sources" 140 44
python "$here/../dense/generate_config.py" "$WORK/generate.json"
gpnet generate --objects "$WORK/sources" --out "$WORK/data" --config "$WORK/generate.json" --jobs 2
OMP_NUM_THREADS=1 python "$here/../dense/train_checkpoint.py" "$WORK/data" "$WORK/run" --epochs 1 --lr 3e-4 \
  --init "$INIT" --set yaw_augmentation=true --set lr_schedule=cosine --set offset_loss=original \
  --set weight_repeats=true --set proposals_per_view=4000 --set grasps_per_view=2000  # the rows it was trained with
echo "checkpoint: $WORK/run/checkpoints/best.pt"
