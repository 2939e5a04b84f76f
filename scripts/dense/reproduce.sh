#!/usr/bin/env bash
# Regenerate the dense training set byte-identically (see README, "Dense labels").
# Objects: 140 bundled synthetic objects of seed 1 (the seed-0 set of `gpnet demo` is held out)
# and random_urdfs 000-360 that ship with pybullet (random_urdfs 900-999 are held out; 168 has NaN
# vertices and is refused, so 360 makes the 500th object).
# Resumable: rerun the same command after an interruption.
set -euo pipefail
WORK=${1:-gpnet-dense-work}
JOBS=${JOBS:-2}
mkdir -p "$WORK"
here=$(cd "$(dirname "$0")" && pwd)
python "$here/../checkpoint/make_sources.py" "$WORK/sources" 140 361
python "$here/generate_config.py" "$WORK/generate.json"
gpnet generate --objects "$WORK/sources" --out "$WORK/data" --config "$WORK/generate.json" --jobs "$JOBS"
