"""Split GPNet's training meshes for the method check (README "Method check"): a stratified,
seeded draw of 30 held-out objects (3 of the boxes, 2 of the cylinders, 25 of the ShapeNetSem
objects, NumPy ``default_rng(0)``); the other 166 are the training objects.

    python scripts/method_check/split.py GPNET_TRAIN_DIR WORK

Writes ``WORK/sources/<id>.obj`` (training objects), ``WORK/heldout/<id>.obj`` (held out) and
``WORK/split.json``. The meshes are ShapeNet-derived: never ship them or anything trained on them.
"""
import argparse
import json
import shutil
from pathlib import Path

import numpy as np

STRATA = (("box", 3), ("cylinder", 2), ("", 25))  # prefix ("" = the rest), how many held out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", type=Path, help="folder of GPNet's processed <id>.obj meshes")
    ap.add_argument("work", type=Path)
    args = ap.parse_args()
    ids = sorted(p.stem for p in args.meshes.glob("*.obj"))
    if not ids:
        ap.error(f"no .obj meshes in {args.meshes}")
    rng = np.random.default_rng(0)
    held, left = [], list(ids)
    named = tuple(p for p, _ in STRATA if p)
    for prefix, count in STRATA:
        pool = [i for i in left if (i.startswith(prefix) if prefix else not i.startswith(named))]
        if len(pool) < count:
            ap.error(f"only {len(pool)} objects for stratum {prefix or 'other'!r}, need {count}")
        pick = sorted(rng.choice(pool, size=count, replace=False).tolist())
        held += pick
        left = [i for i in left if i not in pick]
    for folder, chosen in (("sources", left), ("heldout", held)):
        (args.work / folder).mkdir(parents=True, exist_ok=True)
        for object_id in chosen:
            shutil.copyfile(args.meshes / f"{object_id}.obj", args.work / folder / f"{object_id}.obj")
    (args.work / "split.json").write_text(json.dumps({"train": left, "heldout": sorted(held)}, indent=1))
    print(f"{len(left)} training objects in {args.work / 'sources'}, {len(held)} held out in {args.work / 'heldout'}")


if __name__ == "__main__":
    main()
