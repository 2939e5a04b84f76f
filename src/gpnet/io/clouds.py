"""Point-cloud files (the one reader every command uses).

Formats: ``.npy`` ``(P, 3+)``; ``.npz`` with a ``points`` array (or a single array);
``.ply`` (vertices); text ``.txt``/``.xyz``/``.csv``/``.pts`` with three or more numbers per
line (comma- or space-separated).  Points are in metres; extra columns are dropped.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from gpnet.errors import FileFormatError


def read_cloud(path: str | os.PathLike) -> np.ndarray:
    """``(P, 3)`` float64 points from a cloud file (see the module docstring for formats)."""
    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"{path}: no such point-cloud file")
    suffix = path.suffix.lower()
    try:
        if suffix == ".npy":
            arr = np.load(path, allow_pickle=False)
        elif suffix == ".npz":
            with np.load(path, allow_pickle=False) as f:
                if "points" in f.files:
                    arr = f["points"]
                elif len(f.files) == 1:
                    arr = f[f.files[0]]
                else:
                    raise FileFormatError(f"{path}: .npz has no 'points' array")
        elif suffix == ".ply":
            import trimesh

            arr = np.asarray(trimesh.load(path, process=False).vertices)
        elif suffix in (".txt", ".xyz", ".csv", ".pts"):
            text = path.read_text()
            arr = np.loadtxt(path, delimiter="," if "," in text.split("\n", 1)[0] else None, ndmin=2)
        else:
            raise FileFormatError(f"{path}: unknown point-cloud format {suffix!r} (.npy, .npz, .ply, .txt, .xyz, .csv)")
    except FileFormatError:
        raise
    except Exception as exc:
        raise FileFormatError(f"{path}: unreadable point cloud ({type(exc).__name__}: {exc})") from None
    return check_points(arr, str(path))


def check_points(arr, source: str = "point cloud") -> np.ndarray:
    """``(P, 3)`` float64 of a ``(P, 3+)`` array of real numbers; a clear error otherwise,
    including for a ``(3, P)`` array, which looks transposed."""
    arr = np.asarray(arr)
    if arr.dtype.kind not in "biuf":  # strings, objects, complex numbers, structured records
        what = {"U": "text", "S": "bytes", "O": "Python objects", "c": "complex numbers", "V": "records",
                "M": "dates", "m": "time spans"}.get(arr.dtype.kind, str(arr.dtype))
        raise FileFormatError(f"{source}: expected numbers, got an array of {what} ({arr.dtype})")
    if arr.ndim == 2 and arr.shape[0] == 3 and arr.shape[1] > 3:
        raise FileFormatError(f"{source}: got shape {arr.shape}, which looks transposed: points must be the rows, "
                              f"shape (P, 3) (save the array's transpose)")
    if arr.ndim != 2 or arr.shape[1] < 3:
        raise FileFormatError(f"{source}: expected (P, 3) points, got shape {arr.shape}")
    if arr.shape[0] == 0:
        raise FileFormatError(f"{source}: no points")
    return arr[:, :3].astype(np.float64)
