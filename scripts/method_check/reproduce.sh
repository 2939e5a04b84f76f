#!/usr/bin/env bash
# The method check of #14 (README "Method check"; never shipped: GPNet's meshes are ShapeNet-derived).
# Dense labels on GPNet's training meshes minus 30 held out (split.py), the shipped checkpoint's
# recipe on them (warm start from the shipped checkpoint, recipe B), then the GPNet-protocol
# held-out evaluation of the result, the shipped checkpoint and the antipodal baseline on the 30.
#   scripts/method_check/reproduce.sh ../shared/objects/gpnet-train WORK [EPOCHS]
# Resumable: generation resumes; training resumes with RESUME=1.
set -euo pipefail
MESHES=$1
WORK=$2
EPOCHS=${3:-2}
JOBS=${JOBS:-2}
here=$(cd "$(dirname "$0")" && pwd)
python "$here/split.py" "$MESHES" "$WORK"
python "$here/../dense/generate_config.py" "$WORK/generate.json" --scale-policy none
gpnet generate --objects "$WORK/sources" --out "$WORK/data" --config "$WORK/generate.json" --jobs "$JOBS" \
  || [ -f "$WORK/data/manifest.json" ]  # exit 1 after naming refused meshes; the rest were written
OMP_NUM_THREADS=1 python "$here/../dense/train_checkpoint.py" "$WORK/data" "$WORK/run" --epochs "$EPOCHS" --lr 3e-4 \
  --set yaw_augmentation=true --set lr_schedule=cosine --set offset_loss=original --set weight_repeats=true \
  --set proposals_per_view=4000 --set grasps_per_view=2000 ${RESUME:+--resume}  # the rows of the README's run
last=$(ls "$WORK"/run/checkpoints/epoch_*.pt | sort | tail -1)  # the annealed end of the schedule
python "$here/../dense/heldout_eval.py" "$WORK/eval" --bundled 0 --urdfs 0 --sources "$WORK/heldout" --scale-policy none \
  --planner "gpnet:$last" --planner gpnet --planner antipodal
