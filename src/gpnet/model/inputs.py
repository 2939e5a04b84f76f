"""What inference takes from files and folders: depth images, camera poses, and the object
cloud of one view of a prepared object, a ``gpnet render`` folder or a dataset.

Every reader raises a :mod:`gpnet.errors` subclass naming the file (or folder) on bad input.
All clouds are ``(P, 3)`` float64 in metres, world frame (+Z up, table at z = 0).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from gpnet.errors import InputError

#: Depth image file types: ``.png`` (uint16 millimetres) or ``.npy`` (metres).
DEPTH_SUFFIXES = (".png", ".npy")


def read_depth_image(path: str | os.PathLike) -> np.ndarray:
    """A depth image ``(H, W)`` float64 in metres (0: no reading): ``.png`` holds uint16
    millimetres (as ``gpnet render --depth-format png`` writes), ``.npy`` metres."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix not in DEPTH_SUFFIXES:
        raise InputError(f"{path}: use a .png (uint16 mm) or .npy (float m) depth image")
    try:
        if suffix == ".png":
            from PIL import Image

            with Image.open(path) as picture:
                image = np.asarray(picture)
            if not np.issubdtype(image.dtype, np.integer):
                raise ValueError(f"pixels of type {image.dtype}")
            image = image.astype(np.float64) / 1000.0
        else:
            image = np.load(path, allow_pickle=False)
    except Exception as exc:  # PIL and numpy raise many types for a corrupt file
        raise InputError(f"{path}: not a readable {suffix[1:].upper()} depth image "
                         f"({type(exc).__name__}{': ' + str(exc) if str(exc) else ''})") from None
    if image.ndim != 2 or not np.issubdtype(image.dtype, np.number) or np.issubdtype(image.dtype, np.complexfloating):
        raise InputError(f"{path}: expected one (H, W) channel of numbers, got shape {image.shape} of {image.dtype}")
    return image.astype(np.float64)


def read_camera_pose(path: str | os.PathLike) -> np.ndarray:
    """A camera pose ``(4, 4)`` float64, world ← camera (OpenCV axes: +X right, +Y down, +Z
    forward; metres), from ``.npy`` or a JSON list of rows."""
    path = Path(path)
    try:
        pose = np.load(path, allow_pickle=False) if path.suffix == ".npy" else np.asarray(
            json.loads(path.read_text()), dtype=float)
        pose = np.asarray(pose, dtype=np.float64)
    except Exception as exc:
        raise InputError(f"{path}: unreadable camera pose ({type(exc).__name__})") from None
    if pose.shape != (4, 4) or not np.isfinite(pose).all():
        raise InputError(f"{path}: expected a finite 4x4 matrix, got shape {pose.shape}")
    return pose


def object_view_points(object_dir: str | os.PathLike, view: int, seed: int = 0, view_config=None):
    """``(points (P, 3), camera position (3,))`` (m, world) of view ``view`` of ``object_dir``:
    a prepared object (rendered now at its first stable pose seeded by ``seed``,
    :func:`gpnet.render.run.render_view_cloud`) or a ``gpnet render`` folder (its
    ``views/NNN/``, object pixels by instance mask)."""
    from gpnet.objects.prepare import METADATA_FILE

    object_dir = Path(object_dir)
    if not object_dir.is_dir():
        raise InputError(f"{object_dir}: no such folder")
    if (object_dir / METADATA_FILE).is_file():
        from gpnet.objects import load_prepared
        from gpnet.render.run import render_view_cloud

        observed = render_view_cloud(load_prepared(object_dir), view, seed, view_config)
        if len(observed.points) == 0:
            raise InputError(f"{object_dir}: view {view} sees no object points")
        return observed.points, observed.view.camera.position
    from gpnet.render.files import read_view
    from gpnet.render.pointcloud import object_points

    folder = object_dir / "views" / f"{view:03d}"
    if not folder.is_dir():
        if not (object_dir / "views").is_dir():
            raise InputError(f"{object_dir}: neither a prepared object (no {METADATA_FILE}) "
                             "nor a `gpnet render` folder (no views/)")
        n = len([p for p in (object_dir / "views").iterdir() if p.is_dir()])
        raise InputError(f"{object_dir}: no view folder views/{view:03d} (it has {n} views)")
    rendered = read_view(folder)
    return object_points(rendered), rendered.camera.position


def split_object_ids(data: str | os.PathLike, split: str) -> list[str]:
    """Object ids of a dataset's split ``train`` or ``test`` (``all``: every object file)."""
    from gpnet.data.splits import read_splits

    data = Path(data)
    if split == "all":
        return sorted(p.stem for p in (data / "objects").glob("*.h5"))
    if split not in ("train", "test"):
        raise InputError(f"split must be train, test or all, got {split!r}")
    return read_splits(data)[split]


def dataset_view_points(data: str | os.PathLike, object_id: str, view: int):
    """``(points (P, 3), camera position (3,))`` (m, world) of view ``view`` of ``object_id`` in
    a gpnet dataset, exactly as training saw it (:meth:`gpnet.data.GraspViewDataset.observed_view`,
    no noise)."""
    from gpnet.data.reader import GraspViewDataset

    data = Path(data)
    if not (data / "objects" / f"{object_id}.h5").is_file():
        raise InputError(f"{data}: no object {object_id!r} (no objects/{object_id}.h5)")
    dataset = GraspViewDataset(data, object_ids=[object_id])
    if not 0 <= view < len(dataset):
        raise InputError(f"view {view}: object {object_id!r} has {len(dataset)} views (0..{len(dataset) - 1})")
    points, _, camera = dataset.observed_view(object_id, view)
    return points, camera.position
