#!/usr/bin/env bash
# Reproduce the shipped checkpoint src/gpnet/checkpoints/gpnet_compact.pt (see README).
# Training objects: 120 bundled synthetic objects of seed 1 (the seed-0 bundled set used by
# `gpnet demo` and the README's evaluation is held out) + the first 80 random_urdfs meshes
# that ship with pybullet. No ShapeNet mesh is used.
set -euo pipefail
WORK=${1:-gpnet-checkpoint-work}
mkdir -p "$WORK"
here=$(cd "$(dirname "$0")" && pwd)
python "$here/make_sources.py" "$WORK/sources" 120 80
python "$here/generate_config.py" "$WORK/generate.json"
gpnet generate --objects "$WORK/sources" --out "$WORK/data" --config "$WORK/generate.json" --jobs 2
OMP_NUM_THREADS=1 torchrun --standalone --nproc_per_node 2 -m gpnet.cli.main train \
  --data "$WORK/data" --out "$WORK/run" --model compact --lr 0.001 --angle-weight 1.0 --decoded-grasps 256 \
  --epochs "${EPOCHS:-8}" --threads 1 --seed 0 --checkpoint-every 1
echo "best checkpoint (lowest validation loss): $WORK/run/checkpoints/best.pt"
