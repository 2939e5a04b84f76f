"""Object-level train/test splits (no object is ever in both)."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from gpnet.errors import GpnetError
from gpnet.io.atomic import write_json

SPLIT_NAMES = ("train", "test")


def make_splits(object_ids: list[str], test_fraction: float = 0.2, seed: int = 0) -> dict[str, list[str]]:
    """Deterministic split by a seeded hash of each id: adding objects never moves old ones.

    At least one object goes to each side when there are two or more objects.
    """
    if not 0.0 <= test_fraction < 1.0:
        raise GpnetError(f"test_fraction must be in [0, 1), got {test_fraction}")
    ids = sorted(set(object_ids))

    def u(object_id: str) -> float:
        digest = hashlib.sha256(f"{seed}:{object_id}".encode()).digest()
        return int.from_bytes(digest[:8], "little") / 2**64

    test = [i for i in ids if u(i) < test_fraction]
    if test_fraction > 0 and len(ids) >= 2 and not test:
        test = [min(ids, key=u)]
    if len(test) == len(ids) and len(ids) >= 2:
        test = test[:-1]
    train = [i for i in ids if i not in set(test)]
    return {"train": train, "test": test}


def write_splits(root: str | os.PathLike, splits: dict[str, list[str]]) -> None:
    write_json(Path(root) / "splits.json", splits)


def read_splits(root: str | os.PathLike) -> dict[str, list[str]]:
    path = Path(root) / "splits.json"
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise GpnetError(f"{path}: no splits file") from None
    except json.JSONDecodeError:
        raise GpnetError(f"{path}: corrupt (not JSON)") from None
    if set(data) != set(SPLIT_NAMES) or set(data["train"]) & set(data["test"]):
        raise GpnetError(f"{path}: expected disjoint 'train' and 'test' lists")
    return data


def split_object_ids(root: str | os.PathLike, split: str) -> list[str]:
    """The object ids of split ``split`` (``train`` or ``test``) of the dataset at ``root``."""
    check_split_name(split)
    return read_splits(root)[split]


def check_split_name(split: str) -> None:
    if split not in SPLIT_NAMES:
        raise GpnetError(f"unknown split {split!r}: a dataset's splits are {' and '.join(SPLIT_NAMES)}")
