"""The training-data interface of the network: one view of one object with its ground truth.

A data source (the dataset reader, :mod:`gpnet.model.synthetic`, or a folder of ``.npz``
files) yields, per view, a mapping with exactly these keys (all in the **world frame**,
metres, +Z up, table at ``z = 0``):

=============== =============== =========================================================
key             shape, dtype    meaning
=============== =============== =========================================================
``points``      (P, 3) float32  the object's observed cloud from one depth view, table
                                points already removed and cropped to the workspace (the
                                model crops and normalises again, harmlessly)
``gt_contacts`` (G, 2, 3) f64   contact pairs (c1, c2) of the object's annotated grasps
``gt_centres``  (G, 3) float64  contact midpoints (the MIDPOINT centre convention)
``gt_cos``      (G,) float64    cos θ of each grasp's pitch (:mod:`gpnet.grasp` convention)
``gt_success``  (G,) bool       simulation outcome (False for collided and failed)
``object_id``   str             object identity; validation holds out whole objects
=============== =============== =========================================================

The GT covers the whole object (not only what the view sees); :func:`gpnet.data.labels.view_targets`
maps it onto the observed points.  Training uses one view per step, as the original.

A ``.npz`` view file holds the same keys (``object_id`` as a 0-d string array); a folder of
them (searched recursively, sorted by path) is a data source for ``gpnet train --data DIR``.
"""

from __future__ import annotations

import dataclasses
import io
import os
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from gpnet.errors import ConfigError, FileFormatError, InputError
from gpnet.io import atomic_write_bytes

VIEW_KEYS = ("points", "gt_contacts", "gt_centres", "gt_cos", "gt_success", "object_id")


@dataclasses.dataclass(frozen=True, eq=False)
class TrainingView:
    """One view in the training-batch format (see the module docstring for every field)."""

    points: np.ndarray
    gt_contacts: np.ndarray
    gt_centres: np.ndarray
    gt_cos: np.ndarray
    gt_success: np.ndarray
    object_id: str

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], source: str = "view") -> "TrainingView":
        """Validate shapes, dtypes and finiteness; raise :class:`InputError` naming the field."""
        missing = [k for k in VIEW_KEYS if k not in data]
        if missing:
            raise InputError(f"{source}: missing key(s) {', '.join(missing)}")

        def arr(name, shape_tail, dtype):
            a = np.asarray(data[name])
            if a.ndim != len(shape_tail) + 1 or tuple(a.shape[1:]) != shape_tail:
                want = ", ".join(["N"] + [str(s) for s in shape_tail])
                raise InputError(f"{source}: {name} must have shape ({want}), got {a.shape}")
            if dtype is not bool and not np.all(np.isfinite(a)):
                raise InputError(f"{source}: {name} has non-finite values")
            return a.astype(dtype)

        points = arr("points", (3,), np.float32)
        contacts = arr("gt_contacts", (2, 3), np.float64)
        centres = arr("gt_centres", (3,), np.float64)
        cos = arr("gt_cos", (), np.float64)
        success = arr("gt_success", (), bool)
        g = contacts.shape[0]
        if not (centres.shape[0] == cos.shape[0] == success.shape[0] == g):
            raise InputError(f"{source}: gt_contacts, gt_centres, gt_cos and gt_success must have the same length")
        if np.any(np.abs(cos) > 1 + 1e-6):
            raise InputError(f"{source}: gt_cos outside [-1, 1]")
        return cls(points, contacts, centres, np.clip(cos, -1, 1), success, str(np.asarray(data["object_id"])))

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in VIEW_KEYS}


def write_view_npz(path: str | os.PathLike, view: TrainingView | Mapping[str, Any]) -> None:
    """Write one view as a ``.npz`` file (atomically)."""
    view = view if isinstance(view, TrainingView) else TrainingView.from_mapping(view)
    buf = io.BytesIO()
    d = view.to_dict()
    d["object_id"] = np.asarray(view.object_id)
    np.savez_compressed(buf, **d)
    atomic_write_bytes(path, buf.getvalue())


def read_view_npz(path: str | os.PathLike) -> TrainingView:
    """Read and validate one ``.npz`` view file."""
    try:
        with np.load(path, allow_pickle=False) as f:
            data = {k: f[k] for k in f.files}
    except FileNotFoundError:
        raise FileFormatError(f"{path}: no such view file") from None
    except Exception as exc:  # zipfile / pickle errors of a corrupt file
        raise FileFormatError(f"{path}: not a readable .npz view file ({type(exc).__name__})") from None
    return TrainingView.from_mapping(data, source=str(path))


class NpzViewFolder(Sequence):
    """A folder of ``.npz`` view files as a sequence of :class:`TrainingView` (a torch-style
    map dataset: ``len`` and integer indexing)."""

    def __init__(self, folder: str | os.PathLike):
        self.folder = Path(folder)
        if not self.folder.is_dir():
            raise FileFormatError(f"{folder}: not a folder of .npz view files")
        self.paths = sorted(p for p in self.folder.rglob("*.npz") if not p.name.startswith("."))
        if not self.paths:
            raise FileFormatError(f"{folder}: no .npz view files found")

    def __len__(self) -> int:
        return len(self.paths)

    def __getitem__(self, i):
        return read_view_npz(self.paths[i])

    def view_object_ids(self) -> list[str]:
        return [str(np.load(p, allow_pickle=False)["object_id"]) for p in self.paths]


