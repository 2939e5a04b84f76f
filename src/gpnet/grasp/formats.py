"""Grasp file formats (the only place grasps touch files).

GPNet pose text (``.txt``)
    A line holding an object id, then one line per grasp ``x,y,z,qw,qx,qy,qz``: the
    SIMULATOR-convention centre (m, object frame) and the world ← gripper quaternion.
    Several blocks may follow each other in one file (each starts with an id line).
    Blank lines and lines starting with ``#`` are ignored.  An id line is any line without
    a comma (spaces inside an id are kept; leading and trailing blanks are not part of it),
    except a line of blank-separated numbers, which is a grasp line with the wrong
    separator.  A UTF-8 byte-order mark (at the start of the file or of a line) is ignored.  Grasps are kept in file order
    (file order = score order); width is not part of the format (NaN on read).

ACRONYM-style HDF5 (``.h5``)
    ``grasps/transforms`` ``(N, 4, 4)`` float64 world ← gripper in the convention named by
    the attribute ``centre_convention`` (gpnet writes ``midpoint``), ``grasps/qualities/<name>``
    ``(N,)`` per quality (``success`` and ``score`` among them when known),
    ``grasps/widths`` ``(N,)``, ``grasps/contacts`` ``(N, 2, 3)``, ``grasps/normals``
    ``(N, 2, 3)``, ``grasps/groups`` ``(N,)``; root attribute ``object_id``.

gpnet grasp sets (``.h5`` with several objects)
    One group per object id, each holding the ACRONYM-style ``grasps/...`` layout above;
    root attributes ``gpnet_grasp_sets = 1`` and ``gpnet_format_version``.
    :func:`write_grasp_sets` / :func:`read_grasp_sets` pick the format by extension:
    ``.txt`` is the GPNet pose text, ``.h5``/``.hdf5`` gpnet grasp sets (a single-object
    ACRONYM-style file is read too).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from gpnet.errors import FileFormatError, GpnetError
from gpnet.grasp.container import Grasps
from gpnet.grasp.frames import CentreConvention
from gpnet.io.atomic import atomic_path, atomic_write_text

FORMAT_VERSION = 1


# ------------------------------------------------------------------ GPNet text format
def format_gpnet_text(blocks: dict[str, Grasps]) -> str:
    """Text of the GPNet pose format for ``{object_id: grasps}`` (17 significant digits)."""
    lines: list[str] = []
    for object_id, grasps in blocks.items():
        if (not object_id or "," in object_id or object_id.strip() != object_id or object_id.splitlines() != [object_id]
                or object_id.startswith(("#", "\ufeff")) or _is_number_row(object_id)):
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


def _is_number_row(line: str) -> bool:
    """A line of blank-separated numbers (a grasp line with the wrong separator)."""
    fields = line.split()
    if len(fields) < 2:
        return False
    try:
        [float(f) for f in fields]
    except ValueError:
        return False
    return True


def parse_gpnet_text(text: str, source: str = "<text>") -> dict[str, Grasps]:
    """Parse the GPNet pose text format into ``{object_id: grasps}`` (file order kept).

    Raises:
        FileFormatError: naming ``source`` and the line number of the first bad line.
    """
    blocks: dict[str, list[list[float]]] = {}
    current: str | None = None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.lstrip("\ufeff").strip()  # a byte-order mark (of this file, or of files joined into it)
        if not line or line.startswith("#"):
            continue
        if "," not in line:
            if _is_number_row(line):
                raise FileFormatError(f"{source}:{lineno}: expected 7 comma-separated numbers x,y,z,qw,qx,qy,qz, "
                                      f"got blank-separated ones in {line!r}")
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
    if path.exists() and not path.is_file() and not path.is_dir():
        raise FileFormatError(f"{path}: is a device, pipe or other special file, not a grasp file")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise FileFormatError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise FileFormatError(f"{path}: is a folder, not a grasp file") from None
    except UnicodeDecodeError:
        raise FileFormatError(f"{path}: not a text file") from None
    return parse_gpnet_text(text, str(path))


# ------------------------------------------------------------------ ACRONYM-style HDF5
def _write_grasp_group(group, grasps: Grasps, qualities: dict[str, np.ndarray], scene_pose=None) -> None:
    g = group.create_group("grasps")
    g.attrs["centre_convention"] = CentreConvention.MIDPOINT.value
    g.attrs["frame"] = "world <- gripper; X closing, Z fingertips->palm, approach -Z; metres"
    if scene_pose is not None:  # the grasps are in the world frame of this scene
        pose = np.asarray(scene_pose, dtype=np.float64)
        if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
            raise FileFormatError(f"scene pose: expected a finite (4, 4) matrix, got shape {pose.shape}")
        g.attrs["scene_pose"] = pose.reshape(16)
    g.create_dataset("transforms", data=grasps.matrices())
    g.create_dataset("widths", data=grasps.widths)
    g.create_dataset("contacts", data=grasps.contacts)
    g.create_dataset("normals", data=grasps.normals)
    g.create_dataset("groups", data=grasps.groups)
    q = g.create_group("qualities")
    qualities = dict(qualities)
    if not np.all(np.isnan(grasps.scores)):
        qualities.setdefault("score", grasps.scores)
    for name, values in qualities.items():
        values = np.asarray(values)
        if values.shape != (len(grasps),):
            raise FileFormatError(f"quality {name!r}: expected shape ({len(grasps)},), got {values.shape}")
        q.create_dataset(name, data=values)


def _read_grasp_group(group, source: str) -> tuple[Grasps, dict[str, np.ndarray]]:
    if "grasps/transforms" not in group:
        raise FileFormatError(f"{source}: no 'grasps/transforms' dataset")
    g = group["grasps"]
    transforms = np.asarray(g["transforms"], dtype=np.float64)
    if transforms.ndim != 3 or transforms.shape[1:] != (4, 4):
        raise FileFormatError(f"{source}: grasps/transforms must be (N, 4, 4), got {transforms.shape}")
    convention = g.attrs.get("centre_convention", CentreConvention.MIDPOINT.value)
    columns = {name: np.asarray(g[name]) for name in ("widths", "contacts", "normals", "groups") if name in g}
    qualities: dict[str, np.ndarray] = {}
    if "qualities" in g:  # nested names such as ACRONYM's 'flex/object_in_gripper'
        g["qualities"].visititems(lambda name, obj: qualities.__setitem__(name, np.asarray(obj))
                                  if hasattr(obj, "shape") else None)
    widths = columns.pop("widths", None)
    try:
        grasps = Grasps.from_matrices(transforms, widths=widths, convention=convention,
                                      scores=qualities.get("score"), **columns)
    except GpnetError as exc:
        raise FileFormatError(f"{source}: {exc}") from None
    return grasps, qualities


def write_acronym_h5(path: str | os.PathLike, grasps: Grasps, object_id: str = "",
                     qualities: dict[str, np.ndarray] | None = None, scene_pose=None) -> None:
    """Write grasps (and per-grasp qualities ``(N,)``) to an ACRONYM-style HDF5, atomically.

    ``scene_pose``: ``(4, 4)`` world ← object pose of the scene the (world-frame) grasps were
    made in, stored with them (:func:`read_scene_poses`), so that a simulation puts the
    object exactly there.
    """
    import h5py

    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["object_id"] = object_id
            f.attrs["gpnet_format_version"] = FORMAT_VERSION
            _write_grasp_group(f, grasps, qualities or {}, scene_pose)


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
            grasps, qualities = _read_grasp_group(f, str(path))
            object_id = str(f.attrs.get("object_id", ""))
    except OSError as exc:
        raise FileFormatError(f"{path}: not a readable HDF5 file ({exc})") from None
    return object_id, grasps, qualities


# ------------------------------------------------------------------ multi-object grasp sets
def write_grasp_sets(path: str | os.PathLike, sets: dict[str, Grasps],
                     qualities: dict[str, dict[str, np.ndarray]] | None = None,
                     attrs: dict[str, str] | None = None) -> None:
    """Write ``{object_id: grasps}`` by extension: ``.txt`` GPNet text, ``.h5``/``.hdf5`` gpnet sets.

    ``attrs``: file-level string attributes of an HDF5 file (e.g. ``outcome_names``, the
    JSON ``{code: name}`` of an ``outcome`` quality); read back by :func:`read_grasp_set_attrs`.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".txt":
        write_gpnet_text(path, sets)
        return
    if suffix not in (".h5", ".hdf5"):
        raise FileFormatError(f"{path}: unknown grasp file extension {suffix!r} (use .txt or .h5)")
    import h5py

    qualities = qualities or {}
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["gpnet_grasp_sets"] = 1
            f.attrs["gpnet_format_version"] = FORMAT_VERSION
            for key, value in (attrs or {}).items():
                if key.startswith("gpnet_"):
                    raise FileFormatError(f"attribute name {key!r} is reserved")
                f.attrs[key] = str(value)
            for object_id, grasps in sets.items():
                if not object_id or "/" in object_id:
                    raise FileFormatError(f"object id {object_id!r} cannot be an HDF5 group name")
                _write_grasp_group(f.create_group(object_id), grasps, qualities.get(object_id, {}))


