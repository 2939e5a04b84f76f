#!/usr/bin/env bash
# Regenerate the friction-cone benchmark's set byte-identically (README, "Normals next to edges"):
# 84 bundled objects of seed 7 (12 per category; seeds 0 and 1 are the demo's and the training
# set's), 1 scene and 4 views (320x240) each, the dense set's sampling (375 pairs x 4 pitches),
# MuJoCo engine, seed protocol; then the pass rates with and without the normal radius.
# Resumable: rerun the same command after an interruption.
set -euo pipefail
WORK=${1:-gpnet-friction-cone-work}
JOBS=${JOBS:-2}
mkdir -p "$WORK"
here=$(cd "$(dirname "$0")" && pwd)
gpnet objects synth --category all --count 12 --seed 7 --meshes-only --out "$WORK/sources"
python "$here/../dense/generate_config.py" "$WORK/generate.json" --scenes 1 --views 4
gpnet generate --objects "$WORK/sources" --out "$WORK/data" --config "$WORK/generate.json" --jobs "$JOBS"
python "$here/../../benchmarks/friction_cone.py" "$WORK/data"
python "$here/../../benchmarks/friction_cone.py" "$WORK/data" --normal-radius 0