class ViewList(Sequence):
    """An in-memory list of views (mappings or :class:`TrainingView`) as a sequence of views."""

    def __init__(self, views: Sequence[Any]):
        self.views = [v if isinstance(v, TrainingView) else TrainingView.from_mapping(v, f"view {i}")
                      for i, v in enumerate(views)]

    def __len__(self) -> int:
        return len(self.views)

    def __getitem__(self, i):
        return self.views[i]

    def view_object_ids(self) -> list[str]:
        return [v.object_id for v in self.views]


class ConcatViews(Sequence):
    """Several view sources as one, for training on more than one dataset.

    ``skip_repeated_objects``: a view whose object id already occurs in an earlier source is
    left out (two datasets made from overlapping object lists must not weigh an object twice,
    nor put it on both sides of the validation split).
    """

    def __init__(self, sources: Sequence[Sequence], skip_repeated_objects: bool = True):
        if not sources:
            raise ConfigError("ConcatViews: no sources")
        self.sources = list(sources)
        self.items: list[tuple[int, int]] = []   # (source, index in it)
        self.object_ids: list[str] = []
        seen: set[str] = set()
        for s, source in enumerate(self.sources):
            ids = object_ids_of(source)
            for i, object_id in enumerate(ids):
                if not (skip_repeated_objects and object_id in seen):
                    self.items.append((s, i))
                    self.object_ids.append(object_id)
            seen.update(ids)

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, i):
        s, j = self.items[i]
        return self.sources[s][j]

    def view_object_ids(self) -> list[str]:
        return list(self.object_ids)


def object_ids_of(source: Sequence) -> list[str]:
    """Object id of every view of a source (cheaply where the source can tell without loading:
    :class:`NpzViewFolder`, :class:`ViewList`, :class:`gpnet.data.GraspViewDataset`)."""
    ids = getattr(source, "view_object_ids", None)
    if callable(ids):
        return list(ids())
    index = getattr(source, "index", None)  # GraspViewDataset: [(object_id, view), ...]
    if isinstance(index, list) and len(index) == len(source) and all(isinstance(i, tuple) for i in index):
        return [str(i[0]) for i in index]
    return [as_view(source[i]).object_id for i in range(len(source))]


def as_view(item: Any) -> TrainingView:
    return item if isinstance(item, TrainingView) else TrainingView.from_mapping(item)


#: Most ``synthetic:`` smoke views held in memory at once (~0.1 MB each).
MAX_SYNTHETIC_VIEWS = 20_000


def _with_noise(source: Sequence, spec, noise, seed: int) -> Sequence:
    """``source`` (opened from ``spec``) read through ``noise``: a copy of a
    :class:`gpnet.data.GraspViewDataset` with the noise and its seed, the only source with
    depth images."""
    import copy

    from gpnet.data import GraspViewDataset

    if not isinstance(source, GraspViewDataset):
        what = spec if isinstance(spec, (str, os.PathLike)) else f"a {type(spec).__name__}"
        raise ConfigError(f"depth noise needs depth images, i.e. a gpnet dataset; {what} is not one")
    noisy = copy.copy(source)
    noisy.noise, noisy.seed = noise, int(seed)
    return noisy


def open_source(spec: str | os.PathLike | Sequence, noise=None, noise_seed: int = 0) -> Sequence:
    """A data source from ``gpnet train --data``: a gpnet dataset folder (its ``train``
    split, through :class:`gpnet.data.GraspViewDataset`), a folder of ``.npz`` views,
    ``synthetic:OBJECTS[:VIEWS[:SEED]]`` (smoke data, :mod:`gpnet.model.synthetic`), or an
    existing sequence (e.g. a torch ``Dataset`` of view mappings).

    ``noise``: a :class:`gpnet.render.DepthNoise` for the views' depth images before they
    become clouds (the reader's noise, view ``i`` seeded ``(noise_seed, i)``: a view gets
    the same noise every epoch, so labels are mapped to the noisy points and cached geometry
    stays valid); only a gpnet dataset has depth images, so any other source with ``noise``
    is a ConfigError.
    """
    if noise is not None:
        return _with_noise(open_source(spec), spec, noise, noise_seed)
    if not isinstance(spec, (str, os.PathLike)):
        return spec
    text = str(spec)
    if text.startswith("synthetic:"):
        from gpnet.model.synthetic import synthetic_views

        try:
            parts = [int(p) for p in text.split(":")[1:]]
            if not 1 <= len(parts) <= 3 or min(parts) < 0 or parts[0] < 1:
                raise ValueError
        except ValueError:
            raise ConfigError(f"data {text!r}: expected synthetic:OBJECTS[:VIEWS[:SEED]] with positive integers") from None
        objects, views, seed = (parts + [2, 0])[:3] if len(parts) == 1 else (parts + [0])[:3]
        total = objects * max(1, views)
        if total > MAX_SYNTHETIC_VIEWS:
            from gpnet.config import duration_text, size_text

            raise ConfigError(f"{text!r}: {total:,} synthetic views would need ~{size_text(total * 0.1e6)} of memory "
                             f"and ~{duration_text(total * 0.013)} to make (~0.1 MB and 0.013 s each); the limit is "
                             f"{MAX_SYNTHETIC_VIEWS:,} views")
        return ViewList(synthetic_views(objects, views_per_object=max(1, views), seed=seed))
    if (Path(text) / "objects").is_dir() and any((Path(text) / "objects").glob("*.h5")):
        from gpnet.data import GraspViewDataset

        return GraspViewDataset(text, split="train")
    return NpzViewFolder(text)