def read_grasp_set_attrs(path: str | os.PathLike) -> dict[str, str]:
    """The file-level string attributes :func:`write_grasp_sets` stored (``{}`` for text
    files and files without any)."""
    path = Path(path)
    if path.suffix.lower() not in (".h5", ".hdf5"):
        return {}
    import h5py

    if not path.is_file():
        raise FileFormatError(f"{path}: no such file")
    try:
        with h5py.File(path, "r") as f:
            return {k: (v.decode() if isinstance(v, bytes) else str(v)) for k, v in f.attrs.items()
                    if not k.startswith("gpnet_") and isinstance(v, (str, bytes))}
    except OSError as exc:
        raise FileFormatError(f"{path}: not a readable HDF5 file ({exc})") from None


def read_scene_poses(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """``{object_id: (4, 4) world ← object}`` of the objects whose grasps a file stores with
    the pose of the scene they are in (``write_acronym_h5(scene_pose=...)``); ``{}`` for text
    files and for grasps without one (their frame is then the object's)."""
    path = Path(path)
    if path.suffix.lower() not in (".h5", ".hdf5"):
        return {}
    import h5py

    if not path.is_file():
        raise FileFormatError(f"{path}: no such file")

    def pose_of(group):
        value = group["grasps"].attrs.get("scene_pose") if "grasps" in group else None
        return None if value is None else np.asarray(value, dtype=np.float64).reshape(4, 4)

    try:
        with h5py.File(path, "r") as f:
            if "grasps" in f:
                found = {str(f.attrs.get("object_id", "")) or path.stem: pose_of(f)}
            else:
                found = {name: pose_of(f[name]) for name in f.keys()}
    except (OSError, ValueError) as exc:
        raise FileFormatError(f"{path}: not a readable HDF5 file with scene poses ({exc})") from None
    return {k: v for k, v in found.items() if v is not None}


def read_grasp_sets(path: str | os.PathLike) -> dict[str, Grasps]:
    """Read ``{object_id: grasps}`` (file order kept) from any grasp file gpnet writes."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".txt":
        return read_gpnet_text(path)
    if suffix not in (".h5", ".hdf5"):
        raise FileFormatError(f"{path}: unknown grasp file extension {suffix!r} (use .txt or .h5)")
    import h5py

    if not path.is_file():
        raise FileFormatError(f"{path}: no such file")
    try:
        with h5py.File(path, "r") as f:
            if "grasps" in f:  # a single-object ACRONYM-style file
                grasps, _ = _read_grasp_group(f, str(path))
                return {str(f.attrs.get("object_id", "")) or path.stem: grasps}
            return {name: _read_grasp_group(f[name], f"{path}:{name}")[0] for name in f.keys()}
    except OSError as exc:
        raise FileFormatError(f"{path}: not a readable HDF5 file ({exc})") from None
