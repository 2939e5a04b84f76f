"""Grasp file formats (the only place grasps touch files).

GPNet pose text (``.txt``)
    A line holding an object id, then one line per grasp ``x,y,z,qw,qx,qy,qz``: the
    SIMULATOR-convention centre (m, object frame) and the world ← gripper quaternion.
    Several blocks may follow each other in one file (each starts with an id line).
    Blank lines and lines starting with ``#`` are ignored.  Grasps are kept in file order
    (file order = score order); width is not part of the format (NaN on read).

ACRONYM-style HDF5 (``.h5``)
    ``grasps/transforms`` ``(N, 4, 4)`` float64 world ← gripper in the convention named by
    the attribute ``centre_convention`` (gpnet writes ``midpoint``), ``grasps/qualities/<name>``
    ``(N,)`` per quality (``success`` and ``score`` among them when known),
    ``grasps/widths`` ``(N,)``, ``grasps/contacts`` ``(N, 2, 3)``, ``grasps/normals``
    ``(N, 2, 3)``, ``grasps/groups`` ``(N,)``; root attribute ``object_id``.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from gpnet.errors import FileFormatError
from gpnet.grasp.container import Grasps
from gpnet.grasp.frames import CentreConvention
from gpnet.io.atomic import atomic_path, atomic_write_text

FORMAT_VERSION = 1


# ------------------------------------------------------------------ GPNet text format
def format_gpnet_text(blocks: dict[str, Grasps]) -> str:
    """Text of the GPNet pose format for ``{object_id: grasps}`` (17 significant digits)."""
    lines: list[str] = []
    for object_id, grasps in blocks.items():
        if not object_id or "," in object_id or object_id.strip() != object_id:
            raise FileFormatError(f"object id {object_id!r} cannot be written in the GPNet text format")
        lines.append(object_id)
        centres = grasps.centres_in(CentreConvention.SIMULATOR)
        values = np.concatenate([centres, grasps.quaternions], axis=1)
        lines.extend(",".join(repr(float(v)) for v in row) for row in values)
    return "\n".join(lines) + "\n"


def write_gpnet_text(path: str | os.PathLike, blocks: dict[str, Grasps] | tuple[str, Grasps]) -> None:
    """Write one or several objects' grasps in the GPNet pose text format, atomically."""
    if isinstance(blocks, tuple):
        blocks = {blocks[0]: blocks[1]}
    atomic_write_text(path, format_gpnet_text(blocks))


def parse_gpnet_text(text: str, source: str = "<text>") -> dict[str, Grasps]:
    """Parse the GPNet pose text format into ``{object_id: grasps}`` (file order kept).

    Raises:
        FileFormatError: naming ``source`` and the line number of the first bad line.
    """
    blocks: dict[str, list[list[float]]] = {}
    current: str | None = None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        if "," not in line and " " not in line:
            current = line
            if current in blocks:
                raise FileFormatError(f"{source}:{lineno}: object id {current!r} appears twice")
            blocks[current] = []
            continue
        if current is None:
            raise FileFormatError(f"{source}:{lineno}: a grasp line before any object id line")
        fields = [f.strip() for f in line.split(",")]
        if len(fields) != 7:
            raise FileFormatError(f"{source}:{lineno}: expected 7 comma-separated numbers x,y,z,qw,qx,qy,qz, got {len(fields)}")
        try:
            values = [float(f) for f in fields]
        except ValueError:
            raise FileFormatError(f"{source}:{lineno}: not a number in {line!r}") from None
        if not all(math.isfinite(v) for v in values):
            raise FileFormatError(f"{source}:{lineno}: non-finite value in {line!r}")
        if math.sqrt(sum(v * v for v in values[3:])) < 1e-6:
            raise FileFormatError(f"{source}:{lineno}: zero quaternion")
        blocks[current].append(values)
    if not blocks:
        raise FileFormatError(f"{source}: no object id line (empty file?)")
    out: dict[str, Grasps] = {}
    for object_id, rows in blocks.items():
        arr = np.asarray(rows, dtype=np.float64).reshape(-1, 7)
        out[object_id] = Grasps.from_centre_quaternion(arr[:, :3], arr[:, 3:], convention=CentreConvention.SIMULATOR)
    return out


def read_gpnet_text(path: str | os.PathLike) -> dict[str, Grasps]:
    """Read a GPNet pose text file; see :func:`parse_gpnet_text`."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FileFormatError(f"{path}: no such file") from None
    except UnicodeDecodeError:
        raise FileFormatError(f"{path}: not a text file") from None
    return parse_gpnet_text(text, str(path))


# ------------------------------------------------------------------ ACRONYM-style HDF5
def write_acronym_h5(path: str | os.PathLike, grasps: Grasps, object_id: str = "",
                     qualities: dict[str, np.ndarray] | None = None) -> None:
    """Write grasps (and per-grasp qualities ``(N,)``) to an ACRONYM-style HDF5, atomically."""
    import h5py

    qualities = dict(qualities or {})
    if not np.all(np.isnan(grasps.scores)):
        qualities.setdefault("score", grasps.scores)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["object_id"] = object_id
            f.attrs["gpnet_format_version"] = FORMAT_VERSION
            g = f.create_group("grasps")
            g.attrs["centre_convention"] = CentreConvention.MIDPOINT.value
            g.attrs["frame"] = "world <- gripper; X closing, Z fingertips->palm, approach -Z; metres"
            g.create_dataset("transforms", data=grasps.matrices())
            g.create_dataset("widths", data=grasps.widths)
            g.create_dataset("contacts", data=grasps.contacts)
            g.create_dataset("normals", data=grasps.normals)
            g.create_dataset("groups", data=grasps.groups)
            q = g.create_group("qualities")
            for name, values in qualities.items():
                values = np.asarray(values)
                if values.shape != (len(grasps),):
                    raise FileFormatError(f"quality {name!r}: expected shape ({len(grasps)},), got {values.shape}")
                q.create_dataset(name, data=values)


def read_acronym_h5(path: str | os.PathLike) -> tuple[str, Grasps, dict[str, np.ndarray]]:
    """Read an ACRONYM-style HDF5: ``(object_id, grasps, qualities)``.

    Files without ``centre_convention`` (e.g. ACRONYM's own) are read as MIDPOINT poses;
    optional datasets that are absent become NaN.
    """
    import h5py

    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"{path}: no such file")
    try:
        with h5py.File(path, "r") as f:
            if "grasps/transforms" not in f:
                raise FileFormatError(f"{path}: no 'grasps/transforms' dataset")
            g = f["grasps"]
            transforms = np.asarray(g["transforms"], dtype=np.float64)
            if transforms.ndim != 3 or transforms.shape[1:] != (4, 4):
                raise FileFormatError(f"{path}: grasps/transforms must be (N, 4, 4), got {transforms.shape}")
            convention = g.attrs.get("centre_convention", CentreConvention.MIDPOINT.value)
            columns = {name: np.asarray(g[name]) for name in ("widths", "contacts", "normals", "groups") if name in g}
            qualities = {name: np.asarray(ds) for name, ds in g["qualities"].items()} if "qualities" in g else {}
            object_id = str(f.attrs.get("object_id", ""))
    except OSError as exc:
        raise FileFormatError(f"{path}: not a readable HDF5 file ({exc})") from None
    widths = columns.pop("widths", None)
    scores = qualities.get("score")
    grasps = Grasps.from_matrices(transforms, widths=widths, convention=convention, scores=scores, **columns)
    return object_id, grasps, qualities
