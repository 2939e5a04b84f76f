"""In-memory object records and their HDF5 reader/writer (the dataset's only file I/O).

See :mod:`gpnet.data.schema` for the layout, shapes, units and frames.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from gpnet.data.schema import CANDIDATE_KEYS, OBJECT_ATTRS, SCHEMA_VERSION, VIEW_KEYS
from gpnet.errors import GpnetError
from gpnet.io.atomic import atomic_path


class DatasetError(GpnetError):
    """A dataset file is missing, corrupt, or of another schema version (names the file)."""


@dataclasses.dataclass(frozen=True, eq=False)
class ObjectRecord:
    """Everything the factory produced for one object (arrays as in :mod:`gpnet.data.schema`)."""

    object_id: str
    seed: int
    config: dict[str, Any]
    config_sha256: str
    protocol: str
    outcome_names: dict[int, str]
    object_attrs: dict[str, Any]
    vertices: np.ndarray
    faces: np.ndarray
    scene_poses: np.ndarray
    candidates: dict[str, np.ndarray]
    views: dict[str, np.ndarray]
    image_size: tuple[int, int]  # (width, height) in pixels
    versions: dict[str, str]
    engine: str = "pybullet"  # the physics engine that ran the protocol (gpnet.sim.ENGINES)

    @property
    def num_candidates(self) -> int:
        return int(self.candidates["centres"].shape[0])

    @property
    def num_views(self) -> int:
        return int(self.views["extrinsics"].shape[0])

    def statistics(self) -> dict[str, Any]:
        """Per-object numbers for the manifest (derived from content only)."""
        outcome = self.candidates["outcome"]
        codes, counts = np.unique(outcome, return_counts=True)
        success = self.candidates["success"]
        return {
            "scenes": int(self.scene_poses.shape[0]),
            "views": self.num_views,
            "candidates": self.num_candidates,
            "successes": int(success.sum()),
            "success_rate": float(success.mean()) if success.size else 0.0,
            "force_closure": int((self.candidates["epsilon"] > 0).sum()),
            "outcomes": {self.outcome_names.get(int(c), str(int(c))): int(n) for c, n in zip(codes, counts)},
        }


def _versions() -> dict[str, str]:
    import h5py
    from gpnet.sim.world import import_pybullet

    import_pybullet()  # imported (quietly) for its version below
    import trimesh

    import gpnet

    from importlib.metadata import version

    return {"gpnet": gpnet.__version__, "numpy": np.__version__, "h5py": h5py.__version__,
            "trimesh": trimesh.__version__, "pybullet": version("pybullet"), "mujoco": version("mujoco")}


def library_versions() -> dict[str, str]:
    """Versions of the libraries whose behaviour defines a dataset's content."""
    return _versions()


def write_record(path: str | os.PathLike, record: ObjectRecord, compression: int = 4) -> None:
    """Write one object's record atomically (no timestamps, so equal content → equal bytes)."""
    import h5py

    def put(group, name, data, compress=False):
        kwargs = {"track_times": False}
        if compress and np.asarray(data).size > 1024:
            kwargs.update(compression="gzip", compression_opts=compression, shuffle=True)
            if np.asarray(data).ndim >= 3:
                kwargs["chunks"] = (1,) + tuple(np.asarray(data).shape[1:])
        group.create_dataset(name, data=data, **kwargs)

    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w", track_order=True) as f:
            f.attrs["schema_version"] = SCHEMA_VERSION
            f.attrs["object_id"] = record.object_id
            f.attrs["seed"] = int(record.seed)
            f.attrs["config_sha256"] = record.config_sha256
            f.attrs["config"] = json.dumps(record.config, sort_keys=True)
            f.attrs["versions"] = json.dumps(record.versions, sort_keys=True)
            f.attrs["protocol"] = record.protocol
            f.attrs["engine"] = record.engine
            f.attrs["outcome_names"] = json.dumps({str(k): v for k, v in record.outcome_names.items()})
            obj = f.create_group("object", track_order=True)
            for key in OBJECT_ATTRS:
                value = record.object_attrs.get(key)
                if value is not None:
                    obj.attrs[key] = np.asarray(value) if not isinstance(value, str) else value
            put(obj, "vertices", record.vertices, True)
            put(obj, "faces", record.faces, True)
            put(f.create_group("scenes"), "poses", record.scene_poses)
            cand = f.create_group("candidates", track_order=True)
            cand.attrs["frame"] = "world frame of the candidate's scene; MIDPOINT centres (gpnet.grasp)"
            for key in CANDIDATE_KEYS:
                put(cand, key, record.candidates[key], True)
            views = f.create_group("views", track_order=True)
            views.attrs["width"], views.attrs["height"] = record.image_size
            views.attrs["camera_convention"] = "OpenCV: +Z forward, +Y down; extrinsics world <- camera"
            for key in VIEW_KEYS:
                put(views, key, record.views[key], True)


