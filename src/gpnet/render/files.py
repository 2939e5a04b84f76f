"""Reading and writing rendered views (the only file I/O of :mod:`gpnet.render`).

A view folder holds::

    camera.json        Camera.to_dict() (OpenCV intrinsics, world ← camera extrinsics)
    depth.npy          float32 metres, 0 = no return          (depth_format="npy")
    depth.png          uint16 millimetres, 0 = no return      (depth_format="png")
    mask.npy           int32 instance mask (body index, -2 table, -1 background)
    rgb.png            uint8 RGB
    depth_preview.png  colour-mapped depth (near = bright), no return = black
    mask_preview.png   one colour per label

Every file is written atomically.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from gpnet.errors import FileFormatError, InputError
from gpnet.io import atomic_write, atomic_write_bytes, write_json
from gpnet.render.camera import Camera
from gpnet.render.pybullet_renderer import MASK_TABLE, View

DEPTH_FORMATS = ("npy", "png")
#: Largest depth (m) a 16-bit millimetre PNG can hold.
MAX_PNG_DEPTH = 65.535


def _png_bytes(array: np.ndarray) -> bytes:
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(array).save(buffer, format="PNG")
    return buffer.getvalue()


def _npy_write(path: Path, array: np.ndarray) -> None:
    with atomic_write(path, "wb") as handle:
        np.save(handle, np.ascontiguousarray(array), allow_pickle=False)


def depth_to_png_mm(depth: np.ndarray) -> np.ndarray:
    """Metres → uint16 millimetres (rounded; 0 stays 0 = no return)."""
    z = np.asarray(depth, dtype=np.float64)
    if np.any(z > MAX_PNG_DEPTH):
        raise InputError(f"depth_to_png_mm: depths above {MAX_PNG_DEPTH} m do not fit a 16-bit PNG in mm")
    z = np.where(np.isfinite(z) & (z > 0), z, 0.0)
    return np.round(z * 1000.0).astype(np.uint16)


def depth_preview(depth: np.ndarray) -> np.ndarray:
    """``(H, W, 3)`` uint8 colour map of a depth image (valid range stretched; black = no return)."""
    from matplotlib import colormaps

    z = np.asarray(depth, dtype=np.float64)
    valid = np.isfinite(z) & (z > 0)
    out = np.zeros(z.shape + (3,), dtype=np.uint8)
    if valid.any():
        lo, hi = z[valid].min(), z[valid].max()
        scaled = 1.0 - (z[valid] - lo) / max(hi - lo, 1e-9)  # near = bright
        out[valid] = (colormaps["viridis"](scaled)[:, :3] * 255).round().astype(np.uint8)
    return out


_LABEL_COLOURS = np.array([[230, 25, 75], [60, 180, 75], [255, 225, 25], [0, 130, 200], [245, 130, 48],
                           [145, 30, 180], [70, 240, 240], [240, 50, 230]], dtype=np.uint8)


def mask_preview(mask: np.ndarray) -> np.ndarray:
    """``(H, W, 3)`` uint8: background black, table grey, bodies in distinct colours."""
    out = np.zeros(mask.shape + (3,), dtype=np.uint8)
    out[mask == MASK_TABLE] = 110
    bodies = mask >= 0
    out[bodies] = _LABEL_COLOURS[mask[bodies] % len(_LABEL_COLOURS)]
    return out


def write_view(folder: str | Path, view: View, depth_format: str = "npy", previews: bool = True) -> Path:
    """Write one view into ``folder`` (created); returns the folder."""
    if depth_format not in DEPTH_FORMATS:
        raise InputError(f"write_view: depth_format must be 'npy' or 'png', got {depth_format!r}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    write_json(folder / "camera.json", view.camera.to_dict())
    if depth_format == "npy":
        _npy_write(folder / "depth.npy", view.depth)
    else:
        atomic_write_bytes(folder / "depth.png", _png_bytes(depth_to_png_mm(view.depth)))
    _npy_write(folder / "mask.npy", view.mask)
    atomic_write_bytes(folder / "rgb.png", _png_bytes(np.ascontiguousarray(view.rgb)))
    if previews:
        atomic_write_bytes(folder / "depth_preview.png", _png_bytes(depth_preview(view.depth)))
        atomic_write_bytes(folder / "mask_preview.png", _png_bytes(mask_preview(view.mask)))
    return folder


def read_view(folder: str | Path) -> View:
    """Read a folder written by :func:`write_view` (either depth format)."""
    from PIL import Image

    folder = Path(folder)
    try:
        camera = Camera.from_dict(json.loads((folder / "camera.json").read_text()))
        if (folder / "depth.npy").is_file():
            depth = np.load(folder / "depth.npy", allow_pickle=False).astype(np.float32)
        else:
            depth = (np.asarray(Image.open(folder / "depth.png"), dtype=np.float64) / 1000.0).astype(np.float32)
        mask = np.load(folder / "mask.npy", allow_pickle=False).astype(np.int32)
        rgb = np.asarray(Image.open(folder / "rgb.png").convert("RGB"), dtype=np.uint8).copy()
    except FileNotFoundError as exc:
        raise FileFormatError(f"{folder}: missing view file {Path(exc.filename).name}") from None
    except (ValueError, OSError, json.JSONDecodeError) as exc:
        raise FileFormatError(f"{folder}: unreadable view ({exc})") from None
    try:
        return View(depth=depth, rgb=rgb, mask=mask, camera=camera)
    except InputError as exc:
        raise FileFormatError(f"{folder}: {exc}") from None

