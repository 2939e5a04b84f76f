"""A read-only snapshot of a dataset that is still being generated (finished objects only),
with the splits ``gpnet generate`` will write (hash-stable: adding objects never moves old
ones), so training can start before the factory ends.

    python scripts/dense/snapshot.py DATASET SNAPSHOT
"""
import json
import shutil
import sys
from pathlib import Path

from gpnet.data.records import DatasetError, read_header
from gpnet.data.splits import make_splits, write_splits

src, dst = Path(sys.argv[1]), Path(sys.argv[2])
(dst / "objects").mkdir(parents=True, exist_ok=True)
shutil.copyfile(src / "config.json", dst / "config.json")
ids = []
for path in sorted((src / "objects").glob("*.h5")):
    if path.name.startswith("."):
        continue
    try:
        read_header(path)
    except DatasetError:
        continue
    link = dst / "objects" / path.name
    if not link.exists():
        link.symlink_to(path.resolve())
    ids.append(path.stem)
write_splits(dst, make_splits(ids, seed=json.loads((src / "config.json").read_text())["seed"]))
print(len(ids), "objects in", dst)