def _open(path: Path):
    import h5py

    if not path.is_file():
        raise DatasetError(f"{path}: no such dataset file")
    try:
        handle = h5py.File(path, "r")
        version = handle.attrs.get("schema_version")
    except (OSError, RuntimeError) as exc:  # not HDF5, truncated, or a damaged header
        raise DatasetError(f"{path}: corrupt or not an HDF5 file ({exc})") from None
    version = int(version) if isinstance(version, (int, np.integer)) else version
    if version != SCHEMA_VERSION:
        handle.close()
        raise DatasetError(f"{path}: schema version {version!r}, this gpnet reads {SCHEMA_VERSION}")
    return handle


def _engine(f) -> str:
    """The ``engine`` attribute; files written before it existed were all made with pybullet."""
    return str(f.attrs.get("engine", "pybullet"))


def read_header(path: str | os.PathLike) -> dict[str, Any]:
    """The root attributes of an object file (cheap: no arrays are read)."""
    path = Path(path)
    with _open(path) as f:
        try:
            return {"object_id": str(f.attrs["object_id"]), "seed": int(f.attrs["seed"]),
                    "config_sha256": str(f.attrs["config_sha256"]), "protocol": str(f.attrs["protocol"]),
                    "engine": _engine(f)}
        except KeyError as exc:
            raise DatasetError(f"{path}: missing attribute {exc}") from None
        except (OSError, RuntimeError, ValueError) as exc:  # HDF5 errors in a damaged file's headers
            raise DatasetError(f"{path}: corrupt object file ({exc})") from None


def read_record(path: str | os.PathLike, with_images: bool = True) -> ObjectRecord:
    """Read a whole object record (``with_images=False`` skips depth/rgb/mask)."""
    path = Path(path)
    with _open(path) as f:
        try:
            obj = f["object"]
            views = f["views"]
            skip = set() if with_images else {"depth", "rgb", "mask"}
            return ObjectRecord(
                object_id=str(f.attrs["object_id"]),
                seed=int(f.attrs["seed"]),
                config=json.loads(f.attrs["config"]),
                config_sha256=str(f.attrs["config_sha256"]),
                protocol=str(f.attrs["protocol"]),
                outcome_names={int(k): v for k, v in json.loads(f.attrs["outcome_names"]).items()},
                object_attrs={k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in obj.attrs.items()},
                vertices=np.asarray(obj["vertices"]),
                faces=np.asarray(obj["faces"]),
                scene_poses=np.asarray(f["scenes/poses"]),
                candidates={k: np.asarray(f["candidates"][k]) for k in CANDIDATE_KEYS},
                views={k: np.asarray(views[k]) for k in VIEW_KEYS if k not in skip},
                image_size=(int(views.attrs["width"]), int(views.attrs["height"])),
                versions=json.loads(f.attrs["versions"]),
                engine=_engine(f),
            )
        except (KeyError, ValueError, OSError) as exc:
            raise DatasetError(f"{path}: corrupt object file ({exc})") from None


def read_view(path: str | os.PathLike, view: int) -> dict[str, np.ndarray]:
    """One view's arrays (depth, rgb, mask, intrinsics, extrinsics, scene) without the rest."""
    path = Path(path)
    with _open(path) as f:
        views = f["views"]
        n = views["extrinsics"].shape[0]
        if not 0 <= view < n:
            raise DatasetError(f"{path}: view {view} out of range (0..{n - 1})")
        out = {k: np.asarray(views[k][view]) for k in VIEW_KEYS}
        out["width"], out["height"] = int(views.attrs["width"]), int(views.attrs["height"])
        return out
