#!/usr/bin/env bash
# Reproduce the shipped 6-DOF-GraspNet-style checkpoint src/gpnet/checkpoints/graspnet6dof.pt
# (see README, "6-DOF-GraspNet-style baseline"). No ShapeNet mesh anywhere: the same 184 free
# objects as the shipped GPNet checkpoint's last sitting (scripts/checkpoint/reproduce.sh: the
# 140 bundled objects of seed 1 and random_urdfs 000-043, dense labels: 2 scenes x 16 views,
# 375 pairs x 4 pitches per scene, MuJoCo engine), the dataset's train split, from scratch:
# 6 epochs, Adam 2e-4 with a cosine decay, yaw augmentation, one torch thread.
# The held-out objects (the seed-0 bundled set of `gpnet demo`, random_urdfs 900-999) are not used.
set -euo pipefail
WORK=${1:-gpnet-graspnet6dof-work}
mkdir -p "$WORK"
here=$(cd "$(dirname "$0")" && pwd)
python "$here/../checkpoint/make_sources.py" "$WORK/sources" 140 44
python "$here/../dense/generate_config.py" "$WORK/generate.json"
gpnet generate --objects "$WORK/sources" --out "$WORK/data" --config "$WORK/generate.json" --jobs "${JOBS:-2}"
OMP_NUM_THREADS=1 gpnet train --model graspnet6dof --data "$WORK/data" --out "$WORK/run" --epochs 6 --lr 2e-4 \
  --lr-schedule cosine --yaw-augmentation --threads 1 --checkpoint-every 1
echo "checkpoint: $WORK/run/checkpoints/best.pt"
